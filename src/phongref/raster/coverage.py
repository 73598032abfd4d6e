"""Coverage: bounding-box spans and fragment candidates of the set-up primitives.

Each primitive's screen bounding box (the pixel centres it may cover) becomes a
span of candidate fragments; an exclusive prefix sum over the span sizes gives
every candidate a global index, so the work is the sum of the boxes — never the
pixels × triangles cross product. Candidates are produced in chunks of at most
``chunk`` fragments, which bounds memory however large the frame.

Edge functions and the tie-break rule
-------------------------------------
A pixel centre p is inside when all three oriented edge functions are positive,
or zero on an edge that *owns* its boundary. Two rules make a mesh watertight:

* An edge function is always evaluated with the edge's endpoints in a canonical
  order (lexicographic in (x, y)) and then negated if needed, so the two
  triangles sharing an edge compute bit-identical values of opposite sign.
* After orienting each triangle so that its interior is positive, an edge with
  direction d owns its boundary iff d.y > 0, or d.y = 0 and d.x > 0. The two
  triangles sharing an edge traverse it in opposite directions, so exactly one
  owns it: a pixel centre on a shared edge is covered exactly once.
"""

from __future__ import annotations

from dataclasses import dataclass

import drjit as dr

from ..backend import Types, compact
from .clip import Prims

__all__ = ["Spans", "spans", "fragments", "edge_functions", "ROW_SPANS_MIN"]


@dataclass
class Spans:
    """The primitives with a non-empty bounding box, in fragment order.

    ``prim``: index into :class:`~.clip.Prims`; ``x0``, ``y0``, ``bw``: the box's
    top-left pixel and width; ``offset``: exclusive prefix sum of the box sizes
    (UInt64); ``total``: the number of fragment candidates. ``x``, ``y``, ``z``,
    ``sign``: the screen data gathered in this order; ``w`` only for the
    ``reversed`` and ``linear`` depth modes.
    """

    prim: object
    x0: object
    y0: object
    bw: object
    offset: object
    total: int
    x: list
    y: list
    z: list
    sign: object
    w: list | None = None


def spans(T: Types, prims: Prims, *, need_w: bool = False) -> Spans:
    """The primitives' bounding boxes (set up, culled and bounded by :func:`~.clip.primitives`)
    and their fragment offsets; boxes of several rows become row spans (:func:`_row_spans`)."""
    if prims.count == 0:
        return _no_spans(T)
    bw = T.UInt32(prims.x1 - prims.x0 + 1)
    bh = T.UInt32(prims.y1 - prims.y0 + 1)
    count = T.UInt64(bw * bh)
    sp = Spans(prim=dr.arange(T.UInt32, prims.count), x0=T.UInt32(prims.x0), y0=T.UInt32(prims.y0), bw=bw,
               offset=None, total=0, x=prims.x, y=prims.y, z=prims.z, sign=prims.sign,
               w=prims.w if need_w else None)
    # one kernel for the screen data and the boxes: the fragment stage (and the interpolation
    # stage) gather from them, and a lazy source of a gather is evaluated in a kernel of its own
    dr.eval(count, bh, sp.prim, sp.x0, sp.y0, sp.bw, prims.x, prims.y, prims.z, prims.w, prims.sign)
    box_total = int(dr.sum(count)[0])
    rows = int(dr.sum(bh)[0])
    # boxes of several rows waste the corners a triangle leaves empty: then one span per row,
    # cut to the triangle's extent on that row (tighter spans; sub-pixel triangles keep their box)
    if box_total > ROW_SPANS_MIN * rows:
        return _row_spans(T, sp, bh, rows, need_w)
    sp.offset = dr.prefix_sum(count)
    sp.total = box_total
    return sp


#: Row spans replace boxes when the boxes hold more than this many candidates per row.
ROW_SPANS_MIN = 4


