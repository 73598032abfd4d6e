"""Depth test into a visibility buffer, deterministically.

Single precision: one ``scatter_reduce(Min)`` of a packed UInt64 key per
fragment — the float32 bit pattern of the window depth (monotone for depth ≥ 0)
in the high 32 bits, the primitive id in the low 32 bits. The nearest fragment
wins and, at equal depth, the lower primitive id: the result does not depend on
the order in which triangles or threads arrive.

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

__all__ = ["visibility", "chunks", "EMPTY", "DEFAULT_CHUNK"]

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
        vis = dr.full(T.UInt64, 0xFFFFFFFFFFFFFFFF, n_pixels)
        for f0, f1 in chunks(sp.total, chunk):
            pix, prim, depth, active, _ = fragments(T, sp, width, f0, f1, depth_mode=depth_mode)
            bits = _key_bits(T, depth, depth_mode)
            key = (T.UInt64(bits) << 32) | T.UInt64(prim)
            dr.scatter_reduce(dr.ReduceOp.Min, vis, key, pix, active=active)
            dr.eval(vis)
        vis = dr.select(vis == 0xFFFFFFFFFFFFFFFF, T.UInt32(EMPTY), T.UInt32(vis & 0xFFFFFFFF))
        dr.eval(vis)  # compressed and gathered from next: one kernel, not one per use
        return vis
    nearest = dr.full(T.UInt64, 0xFFFFFFFFFFFFFFFF, n_pixels)
    for f0, f1 in chunks(sp.total, chunk):
        pix, _, depth, active, _ = fragments(T, sp, width, f0, f1, depth_mode=depth_mode)
        bits = _key_bits(T, depth, depth_mode)
        dr.scatter_reduce(dr.ReduceOp.Min, nearest, bits, pix, active=active)
        dr.eval(nearest)
    vis = dr.full(T.UInt32, EMPTY, n_pixels)
    for f0, f1 in chunks(sp.total, chunk):
        pix, prim, depth, active, _ = fragments(T, sp, width, f0, f1, depth_mode=depth_mode)
        bits = _key_bits(T, depth, depth_mode)
        active &= bits == dr.gather(T.UInt64, nearest, pix, active=active)
        dr.scatter_reduce(dr.ReduceOp.Min, vis, prim, pix, active=active)
        dr.eval(vis)
    return vis
