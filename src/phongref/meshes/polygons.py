"""Polygons to triangles, shared by the file readers: :func:`triangulate` (a fan from each
polygon's first corner, each triangle remembering its polygon)."""

from __future__ import annotations

import numpy as np

__all__ = ["triangulate"]


def triangulate(corners: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split polygons into triangles: a fan from each polygon's first corner.

    A polygon (c0, c1, …, ck−1) becomes (c0, c1, c2), (c0, c2, c3), …, (c0, ck−2, ck−1): the
    same winding, and the same split every time for the same file. Which diagonal a quad gets
    therefore depends on which corner the file lists first; Gouraud and Phong shading of a
    non-planar or unevenly lit quad depend on that diagonal (the seed's orientation-dependence
    problem): the rule makes the result reproducible, not independent of the file's order.
    ``flat_per = "polygon"`` shades a polygon as one piece, whatever its split. A fan covers a
    convex (or star-shaped from c0) polygon exactly; a non-convex one may get overlapping
    triangles. Polygons with fewer than three corners are dropped.

    Parameters
    ----------
    corners : ndarray, [Σk] int
        All polygons' vertex indices, one polygon after another.
    counts : ndarray, [p] int
        Corners per polygon.

    Returns
    -------
    faces : ndarray, [m, 3] int64
    polygon : ndarray, [m] int64
        The polygon (index into ``counts``) each triangle came from.
    """
    corners = np.asarray(corners, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    if len(counts) and counts[0] >= 3 and (counts == counts[0]).all():  # one polygon size: a reshape
        k = int(counts[0])
        C = corners.reshape(-1, k)
        polygon = np.repeat(np.arange(len(counts), dtype=np.int64), k - 2)
        if k == 3:
            return C.copy(), polygon
        return np.stack([np.repeat(C[:, :1], k - 2, axis=1), C[:, 1:-1], C[:, 2:]], axis=2).reshape(-1, 3), polygon
    starts = np.cumsum(counts) - counts
    tris = np.maximum(counts - 2, 0)
    polygon = np.repeat(np.arange(len(counts), dtype=np.int64), tris)
    first = np.cumsum(tris) - tris
    i = np.arange(len(polygon), dtype=np.int64) - np.repeat(first, tris) + 1  # 1 … k−2
    s = starts[polygon]
    faces = np.stack([corners[s], corners[s + i], corners[s + i + 1]], axis=1) if len(polygon) else \
        np.zeros((0, 3), dtype=np.int64)
    return faces, polygon
