"""Barycentric interpolation at the visible pixels.

For each covered pixel the visible primitive's edge functions are evaluated at
the pixel centre again (in its own vertex order), giving screen-space weights λ.
Perspective-correct weights are b_i = (λ_i / w_i) / Σ_j (λ_j / w_j) (attributes are linear in world
space, so linear in screen space only after division by w); ``affine`` keeps
b = λ (GLSL's ``noperspective``). For a piece of a clipped triangle the weights
are mapped back onto the original triangle through its vertices' weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import drjit as dr

from ..backend import Types
from ..records import from_bits, unpack
from .clip import CORNER_SLOTS, SURFACE, Prims

__all__ = ["Surface", "barycentrics"]


@dataclass(frozen=True)
class Surface:
    """The visible surface at each covered pixel.

    ``pixel``: UInt32 [K] linear pixel index; ``tri``: UInt32 [K] original
    triangle; ``bary``: list of 3 Float [K], weights of the triangle's vertices 0, 1, 2;
    ``back``: Bool [K], whether the visible triangle faces away from the viewer (clockwise in
    the window), or None where the shading does not ask (two-sided lighting only);
    ``corners``: list of 3 UInt32 [K], the triangle's vertices (its index buffer's entries), or
    None (then they are looked up from ``tri``); ``corner_slots``: per corner, the first
    :data:`~.clip.CORNER_SLOTS` slots of its vertex record (what the primitive's record carries
    for Phong shading), or None.
    """

    pixel: object
    tri: object
    bary: list
    back: object = None
    corners: list | None = None
    corner_slots: list | None = None


def barycentrics(T: Types, prims: Prims, pixel, prim, *, interpolation: str = "perspective",
                 facing: bool = False) -> Surface:
    """Interpolation weights at the covered samples ``pixel`` where primitives ``prim`` are seen
    (:func:`~phongref.raster.depth.visibility`; see the module docstring); ``facing``: give
    ``Surface.back`` too (the primitive's window-space winding: clockwise is back-facing)."""
    if dr.width(pixel) == 0:
        return Surface(pixel=pixel, tri=T.UInt32(), bary=[T.Float()] * 3, back=T.Bool() if facing else None)
    W = prims.width
    py = pixel // W
    px = pixel - py * W
    rec = unpack(T, prims.surface_record, prim, prims.surface_width)  # one packet gather of the primitive's record
    xs, ys, ws = (SURFACE.floats(T, rec, f"{c}0", f"{c}2") for c in "xyw")
    X, Y = T.Float(px) + 0.5, T.Float(py) + 0.5
    # each edge function in the primitive's own vertex order: the coverage test's canonical
    # order (watertightness) and orientation (the sign cancels in the normalization) are not needed
    es = []
    for i in range(3):
        a, b = (i + 1) % 3, (i + 2) % 3
        es.append((xs[b] - xs[a]) * (Y - ys[a]) - (ys[b] - ys[a]) * (X - xs[a]))
    if interpolation == "perspective":
        es = [e / w for e, w in zip(es, ws)]
    total = es[0] + es[1] + es[2]
    inv = 1.0 / dr.select(total != 0, total, 1.0)
    b = [e * inv for e in es]
    if prims.weights is not None:
        clipped = prim >= prims.n_direct
        k = prim - prims.n_direct
        mapped = [T.Float(0.0)] * 3
        for v in range(3):
            wv = [dr.gather(T.Float, prims.weights[v][j], k, active=clipped) for j in range(3)]
            mapped = [mapped[j] + b[v] * wv[j] for j in range(3)]
        b = [dr.select(clipped, mapped[j], b[j]) for j in range(3)]
    back = from_bits(T, rec[SURFACE.sign], T.Float) > 0 if facing else None
    carried = None
    if prims.surface_width > SURFACE.width:  # the corners' vertex records follow SURFACE_SLOTS
        first = len(SURFACE.names)
        carried = [rec[first + CORNER_SLOTS * v:first + CORNER_SLOTS * (v + 1)] for v in range(3)]
    return Surface(pixel=pixel, tri=from_bits(T, rec[SURFACE.tri], T.UInt32), bary=b, back=back,
                   corners=[from_bits(T, v, T.UInt32) for v in rec[SURFACE.v0:SURFACE.v2 + 1]], corner_slots=carried)
