"""Independent references: OpenGL (pyrender/OSMesa) and Mitsuba 3.

``phongref.render(scene, backend="pyrender" | "mitsuba" | "mitsuba-bsdf")``
returns the same kind of image as ``backend="raster"``: [H, W, 3] float32,
linear colour, pixel-centre sampling, k×k SSAA box-filtered.
"""

from __future__ import annotations

import numpy as np

__all__ = ["box_filter", "split_objects"]


def box_filter(image: np.ndarray, k: int) -> np.ndarray:
    """Average k×k blocks of an [H·k, W·k, C] image (the rasterizer's SSAA filter)."""
    if k == 1:
        return image
    H, W = image.shape[0] // k, image.shape[1] // k
    return image.reshape(H, k, W, k, -1).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)


def split_objects(geo):
    """Per object of a :class:`~phongref.geometry.Geometry`: (vertices, local faces, normals or None)."""
    out = []
    for i in range(len(geo.materials)):
        F = geo.faces[geo.face_object == i]
        used = np.unique(F)
        remap = np.full(len(geo.vertices), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        out.append((geo.vertices[used], remap[F], None if geo.normals is None else geo.normals[used]))
    return out
