"""The rasterizer, stage by stage: scene → image.

vertex (to clip space and the window) → clip (primitive set-up: classify, cut at
the near plane, cull, bound) → coverage (spans, edge functions) → depth (visibility
buffer) → interpolate (barycentrics) → shade → resolve (background, clamp, SSAA box filter).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import drjit as dr
import numpy as np

from ..backend import Types, default_device, fill, kernel_counts, types, uniforms
from ..backends import Renderer
from ..camera import projection_matrix, view_matrix
from ..geometry import DeviceGeometry, assemble, frame_origin, geometry_key, relative_to, requirements, scene_materials
from ..scene import Scene
from ..shade import Lighting, shade_surface, vertex_records
from . import STAGES  # re-exported: the stage names mark() takes
from .clip import primitives
from .coverage import spans, sweep
from .depth import visibility
from .interpolate import barycentrics
from .vertex import to_clip, to_window

__all__ = ["RasterRenderer", "Prepared", "rasterize", "coverage_counts", "box_filter", "resolve", "STAGES"]



def _no_mark(stage: str, *outputs) -> None:
    pass


def rasterize(T: Types, scene: Scene, dg: DeviceGeometry, *, mark=_no_mark, view_proj: np.ndarray | None = None,
              facing: bool = False, corner_records=None):
    """Run vertex → clip → coverage → depth → interpolate at the sample resolution.

    ``mark(stage, *outputs)`` is called after each stage with what it produced (the profiler
    evaluates them there and books the kernels since the last mark to that stage).
    ``view_proj``: the camera's view-projection matrix, if the caller has it already.
    ``facing``: the surface says which samples see a back face (``Surface.back``; two-sided lighting).
    ``corner_records``: vertex records the primitives carry for their corners (Phong shading's
    :func:`~phongref.shade.vertex_records`: ``Surface.corner_slots``), or None.

    Returns
    -------
    (Surface, dict)
        The visible surface per covered sample, and counts for diagnostics.
    """
    cam, k = scene.camera, scene.render.ssaa
    W, H = cam.width * k, cam.height * k
    if view_proj is None:
        view_proj = projection_matrix(cam) @ view_matrix(cam)
    clip = to_clip(T, dg.vertices, view_proj)
    win = to_window(T, clip, W, H, pixel_offset=scene.render.pixel_offset, snap_bits=scene.render.snap_bits)
    mark("vertex")
    prims = primitives(T, clip, win, dg.faces, cull=scene.render.cull, corner_records=corner_records)
    mark("clip", prims.tri)
    depth_mode = scene.render.depth if cam.projection == "perspective" else "standard"
    sp = spans(T, prims)
    mark("coverage", sp.offset)
    pixel, prim = visibility(T, sp, W, depth_mode=depth_mode)
    mark("depth", pixel, prim)
    surface = barycentrics(T, prims, pixel, prim, interpolation=scene.render.interpolation, facing=facing)
    mark("interpolate", surface.pixel, surface.tri, surface.bary)
    stats = {"triangles": prims.triangles, "primitives": prims.count,
             "clipped_pieces": prims.pieces, "fragments": sp.total, "covered": dr.width(surface.pixel)}
    return surface, stats


def box_filter(T: Types, samples, width: int, height: int, k: int):
    """Average k×k samples per pixel of an interleaved RGB sample buffer (a gather per sample, in a
    fixed order: deterministic).

    ``samples`` is [width·k · height·k · 3] (row-major samples, RGB interleaved); returns
    [width · height · 3], interleaved the same way.
    """
    if k == 1:
        return samples
    i = dr.arange(T.UInt32, width * height * 3)
    p = i // 3
    ch = i - p * 3
    y = p // width
    x = p - y * width
    base = (y * (k * k * width) + x * k) * 3 + ch
    acc = T.Float32(0.0)
    for sy in range(k):
        for sx in range(k):
            acc += dr.gather(T.Float32, samples, base + 3 * (sy * width * k + sx))
    return acc * (1.0 / (k * k))


def resolve(T: Types, scene: Scene, pixel, colour):
    """The image: background, each covered sample's colour, clamp, SSAA box filter → [H, W, 3] float32.

    One interleaved RGB buffer (filled with the background, then the shading kernel scatters
    the three channels of each covered sample, clamped), so a frame's resolve is that kernel
    and, with SSAA, one filter kernel; the returned array is a view of the buffer (no copy).
    """
    cam, k, r = scene.camera, scene.render.ssaa, scene.render
    n = cam.width * k * cam.height * k
    bg = tuple(float(c) for c in r.background)
    if r.clamp and not all(0.0 <= c <= 1.0 for c in bg):  # np.clip would return these as they are (5 µs)
        bg = tuple(np.clip(np.asarray(bg, dtype=np.float64), 0.0, 1.0).tolist())
    if bg[0] == bg[1] == bg[2]:
        out = fill(T, T.Float32, float(bg[0]), 3 * n)
    else:  # the three values as opaque uniforms: a new background compiles nothing
        b = uniforms(T, bg)
        ch = dr.arange(T.UInt32, 3 * n) % 3
        out = T.Float32(dr.select(ch == 0, b[0], dr.select(ch == 1, b[1], b[2])))
    if colour is not None:
        if r.clamp:
            colour = dr.clip(colour, 0.0, 1.0)
        # one scatter of the RGB triple (a packet store at pixel·3): the shading kernel writes it
        dr.scatter(out, T.Array3f32(colour), pixel)
    out = box_filter(T, out, cam.width, cam.height, k)
    dr.eval(out)
    return out.numpy().reshape(cam.height, cam.width, 3)  # a view, as np.asarray gives (which takes 3× as long)


#: Samples per triangle from which the primitives carry their corners' vertex records for Phong
#: shading (``clip.primitives``' ``corner_records``): 327 680 triangles at 1024² (3.2 a triangle),
#: the shading kernel 7.3 → 5.8 ms and the set-up 1.2 → 2.4 ms; at 512² (0.8) 2.6 → 2.0 and 1.3 → 2.4 ms.
CARRY_MIN = 2


@dataclass
class Prepared:
    """One uploaded geometry: the assembled mesh, its device arrays, the origin they are relative to,
    and (made the first time Phong shading asks: :meth:`vertex_records`) its vertex records. Kept
    together, so the records go when their geometry does (a :data:`SHARED` entry keeps them after
    its renderers close: 32 bytes a vertex in single precision, beside the geometry's own arrays)."""

    geometry: object
    device: DeviceGeometry
    origin: tuple
    records: object = None

    def vertex_records(self, T: Types):
        """The device geometry's positions and normals as per-vertex records
        (:func:`~phongref.shade.vertex_records`), made once."""
        if self.records is None:
            self.records = vertex_records(T, self.device)
        return self.records


#: Device geometries shared by all of the rasterizer's prepared renderers (least recently used
#: dropped): a second ``prepare`` of a scene, after ``render`` or beside another renderer, reuses
#: the assembled and uploaded geometry. Bounded: each entry of a scan-sized mesh holds hundreds of MB.
SHARED = 2
_SHARED: OrderedDict = OrderedDict()


def clear_shared() -> None:
    """Forget the device geometries the rasterizer's renderers share."""
    _SHARED.clear()


class RasterRenderer(Renderer):
    """The rasterizer prepared for one scene (:func:`phongref.prepare` with ``backend="raster"``).

    Device geometry (a :class:`Prepared`, with its vertex records) is kept per geometry key and
    precision (at most :data:`KEEP` of them), and shared between renderers on one device
    (:data:`SHARED` of them): a camera, light or material change reuses it, and so does a second
    renderer of the same geometry; a change that needs vertex normals it was prepared without
    (flat → Phong, say) uploads it again with them. With ``render.origin = "camera"`` a camera
    change re-uploads the positions relative to the new eye (float64 subtraction, then cast) and
    nothing else.
    """

    #: Device geometries a renderer keeps (the scene's, and a few per-frame variants).
    KEEP = 4

    def __init__(self, scene: Scene, *, device: str, backend):
        super().__init__(scene, device=device, backend=backend)
        self._geometry: dict = {}
        self._last_plan = None
        self._checked = None
        self._prepared(scene, requirements(scene), frame_origin(scene))

    def _prepared(self, scene: Scene, needs, origin) -> Prepared:
        key = (geometry_key(scene), scene.render.precision)
        T = types(self.device, scene.render.precision)
        got = self._geometry.get(key)
        if got is None or (needs.vertex_normals and got.device.normals is None):
            if len(self._geometry) >= self.KEEP:
                self._geometry.pop(next(iter(self._geometry)))
            shared = (key, self.device)
            got = _SHARED.get(shared)
            if got is None or (needs.vertex_normals and got.device.normals is None):
                geo = assemble(scene, needs)
                got = _SHARED[shared] = Prepared(geo, DeviceGeometry.upload(T, geo, origin, locality=True), origin)
                while len(_SHARED) > SHARED:
                    _SHARED.popitem(last=False)
            _SHARED.move_to_end(shared)
        if got.origin != origin:  # a new eye under origin = "camera": re-base the positions only
            got = Prepared(got.geometry, got.device.rebased(T, got.geometry, origin), origin)
        self._geometry[key] = got
        return got

    def _plan(self, scene: Scene):
        """What a frame of ``scene`` takes from the scene alone: (origin, the scene relative to that
        origin, its view-projection matrix). Kept for the last scene rendered, so a loop that renders
        one scene again pays for none of it (a new scene object is planned anew). What files on
        disk decide (the needs, through an OBJ's materials; the geometry) is looked at every frame."""
        last = self._last_plan
        if last is not None and last[0] is scene:
            return last[1]
        origin = frame_origin(scene)
        rel = relative_to(scene, origin)
        plan = (origin, rel, projection_matrix(rel.camera) @ view_matrix(rel.camera))
        self._last_plan = (scene, plan)
        return plan

    def frame(self, scene: Scene) -> np.ndarray:
        """:meth:`~phongref.backends.Renderer.frame`, without checking again the scene object it
        checked last (scenes are immutable: a loop rendering one scene checks it once)."""
        if scene is self._checked:
            return self._frame(scene)
        image = super().frame(scene)
        self._checked = scene
        return image

    def _frame(self, scene: Scene, mark=_no_mark) -> np.ndarray:
        T = types(self.device, scene.render.precision)
        origin, rel, view_proj = self._plan(scene)
        needs = requirements(scene)
        prepared = self._prepared(scene, needs, origin)
        dg = prepared.device.with_materials(scene_materials(scene))
        scene = rel
        records = prepared.vertex_records(T) if scene.render.shading == "phong" and needs.normals else None
        # the primitives carry their corners' records where samples outnumber triangles enough to
        # pay for writing them (a record is written once per primitive and read once per sample)
        samples = scene.camera.width * scene.camera.height * scene.render.ssaa ** 2
        carry = records is not None and samples >= CARRY_MIN * dr.width(dg.faces[0])
        surface, stats = rasterize(T, scene, dg, mark=mark, view_proj=view_proj,
                                   facing=needs.two_sided, corner_records=records if carry else None)
        colour = None
        if stats["covered"]:
            colour = shade_surface(T, dg, Lighting(scene, needs), surface, mode=scene.render.shading,
                                   renormalize=scene.render.renormalize, records=records)
            mark("shade", colour)
        self._info = {"needs": needs.describe(), **stats}
        image = resolve(T, scene, surface.pixel, colour)
        mark("resolve")
        return image

    def profile(self, scene: Scene | None = None) -> dict:
        """One frame of ``scene`` (default: the prepared one) with Dr.Jit's kernel history per stage.

        Each stage's outputs are evaluated where it ends, so the kernels (and their execution
        time, ms) are booked to the stage that launched them; the frame may launch a few more
        kernels than an unprofiled one, which fuses across stage boundaries.

        Returns
        -------
        dict
            stage → {"kernels": int (compute launches), "transfers": int (memsets and copies: the
            one-value uploads of opaque constants), "ms": float, "compiled": int (kernels not in
            the cache)}.
        """
        scene = self.scene if scene is None else scene
        self.backend.check(scene, self.device)
        stages: dict = {}

        def mark(stage, *outputs):
            if outputs:
                dr.eval(*outputs)
            dr.sync_thread()
            st = stages.setdefault(stage, kernel_counts([]))
            for name, value in kernel_counts(dr.kernel_history()).items():
                st[name] += value

        with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
            dr.kernel_history()  # drop what came before
            self._frame(scene, mark=mark)
        return stages

    def close(self) -> None:
        self._geometry.clear()
        self._last_plan = self._checked = None


def coverage_counts(scene: Scene, *, device: str | None = None):
    """How many front- and back-facing primitives cover each pixel centre (no depth test).

    For tests of watertightness: inside a closed convex mesh's silhouette every
    pixel must be covered exactly once by each. The candidates are those a frame's depth pass
    tests (the same spans and :func:`~.coverage.sweep`). Returns two [H, W] uint32 arrays.
    """
    T = types(device or default_device(), scene.render.precision)
    geo = assemble(scene, requirements(scene, shading="flat"))
    origin = frame_origin(scene)
    dg = DeviceGeometry.upload(T, geo, origin)
    scene = relative_to(scene, origin)
    cam = scene.camera
    W, H = cam.width, cam.height
    clip = to_clip(T, dg.vertices, projection_matrix(cam) @ view_matrix(cam))
    sp = spans(T, primitives(T, clip, to_window(T, clip, W, H, snap_bits=scene.render.snap_bits), dg.faces,
                              cull="none"))
    front, back = dr.zeros(T.UInt32, W * H), dr.zeros(T.UInt32, W * H)

    def count(pix, prim, depth, active, sign):
        dr.scatter_reduce(dr.ReduceOp.Add, front, T.UInt32(1), pix, active=active & (sign < 0))
        dr.scatter_reduce(dr.ReduceOp.Add, back, T.UInt32(1), pix, active=active & (sign > 0))

    if sp.total:
        sweep(T, sp, W, count)  # the loop the depth pass runs: the candidates a frame tests
        dr.eval(front, back)
    return (np.asarray(front).reshape(H, W), np.asarray(back).reshape(H, W))
