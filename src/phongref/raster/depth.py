"""Depth test into a visibility buffer, deterministically.

Single precision: one minimum per pixel of a packed UInt64 key per fragment —
the float32 bit pattern of the window depth (monotone for depth ≥ 0) in the high
32 bits, the primitive id in the low 32 bits. The nearest fragment wins and, at
equal depth, the lower primitive id: the result does not depend on the order in
which triangles or threads arrive.

The minimum is taken without atomics (but for deep overlap), in sweeps over the spans
(:func:`~.coverage.sweep`: one loop per span, no candidate arrays): a first sweep writes
every covered candidate's key to its sample; where as many samples hold a key as
candidates wrote one (a closed mesh with back faces culled), each holds its only key.
Otherwise sweeps write each key below what its sample holds until one writes none: every
write is below the value its lane read, so each such sweep lowers every sample it writes,
and this ends with the minimum whatever order the writes took. After :data:`PLAIN_ROUNDS`
sweeps one atomic minimum settles what is left (pixels under many layers).

Depth modes (``render.depth``): ``standard`` window depth (z/w + 1)/2;
``linear`` the eye-space depth w; ``reversed`` near/w with greater winning (the
key stores −1/w with its bits flipped). Orthographic cameras have w = 1, so they
always use ``standard`` (already linear there).

Double precision keeps all 64 depth bits: a first pass takes the minimum depth
per pixel, a second the lowest primitive id among the fragments at that depth, each
over the candidates :func:`~.coverage.fragments` lists in chunks (:func:`scatter_min`:
the same rounds over a list, then the losers again).
"""

from __future__ import annotations

import drjit as dr

from ..backend import Types, compact, constant, fill
from ..records import as_bits
from .coverage import Spans, fragments, sweep

__all__ = ["visibility", "scatter_min", "chunks", "EMPTY", "DEFAULT_CHUNK", "PLAIN_ROUNDS", "SPARE", "spare_entries",
           "spare_index"]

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
        return ~as_bits(T, depth)
    if mode == "standard":  # NDC [-1, 1] -> [0, 1]; +0.0 turns -0.0 into +0.0 (its bits would sort last)
        depth = dr.maximum(depth * 0.5 + 0.5, 0.0) + 0.0
    return as_bits(T, depth)


def scatter_min(T: Types, target, value, index, active, *, fresh: bool = False, spare: int | None = None,
                winners: bool = True):
    """``target[index] = min(target[index], value)`` for the active lanes, deterministically and
    without atomic operations but for deep overlap (see the module docstring); ``target`` and
    ``value`` are UInt64 or UInt32, ``index`` UInt32 within ``target``. ``fresh``: every entry of
    ``target`` is still the largest value (the first writes need not read it). ``spare``: where
    :data:`SPARE` entries of ``target`` begin that hold no data (:func:`spare_entries`): the lanes
    that write nothing write there instead, so no scatter is masked (a masked scatter branches per
    lane on the CPU, and fragment masks are irregular); None: masked scatters. ``winners``: list
    the winning lanes (a compaction; False: None in their place).

    Returns
    -------
    (lanes, value)
        The active lanes whose value is now their entry's (UInt32: one per entry written, when no
        two active lanes carry the same value to one entry), or None, and ``value`` evaluated (the
        largest value on inactive lanes) to gather from.
    """
    kind = type(value)
    top = kind(_MAX[kind is T.UInt64])
    value = dr.select(active, value, top)  # an inactive lane never loses
    # else write only below what is there (a plain write could undo an earlier call's smaller
    # value); every later write is below the value its lane lost to, so the minimum is kept
    writes = active if fresh else value < dr.gather(kind, target, index)
    if spare is None:
        dr.scatter(target, value, index, active=writes)
    else:
        # a lane that writes nothing writes to a spare entry (and checks its own entry as before)
        dr.scatter(target, value, dr.select(writes, index, spare_index(T, spare, dr.width(value))))
    dr.eval(target, value, index)  # one kernel: the values, their scatter, and the values kept to check
    while True:
        now = dr.gather(kind, target, index)
        # one kernel checks every lane: 1 won, 2 lost, 0 neither (one output)
        code = T.UInt32((value == now) & (value != top)) | (T.UInt32(value < now) << 1)
        dr.eval(code)
        if dr.max(code)[0] < 2:  # no lane lost: the codes are the winners' flags
            return (compact(T, code) if winners else None), value
        losers = compact(T, code >> 1)
        sub_value, sub_index = dr.gather(kind, value, losers), dr.gather(T.UInt32, index, losers)
        for _ in range(PLAIN_ROUNDS):  # the losers again, until none is left
            dr.scatter(target, sub_value, sub_index)
            dr.eval(target)
            again = compact(T, sub_value < dr.gather(kind, target, sub_index))
            sub_value, sub_index = dr.gather(kind, sub_value, again), dr.gather(T.UInt32, sub_index, again)
            dr.eval(sub_value, sub_index)
            if dr.width(again) == 0:
                break
        else:  # deep overlap: the few left settle in one atomic pass (a minimum is order-free too)
            dr.scatter_reduce(dr.ReduceOp.Min, target, sub_value, sub_index)
            dr.eval(target)


