"""Vertex stage: world positions to homogeneous clip space."""

from __future__ import annotations

import drjit as dr
import numpy as np

from ..backend import Types, uniforms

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
    # the matrix as opaque scalars: the kernel's code is the same for every camera (no recompile
    # when the camera moves), and the four outputs are evaluated together, in one kernel
    flat = uniforms(T, view_proj.astype(np.float64), dr.width(vertices.x))
    M = [flat[4 * r:4 * r + 4] for r in range(4)]
    x, y, z = vertices.x, vertices.y, vertices.z
    clip = tuple(dr.fma(x, M[r][0], dr.fma(y, M[r][1], dr.fma(z, M[r][2], M[r][3]))) for r in range(4))
    dr.eval(clip)
    return clip
