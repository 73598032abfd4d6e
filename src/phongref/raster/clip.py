"""Primitive set-up: classify, clip against the near plane, project, cull, bound.

Every triangle is classified from its vertices' outcodes (:func:`~phongref.raster.vertex.to_window`):
one wholly outside a frustum plane is dropped (a linear half-space in clip space, so this holds
whatever the sign of w); one with all vertices inside the near plane (z ≥ −w) is *direct*; one
crossing the near plane is cut (:func:`cut_near`): one vertex inside gives one triangle, two
inside give a quad split into two. Every vertex is divided by its w once (Inf or NaN behind the
eye), but only the window coordinates of vertices inside the near plane are ever used: a
non-direct triangle's are masked out before its box is formed, and a piece takes its uncut
vertices' from the same per-vertex arrays a whole triangle does (one projection per vertex, so
a shared edge has the same window coordinates in both: watertight on any backend).

A direct triangle's window coordinates are its vertices' (divided once per vertex, not once per
corner), and it is culled and bounded in the same kernel that classifies it, so only the
primitives that may cover a pixel centre — front-facing (or any, with ``cull = "none"``), of
non-zero area, with a non-empty pixel box — are ever written out (:class:`Prims`).

Each piece of a cut triangle carries its vertices' *weights* over the original triangle's three
vertices, so later stages map barycentrics on a piece back to the original triangle and
interpolate its attributes (as OpenGL does for clipped vertices). A point on a cut edge is
computed from the edge's endpoints in a canonical order (lower vertex index first), so two
triangles sharing that edge get bit-identical points and the coverage stays watertight.
"""

from __future__ import annotations

from dataclasses import dataclass

import drjit as dr

from ..backend import Types, compact, concat
from ..records import Layout, from_bits, pack, unpack, width_for
from ..shade import VERTEX, VERTEX_SLOTS
from .vertex import INSIDE_NEAR, OUTSIDE, WINDOW, Window, project

__all__ = ["Prims", "primitives", "cut_near", "pixel_box", "PRIM_SLOTS", "SURFACE_SLOTS", "PRIM", "SURFACE",
           "CORNER_SLOTS", "pixel_xy"]

#: The 16 slots of a primitive's record (``Prims.record``, :func:`~phongref.backend.pack`): window
#: x, y, NDC z, clip w per vertex, the orientation, the original triangle, and its pixel box as
#: ``xy`` (:func:`pixel_xy`: x0 | y0 << 16) and ``bw`` (its width).
PRIM_SLOTS = ("x0", "x1", "x2", "y0", "y1", "y2", "z0", "z1", "z2", "w0", "w1", "w2", "sign", "tri", "xy", "bw")
#: The slots of a primitive's record for interpolation (``Prims.surface_record``): what
#: :func:`~.interpolate.barycentrics` and the shading read per sample — window x, y and clip w
#: per vertex, the orientation, the original triangle and its three vertices (16 slots, two
#: unused); with the corners' vertex records (Phong shading's positions and normals), each
#: corner's six slots of them after these (32 slots).
SURFACE_SLOTS = ("x0", "x1", "x2", "y0", "y1", "y2", "w0", "w1", "w2", "sign", "tri", "v0", "v1", "v2")
#: Slots of a vertex record (:data:`~phongref.shade.VERTEX_SLOTS`) a surface record carries per corner.
CORNER_SLOTS = len(VERTEX_SLOTS)
#: The two records' slots by name, and their widths (16; a surface record with its corners' 32).
PRIM, SURFACE = Layout(PRIM_SLOTS), Layout(SURFACE_SLOTS)


@dataclass(frozen=True)
class Prims:
    """The primitives to rasterize, in window space.

    ``record``: per primitive one record of :data:`PRIM_SLOTS` — per vertex (0, 1, 2) its window
    x, y (pixels, row 0 at the top), NDC depth z in [−1, 1] and clip w (for perspective-correct
    barycentrics); ``sign``, −1 or +1, the sign of the screen-space area (−1 is counter-clockwise
    in NDC, i.e. front-facing); its original triangle and its pixel box — and ``surface_record``
    what interpolation reads as one of :data:`SURFACE_SLOTS` (pending packet scatters:
    :func:`~.coverage.spans` evaluates them with the boxes' sizes, in one kernel), what later
    stages gather from, ``surface_width`` slots each. ``x0``, ``x1``, ``y0``, ``y1`` (Int32): the
    inclusive box of pixel centres it may cover, inside the image (lazy: what spans sizes from).
    ``tri``: the original triangle of each primitive. Primitives ``[0, n_direct)`` are whole
    triangles, the rest pieces of cut ones, with ``weights[v][j]`` (each [count − n_direct]): the
    weight of original vertex j in piece vertex v (None when nothing was cut). ``triangles``:
    how many triangles were set up; ``pieces``: how many pieces the cut ones gave (before culling).
    """

    x0: object
    x1: object
    y0: object
    y1: object
    tri: object
    n_direct: int
    weights: list | None
    width: int
    height: int
    triangles: int = 0
    pieces: int = 0
    record: object = None
    surface_record: object = None
    surface_width: int = 16

    @property
    def count(self) -> int:
        return dr.width(self.tri)


