"""The rasterizer, stage by stage: scene → image.

vertex (to clip space) → clip (near plane) → coverage (spans, edge functions)
→ depth (visibility buffer) → interpolate (barycentrics) → shade → resolve
(background, clamp, SSAA box filter).
"""

from __future__ import annotations

import drjit as dr
import numpy as np

from ..backend import Types, default_device, types
from ..camera import projection_matrix, view_matrix
from ..geometry import assemble, requirements
from ..scene import Scene
from ..shade import DeviceGeometry, Lighting, shade_surface
from .clip import clip_near
from .coverage import fragments, spans, to_screen
from .depth import DEFAULT_CHUNK, visibility
from .interpolate import barycentrics
from .vertex import to_clip

__all__ = ["render_raster", "rasterize", "coverage_counts", "box_filter"]


def rasterize(T: Types, scene: Scene, dg: DeviceGeometry, *, chunk: int = DEFAULT_CHUNK):
    """Run vertex → clip → coverage → depth → interpolate at the sample resolution.

    Returns
    -------
    (Surface, dict)
        The visible surface per covered sample, and counts for diagnostics.
    """
    cam, k = scene.camera, scene.render.ssaa
    W, H = cam.width * k, cam.height * k
    view_proj = projection_matrix(cam) @ view_matrix(cam)
    clip = to_clip(T, dg.vertices, view_proj)
    prims = clip_near(T, clip, dg.faces)
    screen = to_screen(T, prims, W, H)
    depth_mode = scene.render.depth if cam.projection == "perspective" else "standard"
    sp = spans(T, screen, cull=scene.render.cull, need_w=depth_mode != "standard")
    vis = visibility(T, sp, W, W * H, chunk=chunk, depth_mode=depth_mode)
    surface = barycentrics(T, prims, screen, vis, interpolation=scene.render.interpolation)
    stats = {"triangles": dr.width(dg.faces[0]), "primitives": prims.count,
             "clipped_pieces": prims.count - prims.n_direct, "fragments": sp.total,
             "covered": dr.width(surface.pixel)}
    return surface, stats


def box_filter(T: Types, channel, width: int, height: int, k: int):
    """Average k×k samples per pixel (a gather per sample, in a fixed order: deterministic).

    ``channel`` is [width·k · height·k] in row-major sample order; returns [width · height].
    """
    if k == 1:
        return channel
    i = dr.arange(T.UInt32, width * height)
    y = i // width
    x = i - y * width
    base = y * (k * k * width) + x * k
    acc = T.Float32(0.0)
    for sy in range(k):
        for sx in range(k):
            acc += dr.gather(T.Float32, channel, base + (sy * width * k + sx))
    return acc * (1.0 / (k * k))


def render_raster(scene: Scene, *, device: str | None = None, chunk: int = DEFAULT_CHUNK):
    """Render ``scene`` with the Dr.Jit rasterizer.

    Returns
    -------
    image : ndarray, [height, width, 3] float32
        Linear colour; each sample clamped to [0, 1] before the box filter
        unless ``render.clamp`` is false.
    info : dict
        What was computed (``needs``) and primitive / fragment counts.
    """
    T = types(device or default_device(), scene.render.precision)
    needs = requirements(scene)
    geo = assemble(scene, needs)
    dg = DeviceGeometry.upload(T, geo)
    surface, stats = rasterize(T, scene, dg, chunk=chunk)
    ctx = Lighting(scene, needs, scene.render.specular, highlight_guard=scene.render.highlight_guard)
    colour = None
    if stats["covered"]:
        colour = shade_surface(T, dg, ctx, surface.tri, surface.bary, mode=scene.render.shading,
                               renormalize=scene.render.renormalize)
    cam, k = scene.camera, scene.render.ssaa
    W, H = cam.width * k, cam.height * k
    out = []
    for c in range(3):
        channel = dr.full(T.Float32, float(scene.render.background[c]), W * H)
        if colour is not None:
            dr.scatter(channel, T.Float32(colour[c]), surface.pixel)
        if scene.render.clamp:
            channel = dr.clip(channel, 0.0, 1.0)
        out.append(box_filter(T, channel, cam.width, cam.height, k))
    dr.eval(*out)
    image = np.stack([np.asarray(c, dtype=np.float32).reshape(cam.height, cam.width) for c in out], axis=-1)
    return image, {"needs": needs.describe(), **stats}


def coverage_counts(scene: Scene, *, device: str | None = None):
    """How many front- and back-facing primitives cover each pixel centre (no depth test).

    For tests of watertightness: inside a closed convex mesh's silhouette every
    pixel must be covered exactly once by each. Returns two [H, W] uint32 arrays.
    """
    T = types(device or default_device(), scene.render.precision)
    geo = assemble(scene, requirements(scene, shading="flat"))
    dg = DeviceGeometry.upload(T, geo)
    cam = scene.camera
    W, H = cam.width, cam.height
    clip = to_clip(T, dg.vertices, projection_matrix(cam) @ view_matrix(cam))
    screen = to_screen(T, clip_near(T, clip, dg.faces), W, H)
    sp = spans(T, screen, cull="none")
    front, back = dr.zeros(T.UInt32, W * H), dr.zeros(T.UInt32, W * H)
    for f0 in range(0, sp.total, DEFAULT_CHUNK):
        pix, _, _, active, sign = fragments(T, sp, W, f0, min(sp.total, f0 + DEFAULT_CHUNK))
        dr.scatter_reduce(dr.ReduceOp.Add, front, T.UInt32(1), pix, active=active & (sign < 0))
        dr.scatter_reduce(dr.ReduceOp.Add, back, T.UInt32(1), pix, active=active & (sign > 0))
        dr.eval(front, back)
    return (np.asarray(front).reshape(H, W), np.asarray(back).reshape(H, W))