#: Rounds of plain re-scatters before the fragments still losing take one atomic minimum: each
#: round settles at least one fragment per pixel written, so a pixel under many layers of
#: fragments (``cull = "none"`` through a dense mesh) would otherwise cost a round per layer.
PLAIN_ROUNDS = 4


_MAX = {True: 0xFFFFFFFFFFFFFFFF, False: 0xFFFFFFFF}

#: Spare entries behind a target's data for the writes of inactive lanes (:func:`scatter_min`):
#: 16 entries (a cache line or two) per block of 2¹⁴ lanes, 64 such in turn, so the blocks that
#: threads run at once write to different lines.
SPARE = 64 * 16


def spare_entries(n: int) -> int:
    """How many entries a target of ``n`` data entries needs with its :data:`SPARE` ones."""
    return n + SPARE


def spare_index(T: Types, spare: int, n: int):
    """The spare entry lane i of ``n`` writes to: the line of its block of 2¹⁴ lanes."""
    return constant(T.UInt32, spare) + ((dr.arange(T.UInt32, n) >> 14) & 63) * 16


def _nearest(T: Types, sp: Spans, width: int, spares: bool, depth_mode: str):
    """Single precision: the visibility buffer of packed keys, written by sweeps (:func:`~.coverage.sweep`),
    and the covered samples (in sample order). ``spares``: idle lanes write to spare entries (the
    CPU, where a masked scatter branches per lane; a GPU predicates a masked store for free).

    The buffer holds the largest key over the rows the spans reach (nothing reads the others).
    A first sweep writes every covered candidate's key to its sample and counts them: where as
    many samples hold a key as candidates wrote one, no sample was written twice (a closed mesh
    with back faces culled) and each holds its only key. Otherwise sweeps write each key below
    what its sample holds until one writes none (each such sweep lowers every sample it writes:
    it ends with the minimum, whatever the order of the writes), and after :data:`PLAIN_ROUNDS`
    of them one atomic minimum settles what is left. Work follows the candidates and the rows
    they reach, not the whole image.
    """
    top = _MAX[True]
    # the buffer holds the rows the spans reach (entry = sample − base), then the spare entries
    base, n = sp.first_row * width, (sp.last_row - sp.first_row + 1) * width
    key = fill(T, T.UInt64, top, spare_entries(n))
    origin = constant(T.UInt32, base)
    spare = n if spares else None

    def target(pix, write):
        """The index a candidate writes to and its mask: its sample, or where it writes nothing (a
        spare entry on the CPU, where a masked scatter branches per lane; masked on a GPU)."""
        at = pix - origin
        if spare is None:
            return at, write
        return dr.select(write, at, spare_index(T, spare, dr.width(pix))), True

    def packed(depth, prim):
        return (T.UInt64(_key_bits(T, depth, depth_mode)) << 32) | T.UInt64(prim)

    def first(pix, prim, depth, active):
        index, mask = target(pix, active)
        dr.scatter(key, packed(depth, prim), index, active=mask)
        return T.UInt32(active)

    def lower(pix, prim, depth, active):
        value = packed(depth, prim)
        below = active & (value < dr.gather(T.UInt64, key, pix - origin, active))
        index, mask = target(pix, below)
        dr.scatter(key, value, index, active=mask)
        return T.UInt32(below)

    def settle(pix, prim, depth, active):
        dr.scatter_reduce(dr.ReduceOp.Min, key, packed(depth, prim), pix - origin, active=active)

    written = dr.sum(sweep(T, sp, width, first, depth_mode=depth_mode))
    at = compact(T, dr.reshape(key, n, shrink=True) != top)
    if int(written[0]) != dr.width(at):  # some sample was written twice
        for _ in range(PLAIN_ROUNDS):
            if int(dr.sum(sweep(T, sp, width, lower, depth_mode=depth_mode))[0]) == 0:
                break
        else:  # deep overlap: one atomic minimum (order-free too)
            sweep(T, sp, width, settle, depth_mode=depth_mode)
    if dr.width(at) == 0:  # slivers and needles may cover no sample
        return T.UInt32(), T.UInt32()
    return at + origin, T.UInt32(dr.gather(T.UInt64, key, at) & 0xFFFFFFFF)


