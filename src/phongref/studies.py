"""Measurements the report plots that are not image comparisons."""

from __future__ import annotations

import numpy as np

from .meshes import generate
from .normals import WEIGHTINGS, angular_error, vertex_normals

__all__ = ["normal_error_study"]


def normal_error_study(*, sphere_levels=(0, 1, 2, 3, 4, 5), torus_rows=(6, 8, 12, 16, 24, 32, 48, 64)) -> list[dict]:
    """Angular error of averaged vertex normals against the analytic normals, as tessellation refines.

    The "unrepresentative surface normals" problem made measurable: for an
    icosphere (subdivisions) and a torus (``rows`` × ``2·rows`` quads), each
    weighting's mean / p95 / max error in degrees.

    Returns
    -------
    list of dict
        ``surface``, ``triangles``, ``weighting``, ``mean``, ``p95``, ``max``.
    """
    rows = []
    meshes = [("sphere", generate({"generator": "icosphere", "subdivisions": s})) for s in sphere_levels]
    meshes += [("torus", generate({"generator": "torus", "rows": r, "cols": 2 * r})) for r in torus_rows]
    for surface, m in meshes:
        for w in WEIGHTINGS:
            e = angular_error(vertex_normals(m.vertices, m.faces, weighting=w), m.analytic)
            rows.append({"surface": surface, "triangles": int(len(m.faces)), "weighting": w,
                         "mean": e["mean"], "p95": e["p95"], "max": e["max"]})
    return rows


def convergence_order(rows: list[dict], surface: str, weighting: str, stat: str = "mean") -> float:
    """Slope of log(error) against log(edge length ∝ triangles^−½): the order of convergence."""
    # errors at round-off level (an icosahedron's averaged normals are exact by symmetry) carry no slope
    sel = [r for r in rows if r["surface"] == surface and r["weighting"] == weighting and r[stat] > 1e-9]
    h = np.array([r["triangles"] for r in sel], float) ** -0.5
    e = np.array([r[stat] for r in sel])
    return float(np.polyfit(np.log(h), np.log(e), 1)[0])
