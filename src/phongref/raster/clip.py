"""Clipping against the near plane in homogeneous clip space.

A triangle wholly outside one frustum plane is dropped (a linear half-space in
clip space, so this holds whatever the sign of w). A triangle crossing the near
plane (z ≥ −w) is cut: one vertex inside gives one triangle, two inside give a
quad split into two. No vertex with w ≤ 0 reaches the perspective divide.

Each output vertex carries its *weights* over the original triangle's three
vertices, so later stages map barycentrics on a piece back to the original
triangle and interpolate its attributes (as OpenGL does for clipped vertices).
A point on a cut edge is computed from the edge's endpoints in a canonical order
(lower vertex index first), so two triangles sharing that edge get bit-identical
points and the coverage stays watertight.
"""

from __future__ import annotations

from dataclasses import dataclass

import drjit as dr

from ..backend import Types, concat

__all__ = ["Prims", "clip_near"]


@dataclass
class Prims:
    """Triangles ready for rasterization.

    Attributes
    ----------
    clip : list of 3 tuples (x, y, z, w) of Float, each [S]
        Clip coordinates of each primitive's vertices.
    tri : UInt32, [S]
        The original triangle of each primitive.
    n_direct : int
        Primitives ``[0, n_direct)`` are original triangles; the rest are pieces of cut ones.
    weights : list of 3 lists of 3 Float, each [S − n_direct], or None
        ``weights[v][j]``: weight of original vertex j in piece vertex v.
        Weights of each piece vertex over its original triangle's vertices 0, 1, 2.
    """

    clip: list
    tri: object
    n_direct: int
    weights: list | None

    @property
    def count(self) -> int:
        return dr.width(self.tri)


def _pick(idx, values):
    """values[idx] per lane for idx ∈ {0, 1, 2}."""
    return dr.select(idx == 0, values[0], dr.select(idx == 1, values[1], values[2]))


def _pick4(idx, cs):
    return tuple(_pick(idx, [c[i] for c in cs]) for i in range(4))


def _unit_weight(T: Types, slot):
    one, zero = T.Float(1.0), T.Float(0.0)
    return T.Array3(*(dr.select(slot == j, one, zero) for j in range(3)))


def _cut(T: Types, ix, iy, sx, sy, cx, cy, dx, dy):
    """The point where edge x→y meets the near plane (d = z + w = 0).

    ``ix``, ``iy`` are global vertex ids (for the canonical order), ``sx``, ``sy``
    the slots (0..2) in the original triangle, ``c*`` clip coordinates, ``d*`` plane distances.
    """
    swap = ix > iy
    lo = tuple(dr.select(swap, b, a) for a, b in zip(cx, cy))
    hi = tuple(dr.select(swap, a, b) for a, b in zip(cx, cy))
    d_lo, d_hi = dr.select(swap, dy, dx), dr.select(swap, dx, dy)
    t = d_lo / (d_lo - d_hi)  # the signs differ, so the divisor is never 0
    point = tuple(a + t * (b - a) for a, b in zip(lo, hi))
    s_lo, s_hi = dr.select(swap, sy, sx), dr.select(swap, sx, sy)
    zero = T.Float(0.0)
    w = T.Array3(*(dr.select(s_lo == j, 1.0 - t, zero) + dr.select(s_hi == j, t, zero) for j in range(3)))
    return point, w


