"""Packed records (phongref.records) and the reused per-frame constants (backend.uniforms)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize("precision", ["single", "double"])
def test01_pack_unpack_is_bit_exact(precision, device):
    """Every slot comes back bit for bit — floats with their sign of zero, infinities, NaN payloads
    and denormals, Int32 with its sign, UInt32 — through one packet scatter and one packet gather,
    at any index (repeated, reversed, masked lanes read 0); unused slots hold 0."""
    import drjit as dr

    from phongref.backend import types
    from phongref.records import from_bits, pack, unpack

    T = types(device, precision)
    ftype = np.float64 if precision == "double" else np.float32
    rng = np.random.default_rng(1)
    n = 1000
    f = rng.standard_normal(n).astype(ftype)
    f[:6] = [0.0, -0.0, np.inf, -np.inf, np.finfo(ftype).tiny / 4, np.nan]
    nan_bits = f.view(np.uint64 if precision == "double" else np.uint32).copy()
    nan_bits[6] = (0x7FF0000000000123 if precision == "double" else 0x7F800123)  # a NaN with a payload
    f = nan_bits.view(ftype)
    i = rng.integers(-2**31, 2**31, n).astype(np.int32)
    u = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
    rec = pack(T, [T.Float(f), T.Int32(i), T.UInt32(u)], 4)
    dr.eval(rec)
    assert dr.width(rec) == 4 * n
    index = np.concatenate([np.arange(n)[::-1], rng.integers(0, n, 500)]).astype(np.uint32)
    active = rng.random(len(index)) < 0.8
    slots = unpack(T, rec, T.UInt32(index), 4, T.Bool(active))
    got_f = np.asarray(from_bits(T, slots[0], T.Float))
    assert np.array_equal(got_f.view(nan_bits.dtype), np.where(active, nan_bits[index], 0))
    assert np.array_equal(np.asarray(from_bits(T, slots[1], T.Int32)), np.where(active, i[index], 0))
    assert np.array_equal(np.asarray(from_bits(T, slots[2], T.UInt32)), np.where(active, u[index], 0))
    assert not np.asarray(slots[3]).any()


def test02_uniforms_repeat_only_for_the_same_bits():
    """The same values give the same (evaluated, opaque) Dr.Jit variables again; a different value,
    or −0.0 for 0.0, gives new ones; and the values are what was asked."""
    from phongref.backend import types, uniforms

    T = types("llvm")
    a, b = uniforms(T, [1.5, 0.0, -2.0]), uniforms(T, [1.5, 0.0, -2.0])
    assert [x.index for x in a] == [x.index for x in b]
    c = uniforms(T, [1.5, -0.0, -2.0])
    assert c[1].index != a[1].index and np.signbit(np.asarray(c[1])[0]) and not np.signbit(np.asarray(a[1])[0])
    d = uniforms(T, np.array([[1.5, 0.25]]))
    assert d[0].index != a[0].index and [float(np.asarray(x)[0]) for x in d] == [1.5, 0.25]


def test03_records_refuse_what_they_cannot_hold():
    """More values than slots, a width that is no power of two, another precision's float or a 64-bit
    integer in a 32-bit slot: an error, never a silent write past the buffer or a cast."""
    import drjit as dr

    from phongref.backend import types
    from phongref.records import as_bits, pack

    T, D = types("llvm", "single"), types("llvm", "double")
    five = [T.UInt32(dr.arange(T.UInt32, 5))] * 5
    with pytest.raises(ValueError, match="5 values in records of 4 slots"):
        pack(T, five, 4)
    with pytest.raises(ValueError, match="power of two"):
        pack(T, five, 6)
    with pytest.raises(TypeError, match="holds Float64, Int32 or UInt32, not Float"):
        as_bits(D, T.Float([0.75, 2.5]))
    with pytest.raises(TypeError, match="not UInt64"):
        as_bits(T, T.UInt64([2**40]))
    assert list(as_bits(D, D.UInt64([2**40]))) == [2**40]  # a 64-bit slot holds it


def test04_a_reused_constant_is_a_callers_own_handle():
    """``uniforms`` hands out new handles of its cached variables: a caller's ``+=`` changes its own
    value, never what the next frame with the same constants gets."""
    from phongref.backend import types, uniforms

    T = types("llvm", "single")
    a = uniforms(T, [2.0])[0]
    a += 1.0
    assert float(a[0]) == 3.0 and float(uniforms(T, [2.0])[0][0]) == 2.0


def test05_more_row_spans_than_a_frame_holds_is_one_scene_error(monkeypatch):
    """Row spans of more rows than Dr.Jit's largest array holds (16 slots each) are one SceneError
    naming the camera, not Dr.Jit's RuntimeError (the limit lowered here to reach it cheaply)."""
    import phongref
    from phongref import SceneError
    from phongref.raster import coverage

    scene = phongref.load_scene(phongref.validate.DEFAULT_SUITE.parent / "scenes" / "sphere.toml")
    monkeypatch.setattr(coverage, "capacity", lambda width: 64 // width)  # records.capacity, for the spans only
    with pytest.raises(SceneError, match="more row spans than the rasterizer holds in one frame"):
        phongref.prepare(scene).render()


def test06_layouts_name_the_slots_the_stages_read(monkeypatch):
    """A layout's slot indices are its names' places and its width the least power of two holding
    them (the window record 8, a primitive's 16, a surface record 16, 32 with its corners); one pack
    holds ``capacity(width)`` records (``n · width`` below Dr.Jit's 2³² entries) and refuses one more."""
    import drjit as dr

    from phongref import records
    from phongref.backend import types
    from phongref.raster.clip import CORNER_SLOTS, PRIM, PRIM_SLOTS, SURFACE, SURFACE_SLOTS
    from phongref.raster.vertex import WINDOW

    assert [records.width_for(n) for n in (1, 2, 3, 5, 8, 9, 14, 16, 17, 32, 33)] == [1, 2, 4, 8, 8, 16, 16, 16, 32,
                                                                                       32, 64]
    assert (WINDOW.width, PRIM.width, SURFACE.width) == (8, 16, 16)
    assert records.width_for(len(SURFACE_SLOTS) + 3 * CORNER_SLOTS) == 32
    assert all(getattr(PRIM, name) == i for i, name in enumerate(PRIM_SLOTS))
    assert (PRIM.sign, PRIM.tri, PRIM.xy, PRIM.bw, SURFACE.sign, SURFACE.tri, SURFACE.v2, WINDOW.code) == (
        12, 13, 14, 15, 9, 10, 13, 4)
    T = types("llvm", "single")
    slots = PRIM.floats(T, [records.as_bits(T, T.Float([float(i)])) for i in range(16)], "y0", "y2")
    assert [s[0] for s in slots] == [3.0, 4.0, 5.0]
    assert records.capacity(16) == 2**28 - 1 and records.capacity(1) == 2**32 - 1
    monkeypatch.setattr(records, "MAX_ENTRIES", 64)  # reach the limit cheaply: 64 entries
    four = [T.UInt32(dr.arange(T.UInt32, 3))] * 4
    assert records.capacity(16) == 3 and dr.width(records.pack(T, four, 16)) == 48
    with pytest.raises(OverflowError, match="4 records of 16 slots"):
        records.pack(T, [T.UInt32(dr.arange(T.UInt32, 4))] * 4, 16)
