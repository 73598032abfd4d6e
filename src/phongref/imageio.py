"""Writing images: PNG (8-bit, clamped) and OpenEXR (linear float)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import SceneError

__all__ = ["to_uint8", "save_png", "save_exr", "srgb_encode"]


def srgb_encode(image: np.ndarray) -> np.ndarray:
    """The sRGB transfer function on linear values in [0, 1]."""
    x = np.clip(image, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def to_uint8(image: np.ndarray, *, srgb: bool = False) -> np.ndarray:
    """[H, W, 3] float → uint8, clamped to [0, 1] and rounded to nearest (linear unless ``srgb``)."""
    x = srgb_encode(image) if srgb else np.clip(image, 0.0, 1.0)
    return np.round(x * 255.0).astype(np.uint8)


def save_png(image: np.ndarray, path: str | Path, *, srgb: bool = False) -> Path:
    from PIL import Image

    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(to_uint8(image, srgb=srgb)).save(path)
    except (OSError, ValueError) as exc:
        raise SceneError("output", str(path), f"cannot be written ({exc})") from None
    return path


def save_exr(image: np.ndarray, path: str | Path) -> Path:
    """Write linear float32 RGB as OpenEXR (through Mitsuba's Bitmap)."""
    import mitsuba as mi

    if mi.variant() is None:
        mi.set_variant("scalar_rgb")
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        mi.Bitmap(np.ascontiguousarray(image, dtype=np.float32), pixel_format=mi.Bitmap.PixelFormat.RGB).write(str(path))
    except (OSError, RuntimeError) as exc:
        raise SceneError("output", str(path), f"cannot be written ({exc})") from None
    return path