def clip_near(T: Types, clip, faces) -> Prims:
    """Cull and clip triangles; see the module docstring.

    Parameters
    ----------
    T : Types
    clip : tuple of 4 Float, [n]
        Per-vertex clip coordinates.
    faces : tuple of 3 UInt32, [m]
        Vertex indices of each triangle.

    Returns
    -------
    Prims
    """
    cv = [tuple(dr.gather(T.Float, c, f) for c in clip) for f in faces]
    d = [c[2] + c[3] for c in cv]
    inside = [dk >= 0 for dk in d]

    def all_out(test):
        return test(cv[0]) & test(cv[1]) & test(cv[2])

    reject = (all_out(lambda c: c[0] > c[3]) | all_out(lambda c: c[0] < -c[3])
              | all_out(lambda c: c[1] > c[3]) | all_out(lambda c: c[1] < -c[3])
              | all_out(lambda c: c[2] > c[3]))
    n_in = T.UInt32(inside[0]) + T.UInt32(inside[1]) + T.UInt32(inside[2])
    is_direct, is_crossing = (n_in == 3) & ~reject, (n_in > 0) & (n_in < 3) & ~reject
    dr.eval(is_direct, is_crossing)  # both masks in one kernel
    direct = dr.compress(is_direct)
    crossing = dr.compress(is_crossing)

    # the unclipped primitives' coordinates straight from the per-vertex arrays (one gather of each
    # vertex index, not a gather of the per-face gathers: those would each be a kernel of their own)
    direct_ids = [dr.gather(T.UInt32, f, direct) for f in faces]
    clip_out = [tuple(dr.gather(T.Float, c, i) for c in clip) for i in direct_ids]
    tri_out = [direct]
    n_direct = dr.width(direct)
    weights = None
    if dr.width(crossing) > 0:
        ids = [dr.gather(T.UInt32, f, crossing) for f in faces]
        cc = [tuple(dr.gather(T.Float, c, crossing) for c in cv[k]) for k in range(3)]
        dc = [cc[k][2] + cc[k][3] for k in range(3)]
        ins = [x >= 0 for x in dc]
        nin = T.UInt32(ins[0]) + T.UInt32(ins[1]) + T.UInt32(ins[2])
        one_in = nin == 1
        # k: the vertex alone on its side (inside if one is inside, else the outside one)
        odd = [ins[j] == one_in for j in range(3)]
        k = dr.select(odd[0], T.UInt32(0), dr.select(odd[1], T.UInt32(1), T.UInt32(2)))
        a = dr.select(k == 2, T.UInt32(0), k + 1)
        b = dr.select(k == 0, T.UInt32(2), k - 1)
        ck, ca, cb = _pick4(k, cc), _pick4(a, cc), _pick4(b, cc)
        dk, da, db = _pick(k, dc), _pick(a, dc), _pick(b, dc)
        ik, ia, ib = _pick(k, ids), _pick(a, ids), _pick(b, ids)
        p_ka, w_ka = _cut(T, ik, ia, k, a, ck, ca, dk, da)
        p_bk, w_bk = _cut(T, ib, ik, b, k, cb, ck, db, dk)
        wk, wa, wb = _unit_weight(T, k), _unit_weight(T, a), _unit_weight(T, b)

        def sel4(mask, x, y):
            return tuple(dr.select(mask, u, v) for u, v in zip(x, y))

        # one inside: (k, I_ka, I_bk); two inside: (I_ka, a, b) and (I_ka, b, I_bk)
        first = [
            (sel4(one_in, ck, p_ka), dr.select(one_in, wk, w_ka)),
            (sel4(one_in, p_ka, ca), dr.select(one_in, w_ka, wa)),
            (sel4(one_in, p_bk, cb), dr.select(one_in, w_bk, wb)),
        ]
        quad = dr.compress(~one_in)
        second = [(p_ka, w_ka), (cb, wb), (p_bk, w_bk)]
        second = [(tuple(dr.gather(T.Float, c, quad) for c in p), [dr.gather(T.Float, w[j], quad) for j in range(3)])
                  for p, w in second]
        clip_out = [
            tuple(concat([clip_out[v][i], first[v][0][i], second[v][0][i]]) for i in range(4))
            for v in range(3)
        ]
        weights = [[concat([first[v][1][j], second[v][1][j]]) for j in range(3)] for v in range(3)]
        tri_out += [crossing, dr.gather(T.UInt32, crossing, quad)]
    tri = concat(tri_out) if any(dr.width(t) for t in tri_out) else direct
    return Prims(clip=clip_out, tri=tri, n_direct=n_direct, weights=weights)
