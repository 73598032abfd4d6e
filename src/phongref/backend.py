"""Dr.Jit array types for one device and precision.

All pipeline code is written against a :class:`Types` bundle, so one code path
runs on the LLVM (CPU) and CUDA (GPU) backends, in single or double precision.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache

from ._platform import check_llvm
from .errors import SceneError

__all__ = ["Types", "types", "default_device", "uniforms", "constant", "uniform3", "device_array", "fill", "compact",
           "COMPRESS_MAX",
           "is_transfer", "kernel_counts", "DEVICES"]

DEVICES = ("llvm", "cuda")


@dataclass(frozen=True)
class Types:
    """The Dr.Jit types of one backend; ``Float``/``Array3`` are the working precision (``Float32`` /
    ``Array3f32`` single precision whatever the working one: images are float32)."""

    device: str
    double: bool
    Float: type
    Array3: type
    Float32: type
    Array3f32: type
    Float64: type
    UInt32: type
    UInt64: type
    Int32: type
    Bool: type
    #: Flat arrays of records (:func:`pack`): ``ArrayXu`` / ``ArrayXu64`` of the backend.
    ArrayXu32: type = None
    ArrayXu64: type = None


def default_device() -> str:
    """``$PHONGREF_DEVICE`` if set, else ``"llvm"``."""
    return os.environ.get("PHONGREF_DEVICE", "llvm")


@lru_cache(maxsize=None)
def types(device: str = "llvm", precision: str = "single", *, ad: bool = False) -> Types:
    """The types for ``device`` ("llvm" | "cuda") and ``precision`` ("single" | "double").

    ``ad=True`` gives the autodiff-enabled types (those Mitsuba's ``*_ad_rgb`` variants use).
    """
    import drjit as dr

    if device not in DEVICES:
        raise SceneError("device", device, "expected 'llvm' or 'cuda'")
    if device == "llvm":
        check_llvm()
        import drjit.llvm as m
        import drjit.llvm.ad as m_ad
    else:
        if not dr.has_backend(dr.JitBackend.CUDA):
            raise SceneError("device", device, "no CUDA device is available on this machine")
        import drjit.cuda as m
        import drjit.cuda.ad as m_ad
    m = m_ad if ad else m
    double = precision == "double"
    return Types(
        device=device, double=double,
        Float=m.Float64 if double else m.Float32,
        Array3=m.Array3f64 if double else m.Array3f,
        Float32=m.Float32, Array3f32=m.Array3f, Float64=m.Float64, UInt32=m.UInt32, UInt64=m.UInt64,
        Int32=m.Int32, Bool=m.Bool, ArrayXu32=m.ArrayXu, ArrayXu64=m.ArrayXu64,
    )


def concat(parts):
    """Concatenate flat Dr.Jit arrays, skipping empty ones (``dr.concat`` rejects them)."""
    import drjit as dr

    parts = [p for p in parts if dr.width(p) > 0]
    if not parts:
        raise ValueError("concat: nothing to concatenate")
    return parts[0] if len(parts) == 1 else dr.concat(parts)


#: The :func:`uniforms` made last (least recently used dropped): a frame whose camera, lights or
#: materials did not change finds its constants uploaded already.
UNIFORMS_KEPT = 256
_UNIFORMS: OrderedDict = OrderedDict()


def uniforms(T: Types, values) -> list:
    """Per-frame constants that do not enter the kernel's code: each an opaque one-lane ``T.Float``
    (``dr.opaque``), which a kernel reads once and broadcasts, so a kernel reading them is the same
    kernel whatever their values — a new camera, light or material compiles nothing. (A gather
    from a table per lane would do the same at the price of a gather per lane and value: 15
    constants over 2¹⁹ lanes, 1.2 ms against 0.12 ms for the same kernel with opaque values.)

    The same values (bit for bit, as float64) give the same Dr.Jit variables again, from the last
    :data:`UNIFORMS_KEPT` lists made (variables are immutable: sharing them is safe), so a
    repeated frame uploads none of its constants again."""
    import drjit as dr
    import numpy as np

    flat = np.asarray(values, dtype=np.float64).ravel()
    # the variables' type is all of T they depend on (hashing T costs more)
    got = _kept((T.Float, flat.tobytes()), lambda: [dr.opaque(T.Float, float(v)) for v in flat])
    return [type(v)(v) for v in got]  # new handles of the cached variables: a caller's += changes only its own


def _kept(key, make):
    """The cached value of ``key`` (:data:`UNIFORMS_KEPT` kept, least recently used dropped), made by
    ``make()`` the first time."""
    got = _UNIFORMS.get(key)
    if got is None:
        got = _UNIFORMS[key] = make()
        if len(_UNIFORMS) > UNIFORMS_KEPT:
            _UNIFORMS.popitem(last=False)
    else:
        _UNIFORMS.move_to_end(key)
    return got


def constant(cls, value):
    """An opaque one-lane ``cls`` (a flat Dr.Jit type) holding ``value``: a kernel reads it, so
    its code does not depend on the value (``dr.opaque``). Cached by type and value with
    :func:`uniforms`' constants: a repeated frame uploads none of its counts and offsets again."""
    import drjit as dr

    return cls(_kept((cls, repr(value)), lambda: dr.opaque(cls, value)))  # (repr: −0.0 is not 0.0)


def uniform3(T: Types, v):
    """A 3-vector of :func:`uniforms` (a one-lane ``T.Array3``)."""
    return T.Array3(*uniforms(T, v))


def device_array(cls, values):
    """``cls(values)`` (a flat Dr.Jit array type) from a numpy array placed at a 64-byte boundary.

    Dr.Jit reads the memory of a numpy array in place and tells the compiler how far the pointer
    is aligned, so the kernel's code — and its cache key — would depend on where numpy's
    allocator happened to put the array: warm frames recompiled at random. Every upload goes
    through here, so every array is 64-byte aligned and every frame finds its kernels.
    """
    import numpy as np

    values = np.asarray(values)
    buf = np.empty(values.nbytes + 64, dtype=np.uint8)
    start = (-buf.ctypes.data) % 64
    out = buf[start:start + values.nbytes].view(values.dtype)
    out[...] = values.ravel()
    return cls(out)


def fill(T: Types, cls, value, n: int):
    """A buffer of ``n`` copies of ``value`` (``cls`` a flat array type), written by a parallel kernel.

    Dr.Jit materializes ``dr.full`` with a memset on one thread (an 8 MB visibility buffer:
    0.7 ms against 0.24 ms for this kernel on two cores); the value is opaque, so the kernel is
    the same for every value.
    """
    import drjit as dr

    return dr.select(dr.arange(T.UInt32, n) < constant(T.UInt32, n), constant(cls, value), cls(0))


#: Masks up to this many lanes are compacted by ``dr.compress`` (on the LLVM backend one pass on
#: the calling thread, no kernel launch: 3 µs for 1 280 lanes, 40 µs for 32 768, against 48 and
#: 102 µs for the prefix sum and partition; beyond about 2¹⁶ lanes the parallel partition wins).
COMPRESS_MAX = 1 << 15


def compact(T: Types, mask):
    """The indices of the true lanes of ``mask`` in increasing order (what ``dr.compress`` gives).

    ``mask``: a Bool, or a UInt32 of 0 and 1 (one evaluated 32-bit output is what the LLVM
    backend writes fastest: a kernel writing two Bool arrays took 5 times as long as one writing
    a UInt32 holding both, 148 066 lanes). Up to :data:`COMPRESS_MAX` lanes ``dr.compress``
    itself; beyond, an inclusive prefix sum and one scatter, a stable partition — every lane
    writes once, the true lanes to the front, the false ones behind them — returned as a view of
    its front: a scatter masked by ``mask`` would branch per lane on the CPU (an AVX2 scatter is
    eight scalar stores), and a random mask mispredicts half of those branches (1.29 M lanes,
    40 % set: 5.1 ms masked, 0.9 ms partitioned, one thread).
    """
    import drjit as dr

    n = dr.width(mask)
    if n == 0:
        return T.UInt32()
    flags = isinstance(mask, T.UInt32)
    if n <= COMPRESS_MAX:
        return dr.compress(mask != 0 if flags else mask)
    ones = mask if flags else T.UInt32(mask)
    dr.eval(ones)  # one kernel, one output (the partition reads it again: it must not recompute it)
    end = dr.cumsum(ones)
    dr.eval(end)
    count = int(end[n - 1])
    if count == 0:
        return T.UInt32()
    i = dr.arange(T.UInt32, n)
    if count == n:
        return i
    out = dr.empty(T.UInt32, n)
    # a false lane i goes behind the count true lanes, after the i − end[i] false lanes before it
    dr.scatter(out, i, dr.select(ones != 0, end - 1, constant(T.UInt32, count) + i - end))
    dr.eval(out)
    return dr.reshape(out, count, shrink=True)


def is_transfer(kernel: dict) -> bool:
    """Whether an entry of Dr.Jit's kernel history moves data (a memset or copy: mostly the
    one-value uploads of :func:`uniforms`) rather than computes (the bench and the profile count
    the two apart)."""
    import drjit as dr

    return kernel["type"] in (dr.KernelType.Memset, dr.KernelType.Memcpy)


def kernel_counts(history) -> dict:
    """What entries of Dr.Jit's kernel history did: ``kernels`` (compute launches), ``transfers``
    (:func:`is_transfer`), ``ms`` (their execution time) and ``compiled`` (JIT kernels not found in
    the kernel cache)."""
    import drjit as dr

    moved = sum(1 for k in history if is_transfer(k))
    return {"kernels": len(history) - moved, "transfers": moved,
            "ms": float(sum(float(k.get("execution_time", 0.0)) for k in history)),
            "compiled": sum(1 for k in history if k["type"] == dr.KernelType.JIT and not k.get("cache_hit"))}
