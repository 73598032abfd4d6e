"""Vertex stage: world positions to homogeneous clip space."""

from __future__ import annotations

import numpy as np

from ..backend import Types

__all__ = ["to_clip"]


def to_clip(T: Types, vertices, view_proj: np.ndarray):
    """Transform world positions by the 4×4 view-projection matrix.

    Parameters
    ----------
    T : Types
    vertices : Array3, [n] working precision
    view_proj : ndarray, [4, 4] float64

    Returns
    -------
    tuple of 4 Float, [n]
        Clip coordinates (x, y, z, w), OpenGL convention.
    """
    M = view_proj.astype(np.float64)
    x, y, z = vertices.x, vertices.y, vertices.z
    return tuple(
        x * float(M[r, 0]) + y * float(M[r, 1]) + z * float(M[r, 2]) + float(M[r, 3]) for r in range(4)
    )
