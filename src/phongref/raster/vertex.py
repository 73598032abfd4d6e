"""Vertex stage: world positions to homogeneous clip space, and clip space to the window."""

from __future__ import annotations

from dataclasses import dataclass

import drjit as dr
import numpy as np

from ..backend import Types, uniforms
from ..records import Layout, pack

__all__ = ["to_clip", "to_window", "project", "Window", "OUTSIDE", "INSIDE_NEAR", "WINDOW_SLOTS", "WINDOW"]

#: Outcode bits of a vertex beyond the right, left, top, bottom and far frustum planes.
OUTSIDE = 0b11111
#: Outcode bit of a vertex on the inner side of the near plane (z ≥ −w).
INSIDE_NEAR = 0b100000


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
    # when the camera moves)
    flat = uniforms(T, view_proj)
    M = [flat[4 * r:4 * r + 4] for r in range(4)]
    x, y, z = vertices.x, vertices.y, vertices.z
    return tuple(dr.fma(x, M[r][0], dr.fma(y, M[r][1], dr.fma(z, M[r][2], M[r][3]))) for r in range(4))


#: The slots of a vertex's window record (``Window.record``, :func:`~phongref.backend.pack`).
WINDOW_SLOTS = ("x", "y", "z", "w", "code")
#: Its slots by name, and its width (8).
WINDOW = Layout(WINDOW_SLOTS)


@dataclass(frozen=True)
class Window:
    """Vertices in window space, as one evaluated record of 8 slots per vertex (``record``,
    :data:`WINDOW_SLOTS`, :func:`~phongref.records.pack`), what later stages gather from: ``x``,
    ``y`` pixels (row 0 at the top), ``z`` NDC depth, ``w`` clip w, ``code`` the outcode
    (:data:`OUTSIDE` bits, :data:`INSIDE_NEAR`). Every vertex is divided by its w, but the window
    coordinates are meaningful (and used) only for vertices inside the near plane; behind the eye
    they may be Inf or NaN (see :mod:`.clip`). ``width``, ``height``: the window in samples;
    ``shift``, ``snap``: how :func:`project` placed the vertices (a cut point is projected alike)."""

    width: int
    height: int
    shift: float
    snap: int = 0
    record: object = None


def project(T: Types, clip, width: int, height: int, shift: float = 0.0, snap: int = 0):
    """Perspective divide and viewport of clip coordinates (x, y, z, w) → (x, y, z, w) in the window:
    pixel centres at (i + 0.5, j + 0.5), row 0 at the top, moved by ``shift`` pixels; ``snap`` > 0
    (``render.snap_bits``) rounds x and y to the nearest multiple of 2^-snap sample, as GPUs snap
    vertices to their sub-pixel grid (exact: scaling by a power of two, rounding, scaling back).
    The grid holds the shift (0 or ½), so snapping before or after it is the same."""
    cx, cy, cz, cw = clip
    inv_w = 1.0 / cw
    x, y = (cx * inv_w * 0.5 + 0.5) * width, (0.5 - cy * inv_w * 0.5) * height
    x, y = (x + shift if shift else x), (y + shift if shift else y)
    if snap:
        grid, step = float(2 ** snap), float(2.0 ** -snap)
        x, y = dr.round(x * grid) * step, dr.round(y * grid) * step
    return x, y, cz * inv_w, cw


def to_window(T: Types, clip, width: int, height: int, *, pixel_offset: float = 0.5, snap_bits: int = 0) -> Window:
    """Every vertex's window coordinates and outcode, evaluated in one kernel as its window record.

    ``pixel_offset = 0.0`` (``render.pixel_offset``) samples each pixel at its top-left corner
    (i, j) instead: the window positions move by half a pixel, and every later stage still
    samples at i + 0.5 (one place where the sample positions are formed). ``snap_bits``
    (``render.snap_bits``): the window positions snapped to 2^-snap_bits sample (:func:`project`);
    the points where the near plane cuts a triangle are snapped alike (:mod:`.clip`).
    """
    shift = 0.5 - pixel_offset
    cx, cy, cz, cw = clip
    x, y, z, w = project(T, clip, width, height, shift, snap_bits)
    bits = [(cx > cw, 1), (cx < -cw, 2), (cy > cw, 4), (cy < -cw, 8), (cz > cw, 16), (cz + cw >= 0, INSIDE_NEAR)]
    code = T.UInt32(0)
    for test, bit in bits:
        code |= dr.select(test, T.UInt32(bit), T.UInt32(0))
    record = pack(T, [x, y, z, w, code], WINDOW.width)
    dr.eval(record)  # one kernel, one (packet) output
    return Window(width, height, shift, snap_bits, record)
