"""Mitsuba 3 references.

``mitsuba``: ray-cast evaluation of phongref's model. One ray through each
sample position (``sensor.sample_ray`` at the pixel-centre positions of the
k×-larger image), visibility by Mitsuba's ray tracer; flat shading from the hit
triangle's centroid and face normal, Gouraud from its three vertex colours
weighted by ``prim_uv``, Phong from Mitsuba's own interpolated shading normal
``sh_frame.n`` and hit point ``p``. Barycentrics of a ray hit are exact in world
space, i.e. perspective-correct: ``interpolation = "affine"`` is refused.

``mitsuba-bsdf``: Mitsuba's own physics (:mod:`phongref.references.mitsuba_bsdf`).

Mitsuba's ``*_ad_rgb`` variants are float32: ``precision = "double"`` renders in single.
"""

from __future__ import annotations

from dataclasses import replace

import drjit as dr
import numpy as np

from ..backend import default_device, types
from ..errors import SceneError
from ..geometry import assemble, requirements
from ..scene import Scene
from ..shade import DeviceGeometry, Lighting, evaluate, shade_surface, _material
from . import box_filter

__all__ = ["MitsubaRenderer", "render_mitsuba", "mitsuba_module"]

_MAX_BACKFACE_SKIPS = 8


def mitsuba_module():
    """Mitsuba with its variant chosen once: ``cuda_ad_rgb`` on a GPU device, else ``llvm_ad_rgb``."""
    import mitsuba as mi

    if mi.variant() not in ("llvm_ad_rgb", "cuda_ad_rgb"):
        types(default_device(), "single")  # runs the libLLVM check first
        mi.set_variant("cuda_ad_rgb" if default_device() == "cuda" else "llvm_ad_rgb")
    return mi


def _mesh(mi, vertices, faces, normals, bsdf: dict | None = None):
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


def _sensor(mi, scene: Scene, width: int, height: int) -> dict:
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


def _pixel_rays(mi, sensor, width: int, height: int):
    idx = dr.arange(mi.UInt32, width * height)
    y = idx // width
    x = idx - y * width
    pos = mi.Point2f((mi.Float(x) + 0.5) / width, (mi.Float(y) + 0.5) / height)
    ray, _ = sensor.sample_ray(time=0.0, sample1=0.0, sample2=pos, sample3=mi.Point2f(0.5, 0.5))
    return ray


def _finish(mi, scene: Scene, colour, hit, width: int, height: int) -> np.ndarray:
    bg = scene.render.background
    dr.eval(colour, hit)  # one kernel for the three channels
    out = []
    for c in range(3):
        ch = dr.select(hit, colour[c], float(bg[c]))
        if scene.render.clamp:
            ch = dr.clip(ch, 0.0, 1.0)
        out.append(np.asarray(ch, dtype=np.float32).reshape(height, width))
    return box_filter(np.stack(out, axis=-1), scene.render.ssaa)


class MitsubaRenderer:
    """The ray-cast reference prepared for one scene: Mitsuba scene (BVH) and sensor built once."""

    def __init__(self, scene: Scene):
        if scene.render.interpolation == "affine":
            raise SceneError("render.interpolation", "affine",
                             "a ray caster interpolates in world space (perspective-correct) only")
        self.mi = mi = mitsuba_module()
        self.T = types(default_device(), "single", ad=True)
        self.scene = scene
        r, cam, k = scene.render, scene.camera, scene.render.ssaa
        self.W, self.H = cam.width * k, cam.height * k
        self.needs = requirements(scene)
        geo = assemble(scene, replace(self.needs, vertex_normals=self.needs.vertex_normals or r.shading == "phong"))
        self.mscene = mi.load_dict({"type": "scene", "mesh": _mesh(mi, geo.vertices, geo.faces, geo.normals)})
        self.sensor = mi.load_dict(_sensor(mi, scene, self.W, self.H))
        self.dg = DeviceGeometry.upload(self.T, geo)
        self.ctx = Lighting(scene, self.needs)

    def render(self) -> np.ndarray:
        mi, T, r, needs, dg = self.mi, self.T, self.scene.render, self.needs, self.dg
        # ---- visibility by ray tracing (skipping back faces where the rasterizer culls them) ----
        ray = _pixel_rays(mi, self.sensor, self.W, self.H)
        pi = self.mscene.ray_intersect_preliminary(ray)
        if r.cull == "back":
            for _ in range(_MAX_BACKFACE_SKIPS):
                si = pi.compute_surface_interaction(ray)
                back = si.is_valid() & (dr.dot(si.n, ray.d) >= 0)
                if not dr.any(back):
                    break
                ray = dr.select(back, si.spawn_ray(ray.d), ray)
                pi = dr.select(back, self.mscene.ray_intersect_preliminary(ray, active=back), pi)
        si = pi.compute_surface_interaction(ray)
        hit = si.is_valid()
        # ---- shading ----
        tri = T.UInt32(dr.select(hit, pi.prim_index, 0))
        u, v = T.Float(pi.prim_uv.x), T.Float(pi.prim_uv.y)
        if r.shading == "phong":
            n = T.Array3(si.sh_frame.n)
            if not r.renormalize:  # Mitsuba normalizes sh_frame.n; the raw interpolation is from prim_uv
                idx = [dr.gather(T.UInt32, f, tri) for f in dg.faces]
                n = sum((dr.gather(T.Array3, dg.normals, i) * b for i, b in zip(idx, (1 - u - v, u, v))),
                        T.Array3(0.0))
            obj = None if dg.face_object is None else dr.gather(T.UInt32, dg.face_object, tri)
            colour = evaluate(T, self.ctx, T.Array3(si.p) if needs.positions else None,
                              n if needs.normals else None, _material(T, dg.materials, obj))
        else:
            colour = shade_surface(T, dg, self.ctx, tri, [1.0 - u - v, u, v], mode=r.shading)
        return _finish(mi, self.scene, colour, T.Bool(hit), self.W, self.H)


def render_mitsuba(scene: Scene) -> np.ndarray:
    """Ray-cast evaluation of the model with Mitsuba 3 (see the module docstring).

    Returns
    -------
    ndarray, [height, width, 3] float32
    """
    return MitsubaRenderer(scene).render()

