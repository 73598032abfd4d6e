"""Depth test into a visibility buffer, deterministically.

Single precision: one minimum per pixel of a packed UInt64 key per fragment —
the float32 bit pattern of the window depth (monotone for depth ≥ 0) in the high
32 bits, the primitive id in the low 32 bits. The nearest fragment wins and, at
equal depth, the lower primitive id: the result does not depend on the order in
which triangles or threads arrive.

The minimum is taken without atomics (:func:`scatter_min`): a plain scatter of
each fragment whose key is below the pixel's current one lands *some* such key
at each pixel; the fragments whose key is below what landed scatter again, until
none is. Every write is below the value its lane read, and each round settles at
least one fragment per pixel it writes, so this ends (in one round where no two
fragments cover a pixel: a closed mesh with back faces culled) with the minimum,
whatever order the writes took.

Depth modes (``render.depth``): ``standard`` window depth (z/w + 1)/2;
``linear`` the eye-space depth w; ``reversed`` near/w with greater winning (the
key stores −1/w with its bits flipped). Orthographic cameras have w = 1, so they
always use ``standard`` (already linear there).

Double precision keeps all 64 depth bits: a first pass takes the minimum depth
per pixel, a second the lowest primitive id among the fragments at that depth.
"""

from __future__ import annotations

import drjit as dr

from ..backend import Types
from .coverage import Spans, fragments

__all__ = ["visibility", "scatter_min", "chunks", "EMPTY", "DEFAULT_CHUNK"]

#: Primitive id of a pixel no fragment covers.
EMPTY = 0xFFFFFFFF
#: Fragment candidates per chunk (bounds the memory of one pass).
DEFAULT_CHUNK = 1 << 23


def chunks(total: int, chunk: int):
    """``(f0, f1)`` ranges of at most ``chunk`` fragment candidates covering ``[0, total)``."""
    for f0 in range(0, total, chunk):
        yield f0, min(total, f0 + chunk)


def _key_bits(T: Types, depth, mode: str):
    """Unsigned bits whose order is the depth order (less wins)."""
    if mode == "reversed":  # depth = −1/w < 0: flip every bit so that the order of negatives is kept
        bits = dr.reinterpret_array(T.UInt64 if T.double else T.UInt32, depth)
        return ~bits
    if mode == "standard":  # NDC [-1, 1] -> [0, 1]; +0.0 turns -0.0 into +0.0 (its bits would sort last)
        depth = dr.maximum(depth * 0.5 + 0.5, 0.0) + 0.0
    return dr.reinterpret_array(T.UInt64 if T.double else T.UInt32, depth)


def scatter_min(T: Types, target, value, index, active) -> None:
    """``target[index] = min(target[index], value)`` for the active lanes, deterministically and
    without atomic operations (see the module docstring); ``target`` and ``value`` are UInt64 or
    UInt32, ``index`` UInt32 within ``target``.
    """
    kind = type(value)
    value = dr.select(active, value, kind(_MAX[kind is T.UInt64]))  # an inactive lane never loses
    # write only below what is there (a plain write could undo an earlier call's smaller value);
    # every later write is below the value its lane lost to, so the minimum is kept
    dr.scatter(target, value, index, active=value < dr.gather(kind, target, index))
    dr.eval(target, value, index)  # one kernel: the values, their scatter, and the values kept to check
    while True:
        lost = dr.compress(value < dr.gather(kind, target, index))
        if dr.width(lost) == 0:
            return
        value, index = dr.gather(kind, value, lost), dr.gather(T.UInt32, index, lost)
        dr.scatter(target, value, index)
        dr.eval(target, value, index)


_MAX = {True: 0xFFFFFFFFFFFFFFFF, False: 0xFFFFFFFF}


def visibility(T: Types, sp: Spans, width: int, n_pixels: int, *, chunk: int = DEFAULT_CHUNK,
               depth_mode: str = "standard"):
    """The nearest primitive per pixel.

    Returns
    -------
    UInt32, [n_pixels]
        Primitive id per pixel, :data:`EMPTY` where nothing is visible.
    """
    if sp.total == 0:
        return dr.full(T.UInt32, EMPTY, n_pixels)
    if not T.double:
        vis = dr.full(T.UInt64, _MAX[True], n_pixels)
        for f0, f1 in chunks(sp.total, chunk):
            pix, prim, depth, active, _ = fragments(T, sp, width, f0, f1, depth_mode=depth_mode)
            bits = _key_bits(T, depth, depth_mode)
            scatter_min(T, vis, (T.UInt64(bits) << 32) | T.UInt64(prim), pix, active)
        vis = dr.select(vis == _MAX[True], T.UInt32(EMPTY), T.UInt32(vis & 0xFFFFFFFF))
        dr.eval(vis)  # compressed and gathered from next: one kernel, not one per use
        return vis
    nearest = dr.full(T.UInt64, _MAX[True], n_pixels)
    for f0, f1 in chunks(sp.total, chunk):
        pix, _, depth, active, _ = fragments(T, sp, width, f0, f1, depth_mode=depth_mode)
        scatter_min(T, nearest, _key_bits(T, depth, depth_mode), pix, active)
    vis = dr.full(T.UInt32, EMPTY, n_pixels)
    for f0, f1 in chunks(sp.total, chunk):
        pix, prim, depth, active, _ = fragments(T, sp, width, f0, f1, depth_mode=depth_mode)
        bits = _key_bits(T, depth, depth_mode)
        active &= bits == dr.gather(T.UInt64, nearest, pix, active=active)
        scatter_min(T, vis, prim, pix, active)
    return vis
