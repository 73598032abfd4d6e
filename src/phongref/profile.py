"""Scanline profiles: the intensity along one image row for each shading mode, with a reference.

The seed's Mach-band plot for any scene: Gouraud's colour is linear inside each triangle, so
its intensity along a row has a slope discontinuity wherever the row crosses a triangle edge
(the eye sees bands there); Phong shading's interpolated normal makes the kinks far smaller;
flat shading jumps. :func:`row_profile` measures it, :func:`write_profile` plots it and writes
the CSV (one row per pixel column: ``x``, ``triangle`` — the visible triangle, −1 for
background —, one intensity column per mode, and the reference's).

Intensity is the mean of the linear RGB channels, as rendered (no clamp beyond the image's).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .errors import SceneError
from .modes import SHADINGS
from .scene import Scene

__all__ = ["row_profile", "write_profile", "SHADINGS"]


def row_profile(scene: Scene, row: int, *, shadings=SHADINGS, reference: str | None = "truth",
                device: str | None = None) -> dict:
    """The intensity along image row ``row`` per mode (and of ``reference``; None for none).

    Returns
    -------
    dict
        ``row``, ``x`` [W] int, ``triangle`` [W] int (−1: background), ``modes`` {shading: [W] float},
        ``reference`` [W] float or None, ``reference_name``.
    """
    from .backends import render
    from .inspection import triangle_ids

    if not isinstance(row, (int, np.integer)) or isinstance(row, bool) or not 0 <= row < scene.camera.height:
        raise SceneError("row", row, f"expected an image row in 0 … {scene.camera.height - 1}")
    shadings = tuple(shadings)
    for s in shadings:
        if s not in SHADINGS:
            raise SceneError("shadings", s, "expected one of " + ", ".join(SHADINGS))
    if not shadings:
        raise SceneError("shadings", "", "name at least one mode")
    modes = {s: render(scene, shading=s, device=device)[row].mean(axis=-1).astype(np.float64) for s in shadings}
    ref = None
    if reference is not None:
        try:
            ref = render(scene, backend=reference, device=device)[row].mean(axis=-1).astype(np.float64)
        except SceneError as err:  # a scene this reference cannot draw (the exact surface of a cube): say the way out
            raise SceneError(err.field, err.value, f"{err.reason} (the profile's reference, {reference!r}: another "
                             "backend, or none, plots it: --reference raster, --no-reference)") from None
    tri = triangle_ids(scene, device=device)[row]
    return {"row": int(row), "x": np.arange(scene.camera.width), "triangle": tri, "modes": modes, "reference": ref,
            "reference_name": reference}


def write_profile(profile: dict, out: Path | None = None, *, csv_path: Path | None = None, title: str = "") -> dict:
    """Plot ``profile`` to the PNG ``out`` and/or write it as CSV; returns ``{"png": ..., "csv": ...}``."""
    written = {}
    if csv_path is not None:
        csv_path = Path(csv_path)
        try:
            csv_path.parent.mkdir(parents=True, exist_ok=True)
            with csv_path.open("w", newline="") as fh:
                w = csv.writer(fh)
                names = list(profile["modes"])
                w.writerow(["x", "triangle", *names] + (["reference"] if profile["reference"] is not None else []))
                for i, x in enumerate(profile["x"]):
                    vals = [f"{profile['modes'][n][i]:.7g}" for n in names]
                    if profile["reference"] is not None:
                        vals.append(f"{profile['reference'][i]:.7g}")
                    w.writerow([int(x), int(profile["triangle"][i]), *vals])
        except OSError as exc:
            raise SceneError("csv", str(csv_path), f"cannot be written ({exc})") from None
        written["csv"] = csv_path
    if out is not None:
        from .report import COLOURS, figure, save_plot

        plt, fig, ax = figure((8, 4.2))
        x, tri = profile["x"], profile["triangle"]
        for name, y in profile["modes"].items():
            ax.plot(x, y, color=COLOURS.get(name), label=name, lw=1.2)
        if profile["reference"] is not None:
            ax.plot(x, profile["reference"], "k--", lw=1, label=f"{profile['reference_name']} (reference)")
        edges = x[1:][(tri[1:] != tri[:-1]) & (tri[1:] >= 0) & (tri[:-1] >= 0)]
        for e in edges:
            ax.axvline(e - 0.5, color="0.8", lw=0.6, zorder=0)
        out = Path(out)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            save_plot(plt, fig, ax, out, xlabel="pixel column (grey lines: triangle edges)",
                      ylabel="intensity (mean of RGB, linear)",
                      title=title or f"Scanline profile, row {profile['row']}", legend={"fontsize": 8})
        except OSError as exc:
            raise SceneError("output", str(out), f"cannot be written ({exc})") from None
        written["png"] = out
    return written
