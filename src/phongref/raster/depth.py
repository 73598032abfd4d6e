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

Double precision keeps all 64 depth bits: the same sweeps take the minimum depth per
sample, then the lowest primitive id among its candidates at that depth; the first sweep
writes each candidate's primitive beside its depth, so where it wrote every covered sample
once (a closed mesh with back faces culled) that is the answer and the second minimum is
not needed. Either way no
candidate array is made, so a frame's memory is its buffers over the rows it reaches,
however many candidates it has.
"""

from __future__ import annotations

import drjit as dr

from ..backend import Types, compact, constant, fill
from ..errors import BackendError
from ..records import as_bits
from .coverage import Spans, sweep

__all__ = ["visibility", "PLAIN_ROUNDS", "SPARE", "spare_entries", "spare_index"]


def _key_bits(T: Types, depth, mode: str):
    """Unsigned bits whose order is the depth order (less wins)."""
    if mode == "reversed":  # depth = −1/w < 0: flip every bit so that the order of negatives is kept
        return ~as_bits(T, depth)
    if mode == "standard":  # NDC [-1, 1] -> [0, 1]; +0.0 turns -0.0 into +0.0 (its bits would sort last)
        depth = dr.maximum(depth * 0.5 + 0.5, 0.0) + 0.0
    return as_bits(T, depth)


#: Rounds of plain re-scatters before the fragments still losing take one atomic minimum: each
#: round settles at least one fragment per pixel written, so a pixel under many layers of
#: fragments (``cull = "none"`` through a dense mesh) would otherwise cost a round per layer.
PLAIN_ROUNDS = 4


_MAX = {True: 0xFFFFFFFFFFFFFFFF, False: 0xFFFFFFFF}

#: Spare entries behind a buffer's data for the writes of idle lanes (:func:`_nearest`):
#: 16 entries (a cache line or two) per block of 2¹⁴ lanes, 64 such in turn, so the blocks that
#: threads run at once write to different lines.
SPARE = 64 * 16


def spare_entries(n: int) -> int:
    """How many entries a buffer of ``n`` data entries needs with its :data:`SPARE` ones."""
    return n + SPARE


def spare_index(T: Types, spare: int, n: int):
    """The spare entry lane i of ``n`` writes to: the line of its block of 2¹⁴ lanes."""
    return constant(T.UInt32, spare) + ((dr.arange(T.UInt32, n) >> 14) & 63) * 16


def _nearest(T: Types, sp: Spans, width: int, spares: bool, depth_mode: str):
    """The visibility buffer, written by sweeps (:func:`~.coverage.sweep`), and the covered samples
    (in sample order) with the primitive seen at each. ``spares``: idle lanes write to spare entries
    (the CPU, where a masked scatter branches per lane; a GPU predicates a masked store for free).

    Single precision takes one minimum of packed keys (depth bits above the primitive id); double
    precision two: of the depth's 64 bits, then of the primitive id among the candidates at that
    depth (``minimum`` below, each). The buffers hold the rows the spans reach (nothing reads the
    others): work follows the candidates and those rows, not the whole image.
    """
    # the buffers hold the rows the spans reach (entry = sample − base), then the spare entries
    base, n = sp.first_row * width, (sp.last_row - sp.first_row + 1) * width
    origin = constant(T.UInt32, base)
    spare = n if spares else None

    def target(pix, write):
        """The index a candidate writes to and its mask: its sample, or where it writes nothing (a
        spare entry on the CPU, where a masked scatter branches per lane; masked on a GPU)."""
        at = pix - origin
        if spare is None:
            return at, write
        return dr.select(write, at, spare_index(T, spare, dr.width(pix))), True

    def count(visit):
        """Run a sweep; how many candidates its ``visit`` counted (summed in 64 bits: no wrap)."""
        return int(dr.sum(T.UInt64(sweep(T, sp, width, visit, depth_mode=depth_mode)))[0])

    def minimum(kind, value, covered=None, beside=None):
        """A buffer of ``kind`` (UInt64 or UInt32) holding per sample the least ``value(pixel, prim,
        depth, active) → (v, active)`` of its candidates (the largest ``kind`` where none is
        active), and the samples that hold one. ``covered``: those samples, if known already —
        then every one of them must have an active candidate and no other sample may. A first sweep
        writes every active candidate's value to its sample and counts them: where as many samples
        hold a value as candidates wrote one, no sample was written twice and each holds its only
        value. Otherwise sweeps write each value below what its sample holds until one writes none
        (each such sweep lowers every sample it writes: it ends with the minimum, whatever the order
        of the writes), and after :data:`PLAIN_ROUNDS` of them one atomic minimum settles the rest.
        ``beside(index, prim, mask)``: more the first sweep writes where it writes a value. Returns
        (buffer, covered, whether the first sweep wrote each covered sample once)."""
        top = _MAX[kind is T.UInt64]
        buf = fill(T, kind, top, spare_entries(n))

        def first(pix, prim, depth, active, sign):
            v, active = value(pix, prim, depth, active)
            index, mask = target(pix, active)
            dr.scatter(buf, v, index, active=mask)
            if beside is not None:
                beside(index, prim, mask)
            return T.UInt32(active)

        def lower(pix, prim, depth, active, sign):
            v, active = value(pix, prim, depth, active)
            below = active & (v < dr.gather(kind, buf, pix - origin, active))
            index, mask = target(pix, below)
            dr.scatter(buf, v, index, active=mask)
            return T.UInt32(below)

        def settle(pix, prim, depth, active, sign):
            v, active = value(pix, prim, depth, active)
            dr.scatter_reduce(dr.ReduceOp.Min, buf, v, pix - origin, active=active)

        written = count(first)
        if covered is None:
            covered = compact(T, dr.reshape(buf, n, shrink=True) != top)
        elif written < dr.width(covered):  # a covered sample without its value: never silently
            raise BackendError(f"the rasterizer's depth pass: {dr.width(covered) - written} covered samples found "
                               "no candidate at their nearest depth (two kernels computed a depth differently); "
                               "please report this")
        once = written == dr.width(covered)
        if not once:  # some sample was written twice
            for _ in range(PLAIN_ROUNDS):
                if count(lower) == 0:
                    break
            else:  # deep overlap: one atomic minimum (order-free too)
                sweep(T, sp, width, settle, depth_mode=depth_mode)
        return buf, covered, once

    def bits(depth):
        return _key_bits(T, depth, depth_mode)

    if not T.double:  # one key: the depth's 32 bits above the primitive id
        key, at, _ = minimum(T.UInt64, lambda pix, prim, depth, active: (
            (T.UInt64(bits(depth)) << 32) | T.UInt64(prim), active))
        if dr.width(at) == 0:  # slivers and needles may cover no sample
            return T.UInt32(), T.UInt32()
        return at + origin, T.UInt32(dr.gather(T.UInt64, key, at) & 0xFFFFFFFF)
    # the first sweep writes each candidate's primitive too: where it wrote each covered sample once,
    # that is the answer (a closed mesh with back faces culled), with no second minimum
    seen = fill(T, T.UInt32, _MAX[False], spare_entries(n))
    near, at, once = minimum(T.UInt64, lambda pix, prim, depth, active: (bits(depth), active),
                             beside=lambda index, prim, mask: dr.scatter(seen, prim, index, active=mask))
    if dr.width(at) == 0:
        return T.UInt32(), T.UInt32()
    if once:
        return at + origin, dr.gather(T.UInt32, seen, at)
    # the lowest primitive id among the candidates at the nearest depth (every covered sample has one)
    vis, _, _ = minimum(T.UInt32, lambda pix, prim, depth, active: (
        prim, active & (bits(depth) == dr.gather(T.UInt64, near, pix - origin, active))), covered=at)
    return at + origin, dr.gather(T.UInt32, vis, at)


def visibility(T: Types, sp: Spans, width: int, *, depth_mode: str = "standard", spares: bool | None = None):
    """The nearest primitive at every covered sample (:func:`_nearest`; see the module docstring).
    ``spares``: idle lanes write to spare entries instead of masked scatters (None: on the CPU only).

    Returns
    -------
    (pixel, prim) : UInt32 [K], UInt32 [K]
        The covered samples (linear index y · width + x, each once, in increasing order) and the
        primitive seen there.
    """
    if sp.total == 0:
        return T.UInt32(), T.UInt32()
    return _nearest(T, sp, width, T.device == "llvm" if spares is None else spares, depth_mode)