def _row_spans(T: Types, box: Spans, bh, rows: int, need_w: bool) -> Spans:
    """One span per pixel row of each box, from the triangle's leftmost to its rightmost crossing
    of the row's pixel-centre line, widened by one pixel on each side and kept inside the box.

    Conservative: a pixel centre the edge test accepts lies between the row's crossings, and the
    one-pixel margin covers their rounding, so the coverage (and watertightness) is the boxes'
    — only candidates the edge test would reject are left out. Rows with no candidate are dropped.
    """
    r = dr.arange(T.UInt32, rows)
    row_start = dr.prefix_sum(bh)
    marks = dr.zeros(T.UInt32, rows)
    dr.scatter(marks, T.UInt32(1), row_start, active=row_start > 0)
    j = dr.cumsum(marks)  # the box of each row (every box has at least one row)
    y = dr.gather(T.UInt32, box.y0, j) + (r - dr.gather(T.UInt32, row_start, j))
    yc = T.Float(y) + 0.5
    xs = [dr.gather(T.Float, v, j) for v in box.x]
    ys = [dr.gather(T.Float, v, j) for v in box.y]
    inf = float("inf")
    lo_x, hi_x = T.Float(inf), T.Float(-inf)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        xa, ya, xb, yb = xs[a], ys[a], xs[b], ys[b]
        hit = (yc >= dr.minimum(ya, yb)) & (yc <= dr.maximum(ya, yb))
        flat = ya == yb
        t = dr.clip((yc - ya) / dr.select(flat, 1.0, yb - ya), 0.0, 1.0)
        xe = dr.fma(t, xb - xa, xa)
        e_lo = dr.select(flat, dr.minimum(xa, xb), xe)
        e_hi = dr.select(flat, dr.maximum(xa, xb), xe)
        lo_x = dr.select(hit, dr.minimum(lo_x, e_lo), lo_x)
        hi_x = dr.select(hit, dr.maximum(hi_x, e_hi), hi_x)
    bx0 = T.Int32(dr.gather(T.UInt32, box.x0, j))
    bx1 = bx0 + T.Int32(dr.gather(T.UInt32, box.bw, j)) - 1
    crossed = lo_x <= hi_x
    # clamp in float before the integer cast (as the boxes do)
    lo = dr.clip(dr.ceil(lo_x - 0.5) - 1.0, -1.0, T.Float(bx1) + 1.0)
    hi = dr.clip(dr.floor(hi_x - 0.5) + 1.0, -1.0, T.Float(bx1) + 1.0)
    x0 = dr.select(crossed, dr.maximum(T.Int32(lo), bx0), bx0)
    x1 = dr.select(crossed, dr.minimum(T.Int32(hi), bx1), bx1)
    keep = x1 >= x0
    dr.eval(keep, x0, x1, y, j)
    live = compact(T, keep)
    if dr.width(live) == 0:
        return _no_spans(T)
    jr = dr.gather(T.UInt32, j, live)
    gp = lambda a: dr.gather(type(a), a, jr)  # noqa: E731
    x0r = dr.gather(T.Int32, x0, live)
    bw = T.UInt32(dr.gather(T.Int32, x1, live) - x0r + 1)
    sp = Spans(prim=gp(box.prim), x0=T.UInt32(x0r), y0=dr.gather(T.UInt32, y, live), bw=bw, offset=None, total=0,
               x=[gp(v) for v in box.x], y=[gp(v) for v in box.y], z=[gp(v) for v in box.z], sign=gp(box.sign),
               w=[gp(v) for v in box.w] if need_w else None)
    count = T.UInt64(bw)
    dr.eval(count, sp.prim, sp.x0, sp.y0, sp.bw, sp.x, sp.y, sp.z, sp.sign, *([sp.w] if need_w else []))
    sp.offset = dr.prefix_sum(count)
    sp.total = int(dr.sum(count)[0])
    return sp


def _no_spans(T: Types) -> Spans:
    empty_f, empty_u = T.Float(), T.UInt32()
    return Spans(prim=empty_u, x0=empty_u, y0=empty_u, bw=empty_u, offset=T.UInt64(), total=0,
                 x=[empty_f] * 3, y=[empty_f] * 3, z=[empty_f] * 3, sign=empty_f)


def _edge(ax, ay, bx, by, px, py):
    """Edge function of a→b at p, evaluated in canonical endpoint order; and b − a."""
    swap = (bx < ax) | ((bx == ax) & (by < ay))
    lx, ly = dr.select(swap, bx, ax), dr.select(swap, by, ay)
    hx, hy = dr.select(swap, ax, bx), dr.select(swap, ay, by)
    e = (hx - lx) * (py - ly) - (hy - ly) * (px - lx)
    return dr.select(swap, -e, e), bx - ax, by - ay


