"""Coverage: bounding-box spans and fragment candidates of the set-up primitives.

Each primitive's screen bounding box (the pixel centres it may cover) becomes a
span of candidate fragments (or one span per row of the box, cut to the triangle),
so the work is the sum of the spans — never the pixels × triangles cross product.
A frame's depth pass visits them with :func:`sweep` (one loop per span, no candidate
array: memory does not grow with the candidates); :func:`fragments` lists the same
candidates one per lane (an exclusive prefix sum over the span sizes gives each a
global index), the form the sweeps are tested against.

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

from ..backend import Types, constant
from ..errors import SceneError
from ..records import capacity, from_bits, pack, unpack
from .clip import PRIM, Prims, pixel_xy

__all__ = ["Spans", "spans", "fragments", "sweep", "edge_functions", "ROW_SPANS_MIN", "BOX_SWEEP_MAX", "ROW_SLACK"]


@dataclass(frozen=True)
class Spans:
    """The spans of fragment candidates, in fragment order: one per primitive (its pixel box), or
    one per pixel row of each primitive's box (``rows``).

    ``record``: one record of :data:`~.clip.PRIM_SLOTS` per span (:func:`~phongref.backend.pack`)
    — the primitive's window data, and in slots ``xy``, ``bw`` the span's top-left pixel and width;
    with ``rows`` slot ``tri`` holds the span's primitive instead (without, span i *is* primitive
    i and the records are the primitives' own). ``offset``: exclusive prefix sum of the span
    sizes (UInt64); ``total``: the number of fragment candidates; ``count``: of spans;
    ``first_row``, ``last_row``: the rows of pixels the spans reach (inclusive).
    """

    record: object
    offset: object
    total: int
    count: int
    first_row: int
    last_row: int
    rows: bool = False


def spans(T: Types, prims: Prims) -> Spans:
    """The primitives' bounding boxes (set up, culled and bounded by :func:`~.clip.primitives`)
    and their fragment offsets; boxes of several rows become row spans (:func:`_row_spans`)."""
    if prims.count == 0:
        return _no_spans(T)
    bh = T.UInt32(prims.y1 - prims.y0 + 1)
    count = T.UInt64(T.UInt32(prims.x1 - prims.x0 + 1) * bh)
    # one kernel writes the primitives' records (which the fragment and interpolation stages
    # gather from) and the sizes of their boxes; the offsets of boxes and of their rows, then one
    # read of both totals
    y0, y1 = T.Int32(prims.y0), T.Int32(prims.y1)
    dr.eval(count, bh, prims.record, prims.surface_record, y0, y1)
    offset, row_start = dr.prefix_sum(count), dr.prefix_sum(bh)
    reach = dr.min(y0), dr.max(y1), dr.max(count)
    dr.eval(offset, row_start, *reach)
    n = prims.count
    box_total = int(offset[n - 1]) + int(count[n - 1])
    rows = int(row_start[n - 1]) + int(bh[n - 1])
    widest = int(reach[2][0])
    reach = {"first_row": int(reach[0][0]), "last_row": int(reach[1][0])}
    # boxes of several rows waste the corners a triangle leaves empty: then one span per row,
    # cut to the triangle's extent on that row (tighter spans; sub-pixel triangles keep their box);
    # and a box far larger than the rest would hold up its sweep's vector of lanes (sweep)
    if box_total > ROW_SPANS_MIN * rows or widest > BOX_SWEEP_MAX:
        if rows > capacity(PRIM.width):
            raise SceneError("camera", f"{rows} rows of pixels under the frame's triangles",
                             f"more row spans than the rasterizer holds in one frame ({capacity(PRIM.width)}); "
                             "lower camera.width × camera.height or render.ssaa")
        return _row_spans(T, prims, row_start, rows, reach)
    return Spans(record=prims.record, offset=offset, total=box_total, count=n, **reach)


#: Row spans replace boxes when the boxes hold more than this many candidates per row.
ROW_SPANS_MIN = 4
#: Row spans replace boxes when a box holds more candidates than this: a sweep's lanes run in
#: vectors (8 on AVX2) until the longest is done, so one large box among tiny ones (a ground quad
#: under a dense scan) would keep its vector's other lanes idle for all of its candidates.
BOX_SWEEP_MAX = 64
#: A row span's crossing x is widened by this × (|xb − xa| + |xa|): a bound on float rounding of the
#: crossing (a few units of the last place in single precision; generous in double).
ROW_SLACK = 2.0 ** -20


def _row_spans(T: Types, prims: Prims, row_start, rows: int, reach: dict) -> Spans:
    """One span per pixel row of each box, from the triangle's leftmost to its rightmost crossing
    of the row's pixel-centre line, widened by one pixel on each side and kept inside the box.

    Conservative: a pixel centre the edge test accepts lies between the row's crossings, and the
    one-pixel margin covers their rounding, so the coverage (and watertightness) is the boxes'
    — only candidates the edge test would reject are left out. A row whose span would be empty
    (rounding, at a box's edge) keeps one candidate inside the box, so that every row is a span:
    one kernel writes the spans' records, with no compaction (and no read of how many are left).
    ``row_start``: the exclusive prefix sum of the boxes' heights; ``reach``: the rows they reach.
    """
    r = dr.arange(T.UInt32, rows)
    marks = dr.zeros(T.UInt32, rows)
    dr.scatter(marks, T.UInt32(1), row_start, active=row_start > 0)
    j = dr.cumsum(marks)  # the box of each row (every box has at least one row)
    box = unpack(T, prims.record, j, PRIM.width)
    xs, ys = PRIM.floats(T, box, "x0", "x2"), PRIM.floats(T, box, "y0", "y2")
    xy = from_bits(T, box[PRIM.xy], T.UInt32)
    y = (xy >> 16) + (r - dr.gather(T.UInt32, row_start, j))
    yc = T.Float(y) + 0.5
    inf = float("inf")
    lo_x, hi_x = T.Float(inf), T.Float(-inf)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        xa, ya, xb, yb = xs[a], ys[a], xs[b], ys[b]
        hit = (yc >= dr.minimum(ya, yb)) & (yc <= dr.maximum(ya, yb))
        flat = ya == yb
        t = dr.clip((yc - ya) / dr.select(flat, 1.0, yb - ya), 0.0, 1.0)
        xe = dr.fma(t, xb - xa, xa)
        # the crossing's rounding grows with the edge's coordinates (a vertex far off-screen): the
        # span is widened by a bound on it (the edge test decides coverage; a wider span costs a
        # candidate or two, never a pixel)
        slack = (dr.abs(xb - xa) + dr.abs(xa)) * ROW_SLACK
        e_lo = dr.select(flat, dr.minimum(xa, xb), xe - slack)
        e_hi = dr.select(flat, dr.maximum(xa, xb), xe + slack)
        lo_x = dr.select(hit, dr.minimum(lo_x, e_lo), lo_x)
        hi_x = dr.select(hit, dr.maximum(hi_x, e_hi), hi_x)
    bx0 = T.Int32(xy & 0xFFFF)
    bx1 = bx0 + T.Int32(from_bits(T, box[PRIM.bw], T.UInt32)) - 1
    crossed = lo_x <= hi_x
    # clamp in float before the integer cast (as the boxes do)
    lo = dr.clip(dr.ceil(lo_x - 0.5) - 1.0, -1.0, T.Float(bx1) + 1.0)
    hi = dr.clip(dr.floor(hi_x - 0.5) + 1.0, -1.0, T.Float(bx1) + 1.0)
    x0 = dr.select(crossed, dr.minimum(dr.maximum(T.Int32(lo), bx0), bx1), bx0)
    x1 = dr.select(crossed, dr.maximum(dr.minimum(T.Int32(hi), bx1), x0), bx1)
    count = T.UInt64(T.UInt32(x1 - x0 + 1))
    # the primitive's record with its row's span in the last slots
    record = pack(T, box[:PRIM.tri] + [j, pixel_xy(T, x0, y), T.UInt32(x1 - x0 + 1)], PRIM.width)
    dr.eval(record, count)
    offset = dr.prefix_sum(count)
    dr.eval(offset)
    return Spans(record=record, offset=offset, total=int(offset[rows - 1]) + int(count[rows - 1]), count=rows,
                 rows=True, **reach)


def _no_spans(T: Types) -> Spans:
    return Spans(record=None, offset=T.UInt64(), total=0, count=0, first_row=0, last_row=-1)


def _canonical(ax, ay, bx, by):
    """Edge a→b's endpoints in canonical order (lexicographic in (x, y)): (swapped, lx, ly, hx, hy)."""
    swap = (bx < ax) | ((bx == ax) & (by < ay))
    return (swap, dr.select(swap, bx, ax), dr.select(swap, by, ay), dr.select(swap, ax, bx),
            dr.select(swap, ay, by))


def _owns(dx, dy):
    """Whether an oriented edge of direction (dx, dy) owns its boundary (the tie-break rule)."""
    return (dy > 0) | ((dy == 0) & (dx > 0))


def _edge(ax, ay, bx, by, px, py):
    """Edge function of a→b at p, evaluated in canonical endpoint order; and b − a."""
    swap, lx, ly, hx, hy = _canonical(ax, ay, bx, by)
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
        ok = (e > 0) | ((e == 0) & _owns(dx, dy))
        inside = ok if inside is None else inside & ok
        es.append(e)
    return es, inside


def _depth(es, inside, zs, ws, depth_mode: str):
    """A candidate's depth (see :func:`fragments`) from its oriented edge functions ``es``, and
    whether it is active: covered (``inside``), of a triangle of positive area, not beyond the far
    plane. One expression for :func:`fragments` and :func:`sweep`: the same bits from both."""
    total = es[0] + es[1] + es[2]
    safe = dr.select(total > 0, total, 1.0)
    depth = (es[0] * zs[0] + es[1] * zs[1] + es[2] * zs[2]) / safe
    active = inside & (total > 0) & (depth <= 1.0)
    if depth_mode != "standard":
        inv_w = (es[0] / ws[0] + es[1] / ws[1] + es[2] / ws[2]) / safe  # 1/w is linear in screen space
        depth = 1.0 / inv_w if depth_mode == "linear" else -inv_w
    return depth, active


def _window_data(T: Types, span: list):
    """A span record's (:data:`~.clip.PRIM_SLOTS`) window data: x, y, z, w per vertex and the orientation."""
    return (PRIM.floats(T, span, "x0", "x2"), PRIM.floats(T, span, "y0", "y2"), PRIM.floats(T, span, "z0", "z2"),
            PRIM.floats(T, span, "w0", "w2"), from_bits(T, span[PRIM.sign], T.Float))


def fragments(T: Types, sp: Spans, width: int, *, depth_mode: str = "standard"):
    """Every fragment candidate of ``sp``, one per lane, with its coverage and depth: what
    :func:`sweep` visits, listed (the form the sweeps are tested against; a frame never lists them).

    Returns
    -------
    pixel : UInt32, [sp.total]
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
    i = dr.arange(T.UInt32, sp.total)
    # j: which span each candidate belongs to (marks at span starts but the first, then a running sum;
    # offsets strictly increase from 0)
    marks = dr.zeros(T.UInt32, sp.total)
    dr.scatter(marks, T.UInt32(1), T.UInt32(sp.offset), active=sp.offset > 0)
    j = dr.cumsum(marks)
    span = unpack(T, sp.record, j, PRIM.width)  # one packet gather of the span's record
    local = T.UInt32(T.UInt64(i) - dr.gather(T.UInt64, sp.offset, j))
    xy = from_bits(T, span[PRIM.xy], T.UInt32)
    if sp.rows:  # a span of one row
        px, py = (xy & 0xFFFF) + local, xy >> 16
    else:
        bw = from_bits(T, span[PRIM.bw], T.UInt32)
        if T.device == "llvm":
            # the CPU has no vector integer division (LLVM emits eight scalar ones): divide in
            # float64, exact here — local < 2²⁶ and bw ≤ 2¹⁴ put local / bw at least 2⁻¹⁴ from
            # the next integer, far more than its rounding error — and floor
            row = T.UInt32(dr.floor(T.Float64(local) / T.Float64(bw)))
        else:
            row = local // dr.maximum(bw, 1)  # guard the divisor (SIGFPE kills the process on LLVM)
        px, py = (xy & 0xFFFF) + (local - row * bw), (xy >> 16) + row
    xs, ys, zs, ws, sign = _window_data(T, span)
    es, inside = edge_functions(xs, ys, sign, T.Float(px) + 0.5, T.Float(py) + 0.5)
    depth, active = _depth(es, inside, zs, ws, depth_mode)
    prim = from_bits(T, span[PRIM.tri], T.UInt32) if sp.rows else j
    return py * width + px, prim, depth, active, sign


def sweep(T: Types, sp: Spans, width: int, visit, *, depth_mode: str = "standard"):
    """Every fragment candidate of ``sp`` in one kernel: one lane per span, a loop over its pixels.

    What :func:`fragments` computes per candidate — the same coverage and depth, bit for bit on
    the CPU (an edge function that is exactly 0 may carry the other sign of zero, which neither
    reads) — but the span's record is read once and its edge set-up (canonical endpoint
    order, orientation, ownership; for a row span the row's terms too) done once per span, not per
    candidate, and no candidate array is made: no running sum to find each candidate's span, no
    record gather per candidate (1 280 triangles at 1024²: the candidates' kernels 2.3 ms, the
    sweep 1.0 ms, one frame's kernel history). A box span walks its box row by row; a row span its row.

    ``visit(pixel, prim, depth, active, sign)`` is traced once, inside the loop, for a candidate per
    lane (the arguments as :func:`fragments` returns them); it makes the loop's side effects
    (scatters) and returns a UInt32 to count per candidate, or None.

    Returns
    -------
    UInt32 [spans]
        Per span, the sum of what ``visit`` returned over its candidates (0 where it returns None).
    """
    n = sp.count
    s = dr.arange(T.UInt32, n)
    span = unpack(T, sp.record, s, PRIM.width)  # one packet gather per span
    xs, ys, zs, ws, sign = _window_data(T, span)
    xy, bw = from_bits(T, span[PRIM.xy], T.UInt32), from_bits(T, span[PRIM.bw], T.UInt32)
    x0, y0 = xy & 0xFFFF, xy >> 16
    x1 = x0 + bw - 1
    if sp.rows:
        prim, count = from_bits(T, span[PRIM.tri], T.UInt32), bw
    else:  # a box: its candidates are its offsets' difference (the last box's end is the total)
        last = s + 1 == constant(T.UInt32, n)  # (opaque: the count never enters the kernel's code)
        nxt = dr.gather(T.UInt64, sp.offset, dr.select(last, s, s + 1))
        count = T.UInt32(dr.select(last, constant(T.UInt64, sp.total), nxt) - dr.gather(T.UInt64, sp.offset, s))
        prim = s
    # each edge in canonical endpoint order, oriented (positive inside): e = k − m·(x − lx) with
    # k = s'·(hx − lx)(y − ly), m = s'·(hy − ly), s' = ±1 — bit for bit fragments()' s'·((hx − lx)(y − ly)
    # − (hy − ly)(x − lx)), since a product or difference negated is the negated result, exactly
    # (where the compiler fuses no product into a difference: the LLVM backend's IR has none; a
    # GPU's assembler may fuse the two forms differently — tests/test_raster_depth.py test10 on CUDA)
    edges = []
    for i in range(3):
        a, b = (i + 1) % 3, (i + 2) % 3
        ax, ay, bx, by = xs[a], ys[a], xs[b], ys[b]
        swap, lx, ly, hx, hy = _canonical(ax, ay, bx, by)
        turn = dr.select(swap, -sign, sign)
        edges.append((hx - lx, ly, (hy - ly) * turn, lx, turn, _owns((bx - ax) * sign, (by - ay) * sign)))
    if sp.rows:  # the row's terms once
        Y0 = T.Float(y0) + 0.5
        ks = [(d * (Y0 - ly)) * turn for d, ly, _, _, turn, _ in edges]

    def body(i, x, y, acc):
        X, Y = T.Float(x) + 0.5, T.Float(y) + 0.5
        es, inside = [], None
        for k, (d, ly, m, lx, turn, owns) in enumerate(edges):
            kk = ks[k] if sp.rows else (d * (Y - ly)) * turn
            e = kk - m * (X - lx)
            ok = (e > 0) | ((e == 0) & owns)
            inside = ok if inside is None else inside & ok
            es.append(e)
        depth, active = _depth(es, inside, zs, ws, depth_mode)
        got = visit(y * width + x, prim, depth, active, sign)
        if got is not None:
            acc = acc + got
        wrap = x >= x1  # the next candidate starts the box's next row
        return i + 1, dr.select(wrap, x0, x + 1), dr.select(wrap, y + 1, y), acc

    state = (T.UInt32(0), T.UInt32(x0), T.UInt32(y0), dr.zeros(T.UInt32, n))
    _, _, _, acc = dr.while_loop(state, lambda i, x, y, acc: i < count, body)
    return acc
