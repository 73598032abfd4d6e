"""Independent references: OpenGL (pyrender/OSMesa), Mitsuba 3 and the exact surface.

Each is a backend of :data:`phongref.backends.BACKENDS`;
``phongref.render(scene, backend="pyrender" | "mitsuba" | ...)`` returns the same
kind of image as ``backend="raster"``: [H, W, 3] float32, linear colour,
pixel-centre sampling, k×k SSAA box-filtered.
"""

from __future__ import annotations

import numpy as np

__all__ = ["box_filter", "split_materials", "coverage_scene", "coverage_request", "coverage_mask"]


def box_filter(image: np.ndarray, k: int) -> np.ndarray:
    """Average k×k blocks of an [H·k, W·k, C] image (the rasterizer's SSAA filter)."""
    if k == 1:
        return image
    H, W = image.shape[0] // k, image.shape[1] // k
    return image.reshape(H, k, W, k, -1).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)


def split_materials(geo):
    """Per material slot of a :class:`~phongref.geometry.Geometry` with faces:
    (slot, (vertices, local faces, normals or None))."""
    out = []
    for i in range(len(geo.materials)):
        F = geo.faces[geo.face_material == i]
        if not len(F):
            continue
        used = np.unique(F)
        remap = np.full(len(geo.vertices), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        out.append((i, (geo.vertices[used], remap[F], None if geo.normals is None else geo.normals[used])))
    return out


def coverage_scene(scene, keep_gouraud: bool = False):
    """``scene`` with every object white and ambient-only under one ambient light, on black.

    Rendered by any backend (``mitsuba-bsdf`` included), covered pixels are 1 and
    the rest 0: a coverage mask that does not depend on how the surface is lit. Phong shading
    stands for Gouraud, except for a backend that draws no Phong (OpenGL's fixed function:
    ``keep_gouraud``); the ambient-only white is 1 exactly in every mode, clamped or not.
    """
    from dataclasses import replace

    from ..scene import Light, Material

    white = Material(ambient=(1.0, 1.0, 1.0), diffuse=(1.0, 1.0, 1.0), specular=(0.0, 0.0, 0.0), shininess=1.0)
    light = Light(kind="directional", direction=(0.0, 0.0, -1.0), ambient=(1.0, 1.0, 1.0), diffuse=(0.0, 0.0, 0.0),
                  specular=(0.0, 0.0, 0.0))
    objects = tuple(replace(o, material=white) for o in scene.objects)
    shading = scene.render.shading if scene.render.shading == "flat" or keep_gouraud else "phong"
    render = replace(scene.render, background=(0.0, 0.0, 0.0), ssaa=1, shading=shading)
    return replace(scene, objects=objects, lights=(light,), render=render)


def coverage_request(scene, backend: str):
    """``(coverage scene, backend name)``: what to render for ``backend``'s coverage mask — its
    :attr:`~phongref.backends.Backend.coverage` stand-in (or itself) drawing :func:`coverage_scene`,
    with Gouraud kept where that backend draws no Phong."""
    from ..backends import get_backend

    name = get_backend(backend).coverage or backend
    keep = "phong" not in get_backend(name).honoured("render.shading")
    return coverage_scene(scene, keep_gouraud=keep), name


def coverage_mask(scene, backend: str):
    """[H, W] bool: the pixel centres ``backend`` covers (see :func:`coverage_scene`)."""
    from ..backends import render

    cover, name = coverage_request(scene, backend)
    return render(cover, backend=name)[..., 0] > 0.5