def visibility(T: Types, sp: Spans, width: int, n_pixels: int, *, chunk: int = DEFAULT_CHUNK,
               depth_mode: str = "standard"):
    """The nearest primitive at every covered sample (``chunk``: candidates per pass of double
    precision; single precision sweeps the spans, :func:`_nearest`).

    Returns
    -------
    (pixel, prim) : UInt32 [K], UInt32 [K]
        The covered samples (linear index y · width + x, each once, in no particular order) and
        the primitive seen there.
    """
    if sp.total == 0:
        return T.UInt32(), T.UInt32()
    if not T.double:
        return _nearest(T, sp, width, T.device == "llvm", depth_mode)
    # one chunk reads a sample's entry only where an active fragment wrote it (its fresh scatter,
    # its check and the losers' rounds): then the entries start as they are; several chunks read
    # every entry a later chunk's fragments land on, and take the covered samples from them all
    one = sp.total <= chunk
    # idle lanes write to spare entries on the CPU (a masked scatter branches per lane there); a GPU
    # predicates a masked store for free, and many warps on one spare line would contend: masked there
    spare = n_pixels if T.device == "llvm" else None
    start = (lambda kind, top: dr.empty(kind, spare_entries(n_pixels))) if one else (  # noqa: E731
        lambda kind, top: fill(T, kind, top, spare_entries(n_pixels)))
    nearest = start(T.UInt64, _MAX[True])
    for f0, f1 in chunks(sp.total, chunk):
        pix, _, depth, active, _ = fragments(T, sp, width, f0, f1, depth_mode=depth_mode)
        scatter_min(T, nearest, _key_bits(T, depth, depth_mode), pix, active, fresh=f0 == 0, spare=spare,
                    winners=False)
    vis = fill(T, T.UInt32, EMPTY, spare_entries(n_pixels))
    for f0, f1 in chunks(sp.total, chunk):
        pix, prim, depth, active, _ = fragments(T, sp, width, f0, f1, depth_mode=depth_mode)
        bits = _key_bits(T, depth, depth_mode)
        active &= bits == dr.gather(T.UInt64, nearest, pix, active=active)
        scatter_min(T, vis, prim, pix, active, fresh=f0 == 0, spare=spare, winners=False)
    pixel = compact(T, dr.reshape(vis, n_pixels, shrink=True) != EMPTY)
    return pixel, dr.gather(T.UInt32, vis, pixel)
