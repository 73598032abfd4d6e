"""The ``phongref`` command line. The only place errors become exit codes:

0 success · 1 a validation case failed · 2 usage or input error.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from . import __version__
from .errors import PlatformError, SceneError

class _LiveChoice(click.Choice):
    """A choice read from a registry when used (a backend registered later is offered too)."""

    def __init__(self, names):
        self._names = names
        super().__init__([])

    @property
    def choices(self):
        return tuple(self._names())

    @choices.setter
    def choices(self, value):
        pass


def _backend_names():
    from .backends import BACKENDS

    return list(BACKENDS)


def _shading_names():
    from .shade import SHADING_MODES

    return list(SHADING_MODES)


SHADINGS = _LiveChoice(_shading_names)
PRECISIONS = click.Choice(["single", "double"])
BACKEND_CHOICE = _LiveChoice(_backend_names)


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
@click.option("--backend", type=BACKEND_CHOICE, default="raster", show_default=True, help="Which renderer (the references are in docs/references.md).")
@click.option("--exr", type=click.Path(dir_okay=False, path_type=Path), help="Also write linear float OpenEXR.")
@click.option("--srgb", is_flag=True, help="Encode the PNG with the sRGB curve (default: linear values).")
def render(scene_file, output, shading, ssaa, precision, backend, exr, srgb):
    """Render SCENE_FILE (TOML) to a PNG."""
    from . import render as render_scene
    from .imageio import save_exr, save_png

    image = render_scene(scene_file, backend=backend, shading=shading, ssaa=ssaa, precision=precision)
    save_png(image, output, srgb=srgb)
    if exr:
        save_exr(image, exr)
    click.echo(f"wrote {output} ({image.shape[1]}×{image.shape[0]})")


@main.command()
@click.argument("suites", nargs=-1, type=click.Path(path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("reports/latest"),
              show_default=True, help="Report folder (index.html, results.json, img/).")
@click.option("--json", "json_file", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the results JSON here.")
@click.option("--jobs", type=click.IntRange(1, 64), default=1, show_default=True,
              help="Worker processes (each renders whole cases).")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run the cases on a Dask cluster: tcp://host:port of a running dask scheduler, or local:N.")
@click.option("--only", metavar="PATTERN", help="Run only cases whose id or name matches this glob.")
@click.option("--stress/--no-stress", default=None,
              help="Include the numerical-stability study (default: with the whole suite, not with --only).")
def validate(suites, out_dir, json_file, jobs, scheduler, only, stress):
    """Run the validation suite (default: validation/suite.toml) and write the HTML report.

    Exit status: 0 when every case meets its thresholds, 1 when any fails, 2 on usage or input errors.
    """
    import time

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .report import write_json, write_report
    from .validate import DEFAULT_SUITE, load_suite, run_suite

    cases = load_suite(suites or (DEFAULT_SUITE,), only=only)
    if not cases:
        raise click.UsageError(f"no case matches {only!r}" if only else "the suite has no cases")
    t0 = time.perf_counter()
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, transient=True, disable=not sys.stderr.isatty()) as bar:
        task = bar.add_task("validating", total=len(cases))

        def progress(i, case):
            bar.update(task, description=case.id, completed=i)

        results = run_suite(cases, jobs=jobs, scheduler=scheduler, keep_images=True, progress=progress)
    stress_data = None
    if stress or (stress is None and only is None):
        from .stress import run_stress

        stress_data = run_stress(quick=True)
    seconds = time.perf_counter() - t0
    index = write_report(results, out_dir, seconds=seconds, stress=stress_data)
    if json_file:
        write_json(results, json_file, seconds=seconds, stress=stress_data)
    failed = [r for r in results if not r.passed]
    for r in failed:
        click.echo(f"FAIL {r.id}: {'; '.join(r.failures)}")
    if stress_data is not None:
        click.echo(f"stress: {stress_data['nan_total']} NaN/Inf pixels in {stress_data['images']} images "
                   "(single and double precision)")
        if stress_data["nan_total"]:
            failed.append("stress")
    n_failed = sum(not r.passed for r in results)
    click.echo(f"{len(results) - n_failed} passed, {n_failed} failed in {seconds:.1f} s — report: {index}")
    sys.exit(1 if failed else 0)


@main.command()
@click.option("--quick", is_flag=True, help="A few minutes: the anchor grid with fewer runs, a smaller trade study.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("reports/bench"),
              show_default=True)
@click.option("--json", "json_file", type=click.Path(dir_okay=False, path_type=Path), help="Also write the JSON here.")
@click.option("--budget", help="Report the fastest setting meeting it, e.g. SSIM=0.99 or FLIP=0.05.")
@click.option("--runs", type=click.IntRange(1, 100), help="Warm frames per timing (default 3 quick, 7 full).")
@click.option("--scheduler", metavar="ADDRESS", help="Run the grid's cells on a Dask cluster: tcp://host:port or local:N.")
def bench(quick, out_dir, json_file, budget, runs, scheduler):
    """Measure the speed/accuracy trade and the speed grid against OpenGL and Mitsuba."""
    import json

    from rich.console import Console
    from rich.table import Table

    from . import bench as b
    from .backend import default_device

    metric = b.parse_budget(budget) if budget else None
    runs = runs or (3 if quick else 7)
    console = Console(stderr=True)
    say = (lambda msg: console.log(msg)) if sys.stderr.isatty() else None
    data = {"quick": quick, "runs": runs, "device": default_device(), "machine": b.machine()}
    cells = b.anchor_grid(runs=runs, scheduler=scheduler, progress=say)
    data["grid"] = [c.as_json() for c in cells]
    lean = list(b.lean_anchors())
    table = Table(title="speed grid: warm frame (ms); ratio = prepared / faster lean anchor (target ≤ 0.5); "
                        "public = repeated render() / prepared (target ≤ 1.2)")
    for col in ("triangles", "pixels", "prepared", "public", *lean, "ratio", "public/prep", "kernels/frame",
                *(f"{r} (phongref)" for r in b.REFERENCE_COLUMNS)):
        table.add_column(col, justify="right")
    for c in cells:
        if c.error:
            table.add_row(str(c.triangles), f"{c.size}²", f"error: {c.error}")
            continue
        table.add_row(str(c.triangles), f"{c.size}²", f"{c.prepared_ms:.1f}", f"{c.public_ms:.1f}",
                      *(f"{c.lean_ms[n]:.1f}" + ("" if c.lean_ssim[n] >= b.LEAN_SSIM else " (SSIM!)") for n in lean),
                      f"{c.ratio:.2f}", f"{c.public_ratio:.2f}", str(c.kernels_per_frame),
                      *(f"{c.reference_ms[r]:.1f}" if r in c.reference_ms else "–" for r in b.REFERENCE_COLUMNS))
    Console(width=None if sys.stdout.isatty() else 200).print(table)
    data["startup"] = st = b.startup(runs=3 if quick else 5)
    click.echo(f"start-up: {st['command']}: {st['median_s']:.2f} s wall (median of {st['runs']} processes), "
               f"imports {st['imports_s']:.2f} s: " + ", ".join(f"{d['module']} {d['ms']:.0f} ms"
                                                              for d in st["slowest_imports"][:5]))
    if quick:
        data["trade"] = b.trade_study(subdivisions=(1, 2, 3, 4), ssaa=(1, 2), size=128, runs=runs, progress=say)
        data["scaling"] = b.scaling(subdivisions=(3, 5, 7), sizes=(256, 512, 1024), runs=runs, progress=say)
        data["memory"] = b.memory_probe(size=2048, ssaa=2, subdivisions=7)
    else:
        data["trade"] = b.trade_study(ssaa=(1, 2, 3), runs=runs, progress=say)
        data["scaling"] = b.scaling(runs=runs, progress=say)
        data["memory"] = b.memory_probe()
    if metric:
        data["budget"] = {"metric": metric[0], "bound": metric[1], "per_surface": {}}
        for surface in sorted({r["surface"] for r in data["trade"]}):
            best = b.fastest_within([r for r in data["trade"] if r["surface"] == surface], *metric)
            data["budget"]["per_surface"][surface] = best
            if best:
                click.echo(f"fastest under {budget} ({surface}): {best['backend']} {best['shading']} "
                           f"{best['triangles']} triangles ssaa {best['ssaa']} {best['precision']}: {best['ms']:.2f} ms "
                           f"(SSIM {best['ssim']:.4f}, FLIP {best['flip']:.4f})")
            else:
                click.echo(f"no setting meets {budget} ({surface})")
    index = b.write_bench_report(data, out_dir)
    if json_file:
        json_file.parent.mkdir(parents=True, exist_ok=True)
        json_file.write_text(json.dumps(data, indent=1))
    m = data["memory"]
    click.echo(f"memory: {m['size']}² ssaa {m['ssaa']}, {m['triangles']} triangles: peak RSS {m['peak_rss_mib']:.0f} MiB")
    click.echo(f"report: {index}")

