"""The ``phongref`` command line. The only place errors become exit codes:

0 success · 1 a validation case failed · 2 usage or input error.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from . import __version__
from .errors import PlatformError, SceneError

SHADINGS = click.Choice(["flat", "gouraud", "phong"])
PRECISIONS = click.Choice(["single", "double"])


class _Group(click.Group):
    """Turn library errors into one line on stderr and exit status 2."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except (SceneError, PlatformError) as exc:
            click.echo(f"phongref: error: {exc}", err=True)
            sys.exit(2)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="phongref")
def main():
    """phongref — reference renderer and validation suite for flat, Gouraud and Phong shading."""


@main.command()
@click.argument("scene_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="PNG file to write (8-bit, clamped).")
@click.option("--shading", type=SHADINGS, help="Override [render].shading.")
@click.option("--ssaa", type=click.IntRange(1, 16), help="Override [render].ssaa (k×k samples per pixel).")
@click.option("--precision", type=PRECISIONS, help="Override [render].precision.")
@click.option("--backend", default="raster", show_default=True, help="raster | pyrender | mitsuba | mitsuba-bsdf")
@click.option("--exr", type=click.Path(dir_okay=False, path_type=Path), help="Also write linear float OpenEXR.")
@click.option("--srgb", is_flag=True, help="Encode the PNG with the sRGB curve (default: linear values).")
def render(scene_file, output, shading, ssaa, precision, backend, exr, srgb):
    """Render SCENE_FILE (TOML) to a PNG."""
    from . import load_scene, render as render_scene
    from .imageio import save_exr, save_png

    scene = load_scene(scene_file)
    image = render_scene(scene, backend=backend, shading=shading, ssaa=ssaa, precision=precision)
    save_png(image, output, srgb=srgb)
    if exr:
        save_exr(image, exr)
    click.echo(f"wrote {output} ({image.shape[1]}×{image.shape[0]})")


def _entry():  # pragma: no cover - console script shim
    main()
