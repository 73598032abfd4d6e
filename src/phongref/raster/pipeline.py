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
from .depth import DEFAULT_CHUNK, _chunks, visibility
from .interpolate import barycentrics
from .vertex import to_clip

__all__ = ["RasterRenderer", "render_raster", "rasterize", "coverage_counts", "box_filter", "resolve"]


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


def box_filter(T: Types, rgb, width: int, height: int, k: int):
    """Average k×k samples per pixel of interleaved RGB (a gather per sample, in a fixed order: deterministic).

    ``rgb`` is [width·k · height·k · 3] (row-major samples, RGB interleaved); returns [width · height · 3].
    """
    if k == 1:
        return rgb
    i = dr.arange(T.UInt32, width * height * 3)
    c = i % 3
    p = i // 3
    y = p // width
    x = p - y * width
    base = (y * (k * k * width) + x * k) * 3 + c
    acc = T.Float32(0.0)
    for sy in range(k):
        for sx in range(k):
            acc += dr.gather(T.Float32, rgb, base + (sy * width * k + sx) * 3)
    return acc * (1.0 / (k * k))


def resolve(T: Types, scene: Scene, pixel, colour):
    """The image: background, each covered sample's colour, clamp, SSAA box filter → [H, W, 3] float32."""
    cam, k, r = scene.camera, scene.render.ssaa, scene.render
    n = cam.width * k * cam.height * k
    c = dr.arange(T.UInt32, 3 * n) % 3
    bg = [float(v) for v in r.background]
    rgb = dr.select(c == 0, bg[0], dr.select(c == 1, bg[1], bg[2]))
    rgb = T.Float32(rgb)
    if colour is not None:
        dr.eval(colour)  # one shading kernel for all three channels (else each scatter re-traces it)
        for ch in range(3):
            dr.scatter(rgb, T.Float32(colour[ch]), pixel * 3 + ch)
    if r.clamp:
        rgb = dr.clip(rgb, 0.0, 1.0)
    out = box_filter(T, rgb, cam.width, cam.height, k)
    dr.eval(out)
    return np.asarray(out, dtype=np.float32).reshape(cam.height, cam.width, 3)


class RasterRenderer:
    """The rasterizer prepared for one scene: geometry assembled and uploaded once.

    ``render()`` runs the whole pipeline and reads the image back to numpy; call it
    again for another frame of the same scene (the benchmark's warm frame).
    """

    def __init__(self, scene: Scene, *, device: str | None = None, chunk: int = DEFAULT_CHUNK):
        self.scene, self.chunk = scene, chunk
        self.T = types(device or default_device(), scene.render.precision)
        self.needs = requirements(scene)
        self.dg = DeviceGeometry.upload(self.T, assemble(scene, self.needs))
        self.ctx = Lighting(scene, self.needs)

    def render(self):
        """Returns (image [H, W, 3] float32, info dict)."""
        T, scene = self.T, self.scene
        surface, stats = rasterize(T, scene, self.dg, chunk=self.chunk)
        colour = None
        if stats["covered"]:
            colour = shade_surface(T, self.dg, self.ctx, surface.tri, surface.bary, mode=scene.render.shading,
                                   renormalize=scene.render.renormalize)
        return resolve(T, scene, surface.pixel, colour), {"needs": self.needs.describe(), **stats}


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
    return RasterRenderer(scene, device=device, chunk=chunk).render()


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
    for f0, f1 in _chunks(sp.total, DEFAULT_CHUNK):
        pix, _, _, active, sign = fragments(T, sp, W, f0, f1)
        dr.scatter_reduce(dr.ReduceOp.Add, front, T.UInt32(1), pix, active=active & (sign < 0))
        dr.scatter_reduce(dr.ReduceOp.Add, back, T.UInt32(1), pix, active=active & (sign > 0))
        dr.eval(front, back)
    return (np.asarray(front).reshape(H, W), np.asarray(back).reshape(H, W))