def pixel_xy(T: Types, x0, y0):
    """A pixel's (x, y) in one UInt32 slot: x | y << 16 (images are at most MAX_SIDE = 16384 samples wide: 16 bits each)."""
    return T.UInt32(x0) | (T.UInt32(y0) << 16)


def pixel_box(T: Types, xs, ys, width: int, height: int, cull: str):
    """Orientation and box of pixel centres of triangles with window coordinates ``xs``, ``ys``.

    Returns (sign, keep, x0, x1, y0, y1): ``keep`` is false for a culled (``cull = "back"``:
    clockwise in NDC), degenerate (zero-area) or empty-boxed triangle.
    """
    area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0])
    sign = dr.select(area > 0, T.Float(1.0), dr.select(area < 0, T.Float(-1.0), T.Float(0.0)))
    keep = sign < 0 if cull == "back" else sign != 0

    def box(vals, size):
        lo = dr.minimum(dr.minimum(vals[0], vals[1]), vals[2])
        hi = dr.maximum(dr.maximum(vals[0], vals[1]), vals[2])
        # clamp in float first: far off-screen vertices must not overflow the integer cast
        lo = dr.clip(dr.ceil(lo - 0.5), -1.0, size + 1.0)
        hi = dr.clip(dr.floor(hi - 0.5), -1.0, size + 1.0)
        return dr.maximum(T.Int32(lo), 0), dr.minimum(T.Int32(hi), size - 1)

    x0, x1 = box(xs, width)
    y0, y1 = box(ys, height)
    return sign, keep & (x1 >= x0) & (y1 >= y0), x0, x1, y0, y1


def primitives(T: Types, clip, win: Window, faces, *, cull: str = "back", corner_records=None) -> Prims:
    """Classify, cut, cull and bound the triangles ``faces`` (see the module docstring).

    ``clip``: per-vertex clip coordinates (x, y, z, w); ``win``: the same vertices in window
    space with their outcodes (:func:`~phongref.raster.vertex.to_window`); ``corner_records``:
    per-vertex records (:func:`~phongref.shade.vertex_records`) whose first
    :data:`CORNER_SLOTS` the surface records carry for each corner, or None. A sample then reads its
    corners' positions and normals with its primitive's record, where they lie together, instead
    of from three vertices' records spread over the mesh (tiny triangles: a cache miss each).
    """
    W, H = win.width, win.height

    def corners(index, active=True):
        """(x, y, z, w, code) of vertices ``index`` from their window records (one packet gather)."""
        slots = unpack(T, win.record, index, WINDOW.width, active)
        return WINDOW.floats(T, slots, "x", "w") + [from_bits(T, slots[WINDOW.code], T.UInt32)]

    # (x, y, code) per corner: what classification reads of the window records
    tri_corners = []
    for f in faces:
        slots = unpack(T, win.record, f, WINDOW.width)
        tri_corners.append((*WINDOW.floats(T, slots, "x", "y"), from_bits(T, slots[WINDOW.code], T.UInt32)))
    codes = [c[2] for c in tri_corners]
    reject = (codes[0] & codes[1] & codes[2] & OUTSIDE) != 0
    n_in = sum(T.UInt32((c & INSIDE_NEAR) != 0) for c in codes)
    is_direct = (n_in == 3) & ~reject
    is_crossing = (n_in > 0) & (n_in < 3) & ~reject
    # a non-direct triangle's window coordinates may be Inf or NaN: zero them (it is not kept)
    xs = [dr.select(is_direct, c[0], 0.0) for c in tri_corners]
    ys = [dr.select(is_direct, c[1], 0.0) for c in tri_corners]
    _, keep, *_ = pixel_box(T, xs, ys, W, H, cull)
    keep &= is_direct
    # one kernel classifies, culls and bounds every triangle: 1 kept, 2 crossing the near plane
    code = T.UInt32(keep) | (T.UInt32(is_crossing) << 1)
    dr.eval(code)
    if dr.max(code)[0] < 2:  # nothing crosses: the codes are the kept triangles' flags
        direct, crossing = compact(T, code), T.UInt32()
    else:
        direct, crossing = compact(T, code & 1), compact(T, code >> 1)
    # the kept triangles' data straight from the per-vertex records (one gather of each vertex index)
    ids = [dr.gather(T.UInt32, f, direct) for f in faces]
    kept_corners = [corners(i) for i in ids]
    parts = [[[c[k] for c in kept_corners] for k in range(4)]]
    tris = [direct]
    n_direct = dr.width(direct)
    weights, pieces = None, 0
    if dr.width(crossing) > 0:
        dr.eval(*clip)  # (the window records hold no clip coordinates)
        ids_c = [dr.gather(T.UInt32, f, crossing) for f in faces]
        cc = [tuple(dr.gather(T.Float, c, i) for c in clip) for i in ids_c]
        piece_clip, piece_w, which, uncut = cut_near(T, cc, ids_c)
        pieces = dr.width(which)
        pw = []  # (x, y, z, w) per piece vertex: an uncut vertex's from the per-vertex records
        for c, (vid, is_uncut) in zip(piece_clip, uncut):
            cut = project(T, c, W, H, win.shift, win.snap)
            own = corners(vid, is_uncut)[:4]
            pw.append(tuple(dr.select(is_uncut, o, q) for o, q in zip(own, cut)))
        _, keep_p, *_ = pixel_box(T, [p[0] for p in pw], [p[1] for p in pw], W, H, cull)
        dr.eval(keep_p, *[v for p in pw for v in p], *[x for w in piece_w for x in w], which)
        kept = compact(T, keep_p)
        if dr.width(kept) > 0:
            g = lambda a: dr.gather(type(a), a, kept)  # noqa: E731
            parts.append([[g(pw[v][k]) for v in range(3)] for k in range(4)])
            weights = [[g(piece_w[v][j]) for j in range(3)] for v in range(3)]
            tris.append(dr.gather(T.UInt32, crossing, g(which)))
    if n_direct == 0 and len(parts) == 1:  # nothing may cover a pixel centre
        empty_i = T.Int32()
        return Prims(x0=empty_i, x1=empty_i, y0=empty_i, y1=empty_i,
                     tri=T.UInt32(), n_direct=0, weights=None, width=W, height=H, triangles=dr.width(faces[0]),
                     pieces=pieces)
    xs, ys, zs, ws = ([concat([p[k][v] for p in parts]) for v in range(3)] for k in range(4))
    tri = concat(tris)
    sign, _, x0, x1, y0, y1 = pixel_box(T, xs, ys, W, H, cull)
    record = pack(T, [*xs, *ys, *zs, *ws, sign, tri, pixel_xy(T, x0, y0), T.UInt32(x1 - x0 + 1)], PRIM.width)
    vids = [dr.gather(T.UInt32, f, tri) for f in faces]
    slots = [*xs, *ys, *ws, sign, tri, *vids]  # SURFACE_SLOTS
    if corner_records is not None:
        slots += [b for v in vids for b in unpack(T, corner_records, v, VERTEX.width)[:CORNER_SLOTS]]
    width = width_for(len(slots))
    surface = pack(T, slots, width)
    return Prims(x0=x0, x1=x1, y0=y0, y1=y1, tri=tri, n_direct=n_direct,
                 weights=weights, width=W, height=H, triangles=dr.width(faces[0]), pieces=pieces, record=record,
                 surface_record=surface, surface_width=width)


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


