"""Mitsuba 3 references.

``mitsuba``: ray-cast evaluation of phongref's model. One ray through each
sample position (``sensor.sample_ray`` at the pixel-centre positions of the
k×-larger image), visibility by Mitsuba's ray tracer; flat shading from the hit
triangle's centroid and face normal, Gouraud from its three vertex colours
weighted by ``prim_uv``, Phong from Mitsuba's own interpolated shading normal
``sh_frame.n`` and hit point ``p``. Barycentrics of a ray hit are exact in world
space, i.e. perspective-correct: ``interpolation = "affine"`` is refused. The scene options
flow through the same shading code: ``flat_at = "fragment"`` evaluates at the hit (its
``prim_uv`` position) with the face normal, and ``render.two_sided`` (with ``cull = "none"``)
takes a hit whose geometric (CCW) normal faces along the ray as back-facing, lit with −n.

``mitsuba-bsdf``: Mitsuba's own physics (:mod:`phongref.references.mitsuba_bsdf`).

Mitsuba's ``*_ad_rgb`` variants are float32: ``precision = "double"`` renders in single.
"""

from __future__ import annotations

from dataclasses import replace

import drjit as dr
import numpy as np

from ..backend import default_device, types
from ..backends import Renderer
from ..geometry import DeviceGeometry, assemble, frame_origin, geometry_key, relative_to, requirements, scene_materials
from ..raster.interpolate import Surface
from ..scene import Scene
from ..shade import SHADING_MODES, Lighting, evaluate, interpolate, material_fields, shade_surface
from . import box_filter

__all__ = ["MitsubaRenderer", "mitsuba_module", "mesh_from_arrays", "sensor_dict", "pixel_rays", "finish_image"]

_MAX_BACKFACE_SKIPS = 8


def mitsuba_module(device: str | None = None):
    """Mitsuba with the variant of ``device``: ``cuda_ad_rgb`` on "cuda", else ``llvm_ad_rgb``."""
    import mitsuba as mi

    device = device or default_device()
    want = "cuda_ad_rgb" if device == "cuda" else "llvm_ad_rgb"
    if mi.variant() != want:
        types(device, "single")  # runs the libLLVM (or CUDA) check first
        mi.set_variant(want)
    return mi


def mesh_from_arrays(mi, vertices, faces, normals, bsdf: dict | None = None):
    """An in-memory Mitsuba mesh (with ``bsdf``, a plugin dict, if given: meshes take it at construction)."""
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = mi.load_dict(bsdf)
    mesh = mi.Mesh("phongref", len(vertices), len(faces), props=props, has_vertex_normals=normals is not None)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(np.ascontiguousarray(vertices, dtype=np.float32).ravel())
    params["faces"] = mi.UInt32(np.ascontiguousarray(faces, dtype=np.uint32).ravel())
    if normals is not None:
        params["vertex_normals"] = mi.Float(np.ascontiguousarray(normals, dtype=np.float32).ravel())
    params.update()
    return mesh


def sensor_dict(mi, scene: Scene, width: int, height: int) -> dict:
    """The Mitsuba sensor (plugin dict) of the scene's camera at ``width`` × ``height`` samples."""
    cam = scene.camera
    to_world = mi.ScalarTransform4f().look_at(origin=list(cam.eye), target=list(cam.target), up=list(cam.up))
    film = {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"},
            "pixel_format": "rgb"}
    if cam.projection == "perspective":
        return {"type": "perspective", "fov": cam.fov_y, "fov_axis": "y", "near_clip": cam.near,
                "far_clip": cam.far, "to_world": to_world, "film": film}
    # Mitsuba's orthographic camera sees x ∈ [−1, 1], y ∈ [−1/aspect, 1/aspect] in camera space
    s = cam.ortho_height / 2 * cam.aspect
    return {"type": "orthographic", "near_clip": cam.near, "far_clip": cam.far,
            "to_world": to_world @ mi.ScalarTransform4f().scale([s, s, 1.0]), "film": film}


def pixel_rays(mi, sensor, width: int, height: int, offset: float = 0.5):
    """One ray through each sample centre (``offset`` 0.0: its top-left corner), row-major from the top row."""
    idx = dr.arange(mi.UInt32, width * height)
    y = idx // width
    x = idx - y * width
    pos = mi.Point2f((mi.Float(x) + offset) / width, (mi.Float(y) + offset) / height)
    ray, _ = sensor.sample_ray(time=0.0, sample1=0.0, sample2=pos, sample3=mi.Point2f(0.5, 0.5))
    return ray


def finish_image(mi, scene: Scene, colour, hit, width: int, height: int) -> np.ndarray:
    """Background where nothing was hit, clamp, SSAA box filter → [H, W, 3] float32."""
    bg = scene.render.background
    dr.eval(colour, hit)  # one kernel for the three channels
    out = []
    for c in range(3):
        ch = dr.select(hit, colour[c], float(bg[c]))
        if scene.render.clamp:
            ch = dr.clip(ch, 0.0, 1.0)
        out.append(np.asarray(ch, dtype=np.float32).reshape(height, width))
    return box_filter(np.stack(out, axis=-1), scene.render.ssaa)


