"""Reading and writing images: PNG (8/16-bit, tagged), OpenEXR (linear float) and ``.npy``.

Every image phongref hands around is linear RGB float32 ``[H, W, 3]``. Files carry
their encoding:

- phongref's PNGs are sRGB-encoded by default and say so (an ``sRGB`` chunk and the
  matching ``gAMA``); ``encoding="linear"`` writes linear values and tags them with
  ``gAMA`` = 1.0. EXR and ``.npy`` are always linear.
- :func:`read_image` with ``encoding="auto"`` honours a PNG's ``sRGB`` chunk (sRGB),
  else its ``gAMA`` chunk (1.0: linear; any other value g: the power 1/g). ``"linear"``,
  ``"srgb"`` and ``"gamma G"`` override the file's tags. Alpha is ignored (never composited).
- Untagged data follows one rule (:func:`auto_encoding`): **integer codes are sRGB, floats are
  linear** — an untagged PNG, a ``uint8`` / ``uint16`` ``.npy`` file and a ``uint8`` / ``uint16``
  array are all read as sRGB codes (what nearly every renderer writes), EXR and float ``.npy``
  or arrays as linear values. The same bytes get the same answer however they arrive.

An encoding is ``"linear"``, ``"srgb"`` or ``"gamma G"`` (stored = linear^(1/G)).
"""

from __future__ import annotations

import math
import struct
import warnings
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SceneError, SceneWarning

__all__ = ["to_uint8", "save_png", "save_exr", "save_npy", "srgb_encode", "srgb_decode", "encode", "decode",
           "quantize", "check_encoding", "LoadedImage", "read_image", "load_image", "from_array", "ENCODINGS",
           "png_tags", "auto_encoding", "IMAGE_SUFFIXES"]

#: What ``encoding=`` accepts when reading (``auto`` reads the file's tags).
ENCODINGS = ("auto", "linear", "srgb")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: The image files phongref reads, in the order a candidate folder is searched.
IMAGE_SUFFIXES = (".png", ".exr", ".npy")


def auto_encoding(integer: bool) -> str:
    """``encoding="auto"`` for data without colour tags: integer codes (an untagged PNG, a
    uint8/uint16 ``.npy`` or array) are ``"srgb"``, float data (EXR, float ``.npy`` or array)
    ``"linear"`` — one rule, so the same values read the same whichever way they come."""
    return "srgb" if integer else "linear"


# ---- transfer functions ------------------------------------------------------------