def cut_near(T: Types, cc, ids):
    """Cut triangles that cross the near plane into the pieces inside it.

    Parameters
    ----------
    cc : list of 3 tuples (x, y, z, w) of Float, each [m]
        Clip coordinates of each crossing triangle's vertices.
    ids : list of 3 UInt32, [m]
        Their global vertex ids (for the canonical order of cut edges).

    Returns
    -------
    (clip, weights, which, uncut)
        ``clip``: 3 tuples (x, y, z, w), one per piece vertex, each [p]; ``weights[v][j]``:
        weight of the crossing triangle's vertex j in piece vertex v; ``which`` (UInt32 [p]):
        the crossing triangle (index into ``cc``) each piece came from; ``uncut``: per piece
        vertex (global vertex id, Bool): whether it is one of the triangle's own vertices (and
        which), not a point on a cut edge.
    """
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
    two_in = ~one_in
    first_uncut = [(ik, one_in), (ia, two_in), (ib, two_in)]
    quad = compact(T, two_in)
    second = [(p_ka, w_ka), (cb, wb), (p_bk, w_bk)]
    second = [(tuple(dr.gather(T.Float, c, quad) for c in p), [dr.gather(T.Float, w[j], quad) for j in range(3)])
              for p, w in second]
    no = dr.zeros(T.Bool, dr.width(quad))
    second_uncut = [(dr.gather(T.UInt32, i, quad), flag) for i, flag in ((ia, no), (ib, ~no), (ib, no))]
    clip = [tuple(concat([first[v][0][i], second[v][0][i]]) for i in range(4)) for v in range(3)]
    weights = [[concat([first[v][1][j], second[v][1][j]]) for j in range(3)] for v in range(3)]
    uncut = [(concat([first_uncut[v][0], second_uncut[v][0]]), concat([first_uncut[v][1], second_uncut[v][1]]))
             for v in range(3)]
    which = concat([dr.arange(T.UInt32, dr.width(one_in)), quad])
    return clip, weights, which, uncut