class MitsubaRenderer(Renderer):
    """The ray-cast reference prepared for one scene: Mitsuba scene (BVH) built once per geometry.

    A camera or SSAA change builds a new sensor only; lights and materials are per frame. With
    ``render.origin = "camera"`` the mesh is built relative to the eye, so a camera change
    rebuilds it (and its BVH) from the kept world-space geometry.
    """

    def __init__(self, scene: Scene, *, device: str, backend):
        super().__init__(scene, device=device, backend=backend)
        self.mi = mitsuba_module(device)
        self.T = types(device, "single", ad=True)
        self._prepared: dict = {}
        self._sensors: dict = {}
        self._geometry(scene, requirements(scene))

    def _geometry(self, scene: Scene, needs):
        """(Mitsuba scene, DeviceGeometry); fragment-evaluated modes need Mitsuba's shading normals."""
        normals = needs.vertex_normals or SHADING_MODES[scene.render.shading].evaluated == "fragment"
        key = geometry_key(scene)
        origin = frame_origin(scene)
        got = self._prepared.get(key)
        if got is None or (normals and got[2].normals is None):
            geo = assemble(scene, replace(needs, vertex_normals=normals))
            self._prepared.clear()
            got = self._prepared[key] = (None, None, geo, None)
        if got[3] != origin:
            geo = got[2]
            V = DeviceGeometry.positions(geo, origin, np.float64)
            mesh = mesh_from_arrays(self.mi, V, geo.faces, geo.normals)
            got = self._prepared[key] = (self.mi.load_dict({"type": "scene", "mesh": mesh}),
                                         DeviceGeometry.upload(self.T, geo, origin), geo, origin)
        return got[0], got[1].with_materials(scene_materials(scene))

    def _sensor(self, scene: Scene, width: int, height: int):
        key = (scene.camera, width, height)
        if key not in self._sensors:
            self._sensors.clear()
            self._sensors[key] = self.mi.load_dict(sensor_dict(self.mi, scene, width, height))
        return self._sensors[key]

    def _frame(self, scene: Scene) -> np.ndarray:
        mi, T, r = self.mi, self.T, scene.render
        needs = requirements(scene)
        mscene, dg = self._geometry(scene, needs)
        scene = relative_to(scene, frame_origin(scene))
        W, H = scene.camera.width * r.ssaa, scene.camera.height * r.ssaa
        ctx = Lighting(scene, needs)
        # ---- visibility by ray tracing (skipping back faces where the rasterizer culls them) ----
        ray = pixel_rays(mi, self._sensor(scene, W, H), W, H, r.pixel_offset)
        pi = mscene.ray_intersect_preliminary(ray)
        if r.cull == "back":
            for _ in range(_MAX_BACKFACE_SKIPS):
                si = pi.compute_surface_interaction(ray)
                back = si.is_valid() & (dr.dot(si.n, ray.d) >= 0)
                if not dr.any(back):
                    break
                ray = dr.select(back, si.spawn_ray(ray.d), ray)
                pi = dr.select(back, mscene.ray_intersect_preliminary(ray, active=back), pi)
        si = pi.compute_surface_interaction(ray)
        hit = si.is_valid()
        # ---- shading ----
        tri = T.UInt32(dr.select(hit, pi.prim_index, 0))
        u, v = T.Float(pi.prim_uv.x), T.Float(pi.prim_uv.y)
        back = T.Bool(dr.dot(si.n, ray.d) > 0) if needs.two_sided else None  # the face turned away from the eye
        surface = Surface(pixel=None, tri=tri, bary=[1.0 - u - v, u, v], back=back)
        if SHADING_MODES[r.shading].evaluated == "fragment":
            # Mitsuba's own hit point and interpolated shading normal
            n = T.Array3(si.sh_frame.n)
            if not r.renormalize:  # Mitsuba normalizes sh_frame.n; the raw interpolation is from prim_uv
                n = interpolate(T, dg.normals, dg.faces, surface)
            if needs.two_sided:
                n = dr.select(back, -n, n)
            mat = None if dg.face_material is None else dr.gather(T.UInt32, dg.face_material, tri)
            colour = evaluate(T, ctx, T.Array3(si.p) if needs.positions else None,
                              n if needs.normals else None, material_fields(T, dg.materials, mat))
        else:
            colour = shade_surface(T, dg, ctx, surface, mode=r.shading)
        self._info = {"needs": needs.describe(), "samples": W * H}
        return finish_image(mi, scene, colour, T.Bool(hit), W, H)

    def close(self) -> None:
        self._prepared.clear()
        self._sensors.clear()