def srgb_encode(image: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1) on linear values, clamped to [0, 1]."""
    x = np.clip(image, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def srgb_decode(stored: np.ndarray) -> np.ndarray:
    """The inverse of :func:`srgb_encode`: sRGB-encoded values in [0, 1] → linear."""
    x = np.clip(stored, 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


def check_encoding(encoding: str, where: str = "encoding") -> str:
    """``encoding`` if it names a transfer function (linear, srgb, ``gamma G``), else SceneError."""
    if encoding in ("linear", "srgb"):
        return encoding
    if isinstance(encoding, str) and encoding.startswith("gamma "):
        try:
            g = float(encoding[6:])
        except ValueError:
            g = float("nan")
        if math.isfinite(g) and 0.1 <= g <= 10.0:
            return encoding
    raise SceneError(where, encoding, "expected 'linear', 'srgb' or 'gamma G' with 0.1 <= G <= 10")


def _transfer(values: np.ndarray, encoding: str, *, to_linear: bool) -> np.ndarray:
    """The transfer curve of ``encoding`` (or its inverse) on values clamped to [0, 1]."""
    check_encoding(encoding)
    x = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)
    if encoding == "linear":
        return x
    if encoding == "srgb":
        return srgb_decode(x) if to_linear else srgb_encode(x)
    g = float(encoding[6:])
    return np.power(x, g if to_linear else 1.0 / g)


def encode(linear: np.ndarray, encoding: str) -> np.ndarray:
    """Linear values → stored values in [0, 1] under ``encoding`` (clamped first)."""
    return _transfer(linear, encoding, to_linear=False)


def decode(stored: np.ndarray, encoding: str) -> np.ndarray:
    """Stored values in [0, 1] → linear, under ``encoding``."""
    return _transfer(stored, encoding, to_linear=True)


def quantize(stored: np.ndarray, bits: int) -> np.ndarray:
    """Integer codes ``round((2^bits − 1) · clamp(x))`` as float64 (what an 8- or 16-bit file holds)."""
    top = (1 << bits) - 1
    return np.round(np.clip(stored, 0.0, 1.0) * top)


def to_uint8(image: np.ndarray, *, srgb: bool = False) -> np.ndarray:
    """[H, W, 3] float → uint8, clamped to [0, 1] and rounded to nearest (linear unless ``srgb``)."""
    return quantize(encode(image, "srgb" if srgb else "linear"), 8).astype(np.uint8)


# ---- writing ------------------------------------------------------------------------

def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def _tag_chunks(encoding: str) -> bytes:
    if encoding == "srgb":  # the sRGB chunk (perceptual intent) and the gAMA its spec asks to accompany it
        return _chunk(b"sRGB", b"\x00") + _chunk(b"gAMA", struct.pack(">I", 45455))
    # gAMA stores the encoding exponent: stored = linear^(gAMA/100000)
    g = 1.0 if encoding == "linear" else float(encoding[6:])
    return _chunk(b"gAMA", struct.pack(">I", round(100000 / g)))


def save_png(image: np.ndarray, path: str | Path, *, encoding: str | None = None, bits: int = 8,
             srgb: bool | None = None, tagged: bool = True) -> Path:
    """Write [H, W, 3] linear float as an RGB PNG, encoded and tagged.

    Parameters
    ----------
    encoding : str
        ``"srgb"`` (default: sRGB curve, ``sRGB`` + ``gAMA`` chunks), ``"linear"`` (the values
        as they are, ``gAMA`` = 1.0) or ``"gamma G"`` (a pure power, ``gAMA`` = 1/G).
    bits : int
        8 or 16 bits per channel. Values are clamped to [0, 1] and rounded to nearest.
    srgb : bool, optional
        Shorthand for ``encoding="srgb"`` / ``"linear"``.
    tagged : bool
        Write the colour chunks (default). ``False`` writes the stored values untagged, for
        pictures meant to be shown as stored (the report's views of linear values, colour maps).
    """
    if encoding is None:
        encoding = "linear" if srgb is False else "srgb"
    check_encoding(encoding)
    if bits not in (8, 16):
        raise SceneError("bits", bits, "a PNG is written with 8 or 16 bits per channel")
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise SceneError("image", f"shape {img.shape}", "expected [H, W, 3]")
    codes = quantize(encode(img, encoding), bits).astype(">u1" if bits == 8 else ">u2")
    H, W = codes.shape[:2]
    rows = np.concatenate([np.zeros((H, 1), dtype=np.uint8), codes.reshape(H, -1).view(np.uint8)], axis=1)
    data = (_PNG_SIGNATURE + _chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, bits, 2, 0, 0, 0)) + (_tag_chunks(encoding) if tagged else b"")
            + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + _chunk(b"IEND", b""))
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    except OSError as exc:
        raise SceneError("output", str(path), f"cannot be written ({exc})") from None
    return path


def _mitsuba():
    import mitsuba as mi

    if mi.variant() is None:
        mi.set_variant("scalar_rgb")
    return mi


def save_exr(image: np.ndarray, path: str | Path) -> Path:
    """Write linear float32 RGB as OpenEXR (through Mitsuba's Bitmap)."""
    mi = _mitsuba()
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        mi.Bitmap(np.ascontiguousarray(image, dtype=np.float32), pixel_format=mi.Bitmap.PixelFormat.RGB).write(str(path))
    except (OSError, RuntimeError) as exc:
        raise SceneError("output", str(path), f"cannot be written ({exc})") from None
    return path


def save_npy(image: np.ndarray, path: str | Path) -> Path:
    """Write linear float32 [H, W, 3] as a numpy ``.npy`` file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.save(path, np.ascontiguousarray(image, dtype=np.float32))
    except OSError as exc:
        raise SceneError("output", str(path), f"cannot be written ({exc})") from None
    return path


# ---- reading ------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class LoadedImage:
    """An image as read: linear pixels, and what the file stored.

    Attributes
    ----------
    pixels : ndarray, [H, W, 3] float32
        Linear colour (decoded).
    stored : ndarray, [H, W, 3] float64
        The values as stored, in [0, 1] (integer codes / (2^bits − 1) for PNG).
    encoding : str
        The transfer function used to decode (``"linear"``, ``"srgb"``, ``"gamma G"``).
    bits : int or None
        8 or 16 for an integer file, None for float data (EXR, ``.npy``, arrays).
    source : str
        The file name, or ``"<array>"``.
    """

    pixels: np.ndarray
    stored: np.ndarray
    encoding: str
    bits: int | None
    source: str

    def decoded_as(self, encoding: str) -> "LoadedImage":
        """The same stored values decoded with another transfer function."""
        lin = decode(self.stored, encoding).astype(np.float32)
        return LoadedImage(lin, self.stored, encoding, self.bits, self.source)

    def transformed(self, fn) -> "LoadedImage":
        """``fn`` (an index rearrangement: flip, channel order) applied to stored and pixels alike."""
        return LoadedImage(np.ascontiguousarray(fn(self.pixels)), np.ascontiguousarray(fn(self.stored)),
                           self.encoding, self.bits, self.source)


#: How far below zero a float image's value may be without a warning (a renderer's rounding of 0).
NEGATIVE_SLACK = 1e-6


def from_array(image, *, encoding: str = "linear", bits: int | None = None, source: str = "<array>") -> LoadedImage:
    """An in-memory image: ``image`` holds stored values under ``encoding`` (default: linear;
    ``"auto"``: :func:`auto_encoding`, sRGB for integer codes, linear for floats)."""
    a = np.asarray(image)
    # integer codes are those of an 8- or 16-bit file: another integer type (int32 codes 0–255, say)
    # says nothing of its scale, and read as 16-bit codes it would be a near-black image judged
    if a.ndim != 3 or a.shape[2] not in (3, 4) or not np.issubdtype(a.dtype, np.number) \
            or np.issubdtype(a.dtype, np.complexfloating) or a.dtype == np.bool_ \
            or (np.issubdtype(a.dtype, np.integer) and a.dtype not in (np.uint8, np.uint16)):
        raise SceneError("image", f"{source}: shape {a.shape}, dtype {a.dtype}", "expected an [H, W, 3] (or RGBA) "
                         "array of float values or uint8 / uint16 codes")
    integer = np.issubdtype(a.dtype, np.integer)
    if encoding == "auto":
        encoding = auto_encoding(integer)
    if integer:  # integer codes, as an 8- or 16-bit file holds them
        if bits is None:
            bits = 8 if a.dtype.itemsize == 1 else 16
        a = a[..., :3].astype(np.float64) / ((1 << bits) - 1)
    else:
        a = a[..., :3].astype(np.float64)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        count = int(np.count_nonzero(~np.isfinite(a).all(-1)))
        raise SceneError(f"{source} pixel (row {bad[0]}, column {bad[1]})", float(a[tuple(bad)]),
                         f"pixels must be finite; {count} pixel{'s hold' if count != 1 else ' holds'} NaN or Inf")
    if not integer and (a < -NEGATIVE_SLACK).any():  # a linear image has no light below zero: suspicious, read as 0
        count = int(np.count_nonzero((a < -NEGATIVE_SLACK).any(-1)))
        warnings.warn(SceneWarning(f"{source}: {count} pixel{'s hold' if count != 1 else ' holds'} negative values "
                                   f"(down to {float(a.min()):.4g}); they are read as 0"), stacklevel=2)
    stored = np.clip(a, 0.0, 1.0)
    return LoadedImage(decode(stored, encoding).astype(np.float32), stored, check_encoding(encoding), bits, source)


def png_tags(data: bytes) -> dict:
    """The colour tags of PNG bytes: ``bits``, ``srgb`` (bool), ``gamma`` (gAMA/100000 or None), ``iccp`` (bool)."""
    if not data.startswith(_PNG_SIGNATURE):
        raise ValueError("not a PNG file")
    tags = {"bits": None, "srgb": False, "gamma": None, "iccp": False}
    pos = len(_PNG_SIGNATURE)
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR" and len(body) >= 9:
            tags["bits"] = body[8]
        elif kind == b"sRGB":
            tags["srgb"] = True
        elif kind == b"gAMA" and len(body) == 4:
            g = struct.unpack(">I", body)[0]
            tags["gamma"] = g / 100000 if g else None
        elif kind == b"iCCP":
            tags["iccp"] = True
        elif kind in (b"IDAT", b"IEND"):  # colour tags must precede the image data
            break
        pos += 12 + length
    return tags


def _png_encoding(tags: dict) -> str:
    if tags["srgb"]:
        return "srgb"
    g = tags["gamma"]
    if g is None:
        return auto_encoding(True)  # untagged codes: what nearly every renderer writes
    if abs(g - 1.0) < 1e-3:
        return "linear"
    return f"gamma {1.0 / g:.4g}"


def _read_png(path: Path, data: bytes, encoding: str) -> LoadedImage:
    tags = png_tags(data)
    if tags["bits"] == 16:
        import png  # pypng: Pillow reads 16-bit RGB only as 8 bits

        w, h, rows, info = png.Reader(bytes=data).asDirect()
        a = np.vstack([np.asarray(r, dtype=np.uint16) for r in rows]).reshape(h, w, info["planes"])
        top = 65535.0
    else:
        import io

        from PIL import Image

        with Image.open(io.BytesIO(data)) as im:
            im = im.convert("RGBA" if "A" in im.mode or "transparency" in im.info else "RGB")
            a = np.asarray(im)
        top = 255.0
    if a.shape[2] in (1, 2):  # grey (+ alpha)
        a = np.repeat(a[..., :1], 3, axis=2)
    stored = a[..., :3].astype(np.float64) / top
    enc = _png_encoding(tags) if encoding == "auto" else encoding
    return LoadedImage(decode(stored, enc).astype(np.float32), stored, enc, 16 if top > 255 else 8, path.name)


def read_image(path: str | Path, *, encoding: str = "auto") -> LoadedImage:
    """Read a PNG, EXR or ``.npy`` image (see the module docstring for ``encoding``).

    Raises
    ------
    SceneError
        A missing or unreadable file, an unknown format or encoding, a non-RGB array, NaN/Inf pixels.
    """
    path = Path(path)
    if encoding != "auto":
        check_encoding(encoding)
    if path.is_dir():
        raise SceneError("image", str(path), "is a folder; expected a .png, .exr or .npy file")
    if not path.exists():  # before any reader (Mitsuba's EXR reader says it its own way)
        raise SceneError("image", str(path), "cannot be read: no such file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".png":
            return _read_png(path, path.read_bytes(), encoding)
        if suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
        elif suffix == ".exr":
            try:
                mi = _mitsuba()
            except ImportError:  # the light install: EXR is read through Mitsuba's Bitmap
                raise SceneError("image", str(path), "reading EXR needs Mitsuba, phongref's 'render' extra "
                                 "(pip install 'phongref[render]'); without it, store the image as .png "
                                 "(8- or 16-bit) or .npy (float32, linear)") from None
            bmp = mi.Bitmap(str(path))
            arr = np.asarray(bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False))
        else:
            raise SceneError("image", str(path), "unknown image format; expected .png, .exr or .npy")
    except SceneError:
        raise
    except (OSError, ValueError, RuntimeError, EOFError, SyntaxError) as exc:
        raise SceneError("image", str(path), f"cannot be read ({exc.__class__.__name__}: {exc})") from None
    return from_array(arr, encoding=encoding, source=path.name)  # auto: integer codes sRGB, floats linear


def load_image(path: str | Path, *, encoding: str = "auto") -> np.ndarray:
    """Read an image file as linear float32 ``[H, W, 3]`` (PNG 8/16-bit RGB/RGBA, EXR, ``.npy``).

    ``encoding``: ``"auto"`` (the PNG's ``sRGB``/``gAMA`` tags; untagged integer codes sRGB, floats
    linear: :func:`auto_encoding`), ``"linear"`` or ``"srgb"``. Alpha is ignored.
    """
    return read_image(path, encoding=encoding).pixels
