"""Records: several per-element values interleaved in one flat array, for the stages to share.

A stage that hands many values per element to a later one (a vertex's window position and
outcode, a primitive's screen data, a span) writes them as one *record* per element —
``width`` 32-bit slots in single precision, 64-bit in double, a power of two — with one packet
scatter (:func:`pack`), and the later stage reads a record with one packet gather
(:func:`unpack`). On the LLVM backend both matter: a kernel with many output arrays is slow
(beyond about eight, the CPU's write-combining buffers for Dr.Jit's streaming stores are
exhausted: 14 outputs of 110 000 lanes 2.4 ms, the same values packed 0.44 ms, one thread), and
so are many gathers with one index (14 gathers of 1.3 M lanes 7.7 ms, one packet gather of 16
slots 2.9 ms). A slot holds a float's bit pattern or an integer (:func:`as_bits`), exactly:
what comes out is bit for bit what went in.
"""

from __future__ import annotations

import drjit as dr

from .backend import Types

__all__ = ["pack", "unpack", "as_bits", "from_bits", "slot_type", "Layout", "width_for", "capacity", "MAX_ENTRIES"]

#: Dr.Jit's largest array: ``n · width`` slots of one pack must stay below it.
MAX_ENTRIES = 2 ** 32


def capacity(width: int) -> int:
    """How many records of ``width`` slots one pack holds (``n · width`` below :data:`MAX_ENTRIES`)."""
    return (MAX_ENTRIES - 1) // width


def width_for(slots: int) -> int:
    """The slots of a record that holds ``slots`` values: the least power of two ≥ ``slots``."""
    return 1 << max(slots - 1, 0).bit_length()


class Layout:
    """The named slots of a kind of record: ``layout.<name>`` is a slot's index, ``names`` the
    names in slot order, ``width`` the record's slots (the least power of two that holds them: what
    :func:`pack` and :func:`unpack` take). ``layout.floats(T, slots, first, last)`` reads the slots
    named ``first`` … ``last`` (inclusive) of an :func:`unpack` as floats."""

    def __init__(self, names: tuple[str, ...]):
        self.names = tuple(names)
        self.width = width_for(len(self.names))
        for i, name in enumerate(self.names):
            setattr(self, name, i)

    def floats(self, T: Types, slots: list, first: str, last: str) -> list:
        """Slots ``first`` … ``last`` (names, inclusive) of a record read by :func:`unpack`, as ``T.Float``."""
        return [from_bits(T, b, T.Float) for b in slots[getattr(self, first):getattr(self, last) + 1]]


def slot_type(T: Types):
    """The integer type of one record slot: as wide as the working precision's float."""
    return T.UInt64 if T.double else T.UInt32


def as_bits(T: Types, value):
    """``value`` (a working-precision Float, an Int32 or a UInt32) as the bits of one record slot:
    a float's bit pattern, an integer zero-extended; exact both ways (:func:`from_bits`)."""
    kind = type(value)
    if kind is T.Float:
        return dr.reinterpret_array(slot_type(T), value)
    if kind is T.UInt64 and T.double:  # a 64-bit slot holds it as it is
        return value
    if kind not in (T.Int32, T.UInt32):  # another precision's float, a 64-bit integer in 32 bits: not exact
        raise TypeError(f"a record slot holds {T.Float.__name__}, Int32 or UInt32, not {kind.__name__}")
    if kind is T.Int32:
        value = dr.reinterpret_array(T.UInt32, value)
    return T.UInt64(value) if T.double else value


def from_bits(T: Types, bits, kind):
    """The inverse of :func:`as_bits`: the slot ``bits`` as ``kind`` (T.Float, T.Int32 or T.UInt32)."""
    if kind is T.Float:
        return dr.reinterpret_array(kind, bits)
    if T.double:
        bits = T.UInt32(bits)
    return dr.reinterpret_array(kind, bits) if kind is T.Int32 else bits


def pack(T: Types, values, width: int):
    """Records of ``width`` slots (a power of two ≥ len(values)) for ``n`` elements: ``values[k][i]``
    in slot k of record i (:func:`as_bits`; the slots past the values hold 0), as one flat array
    [n · width] written by one packet scatter (pending until evaluated)."""
    n = dr.width(values[0])
    if width & (width - 1) or len(values) > width:
        raise ValueError(f"{len(values)} values in records of {width} slots (a power of two ≥ the values)")
    if n > capacity(width):
        raise OverflowError(f"{n} records of {width} slots exceed Dr.Jit's {MAX_ENTRIES} entries")
    bits = slot_type(T)
    slots = [as_bits(T, v) for v in values]
    if len(slots) < width:
        slots += [bits(0)] * (width - len(slots))
    out = dr.empty(bits, n * width)
    dr.scatter(out, (T.ArrayXu64 if T.double else T.ArrayXu32)(slots), dr.arange(T.UInt32, n))
    return out


def unpack(T: Types, records, index, width: int, active=True) -> list:
    """The slots of records ``index`` (:func:`pack`), each as :func:`as_bits` bits (one packet
    gather; 0 where not ``active``); :func:`from_bits` turns a slot back into its type."""
    got = dr.gather(T.ArrayXu64 if T.double else T.ArrayXu32, records, index, active,
                    shape=(width, dr.width(index)))
    return list(got)