def edge_functions(xs, ys, sign, px, py):
    """Oriented edge functions (positive inside) and the coverage mask.

    ``e[i]`` belongs to the edge opposite vertex i, so ``e[i] / sum(e)`` is the
    screen-space barycentric weight of vertex i.

    Returns
    -------
    (list of 3 Float, Bool)
    """
    es, inside = [], None
    for i in range(3):
        a, b = (i + 1) % 3, (i + 2) % 3
        e, dx, dy = _edge(xs[a], ys[a], xs[b], ys[b], px, py)
        e, dx, dy = e * sign, dx * sign, dy * sign
        owns = (dy > 0) | ((dy == 0) & (dx > 0))
        ok = (e > 0) | ((e == 0) & owns)
        inside = ok if inside is None else inside & ok
        es.append(e)
    return es, inside


def fragments(T: Types, sp: Spans, width: int, f0: int, f1: int, *, depth_mode: str = "standard"):
    """Fragment candidates ``[f0, f1)`` with their coverage and depth.

    Returns
    -------
    pixel : UInt32, [f1 − f0]
        Linear pixel index y · width + x.
    prim : UInt32
        Index into :class:`~phongref.raster.clip.Prims`.
    depth : Float
        ``standard``: NDC depth z/w ∈ [−1, 1], linear in screen space. ``linear``:
        eye-space depth w (the reciprocal of the screen-linear 1/w). ``reversed``:
        −1/w (near/w reversed, negated so that less still wins). Only its order matters.
    active : Bool
        Covered (edge test) and not beyond the far plane.
    sign : Float
        The primitive's orientation (−1 front-facing).
    """
    n = f1 - f0
    i = dr.arange(T.UInt32, n)
    # j: which span each candidate belongs to (marks at span starts, then a running sum)
    marks = dr.zeros(T.UInt32, n)
    # (every offset is below the total: the last chunk needs no upper test, so the frame's
    # fragment count never enters the kernel's code)
    starts = (sp.offset > f0) & (sp.offset < f1) if f1 < sp.total else sp.offset > f0
    dr.scatter(marks, T.UInt32(1), T.UInt32(sp.offset - f0), active=starts)
    # the span holding candidate f0 (offsets strictly increase from 0: the first chunk starts at span 0)
    base = 0 if f0 == 0 else dr.opaque(T.UInt32, int(dr.count(sp.offset <= f0)[0]) - 1)
    j = T.UInt32(base) + dr.cumsum(marks)
    local = T.UInt32(T.UInt64(i) + f0 - dr.gather(T.UInt64, sp.offset, j))
    bw = dr.gather(T.UInt32, sp.bw, j)
    row = local // dr.maximum(bw, 1)  # guard the divisor (SIGFPE kills the process on LLVM)
    px = dr.gather(T.UInt32, sp.x0, j) + (local - row * bw)
    py = dr.gather(T.UInt32, sp.y0, j) + row
    xs = [dr.gather(T.Float, v, j) for v in sp.x]
    ys = [dr.gather(T.Float, v, j) for v in sp.y]
    sign = dr.gather(T.Float, sp.sign, j)
    es, inside = edge_functions(xs, ys, sign, T.Float(px) + 0.5, T.Float(py) + 0.5)
    total = es[0] + es[1] + es[2]
    zs = [dr.gather(T.Float, v, j) for v in sp.z]
    safe = dr.select(total > 0, total, 1.0)
    depth = (es[0] * zs[0] + es[1] * zs[1] + es[2] * zs[2]) / safe
    active = inside & (total > 0) & (depth <= 1.0)
    if depth_mode != "standard":
        ws = [dr.gather(T.Float, v, j) for v in sp.w]
        inv_w = (es[0] / ws[0] + es[1] / ws[1] + es[2] / ws[2]) / safe  # 1/w is linear in screen space
        depth = 1.0 / inv_w if depth_mode == "linear" else -inv_w
    return py * width + px, dr.gather(T.UInt32, sp.prim, j), depth, active, sign
