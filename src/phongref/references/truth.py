"""Ground truth for accuracy: the smooth surface a tessellation approximates, ray-cast exactly.

* Spheres (``icosphere`` or ``uv_sphere`` generators, uniform scale, any number):
  Mitsuba's analytic ``sphere`` shape — exact intersection, exact normal.
* One torus (``torus`` generator): the ray–torus quartic solved per ray in float64
  (companion-matrix eigenvalues, then Newton steps), normal p − R·(p_x, 0, p_z)/‖(p_x, p_z)‖.

The model is then evaluated per sample at the hit point with the exact normal:
per-pixel Phong shading of the surface itself (``render.viewer`` and
``specular_normalization`` as the model says; ``two_sided`` with ``cull = "none"``: a hit whose
normal faces along the ray is lit with −n). Comparing a tessellated render
with it measures how far each shading mode on each tessellation is from the
smooth surface (silhouette included).
"""

from __future__ import annotations

from dataclasses import replace

import drjit as dr
import numpy as np

from ..backend import types
from ..backends import Renderer
from ..errors import SceneError
from ..geometry import frame_origin, relative_to, requirements, scene_materials
from ..meshes import generator_defaults
from ..scene import Scene
from ..shade import Lighting, evaluate, material_fields
from .mitsuba import finish_image, mitsuba_module, pixel_rays, sensor_dict

__all__ = ["TruthRenderer", "check_supported", "SPHERES"]

SPHERES = ("icosphere", "uv_sphere")


def _is_torus(scene: Scene) -> bool:
    return (len(scene.objects) == 1 and isinstance(scene.objects[0].mesh, dict)
            and scene.objects[0].mesh.get("generator") == "torus")


def check_supported(scene: Scene) -> None:
    """Raise SceneError unless every object has an exact surface here (spheres, or one torus)."""
    if not _is_torus(scene):
        for i, o in enumerate(scene.objects):
            _sphere_of(o, f"objects[{i}]")


def _sphere_of(obj, where: str):
    mesh = obj.mesh
    if not (isinstance(mesh, dict) and mesh.get("generator") in SPHERES):
        raise SceneError(f"{where}.mesh", mesh if isinstance(mesh, (str, dict)) else "Mesh",
                         "ground truth needs sphere generators (icosphere, uv_sphere) or one torus")
    s = np.asarray(obj.transform.scale)
    if not np.allclose(s, s[0]) or s[0] <= 0:
        raise SceneError(f"{where}.transform.scale", obj.transform.scale, "ground truth needs a uniform positive scale")
    radius = mesh.get("radius", generator_defaults(mesh["generator"])["radius"])
    return np.asarray(obj.transform.translate, float), float(radius) * float(s[0])


def _phong_lighting(scene: Scene):
    """(Lighting, Needs) for per-sample shading of the exact surface, whatever the scene's mode."""
    phong = replace(scene, render=replace(scene.render, shading="phong"))
    needs = requirements(phong)
    return Lighting(phong, needs), needs


def _torus_hits(o: np.ndarray, d: np.ndarray, obj) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest ray–torus hits: (hit [K] bool, point [K, 3], unit normal [K, 3]) in world space."""
    params = {**generator_defaults("torus"), **obj.mesh}  # the generator's own radii
    R, r = float(params["major"]), float(params["minor"])
    M = obj.transform.matrix()
    Minv = np.linalg.inv(M)
    oo = o @ Minv[:3, :3].T + Minv[:3, 3]
    dd = d @ Minv[:3, :3].T
    a, b, c = (dd * dd).sum(1), 2 * (oo * dd).sum(1), (oo * oo).sum(1)
    k = c + R * R - r * r
    g2 = dd[:, 0] ** 2 + dd[:, 2] ** 2
    g1 = 2 * (oo[:, 0] * dd[:, 0] + oo[:, 2] * dd[:, 2])
    g0 = oo[:, 0] ** 2 + oo[:, 2] ** 2
    coeffs = np.stack([a * a, 2 * a * b, b * b + 2 * a * k - 4 * R * R * g2, 2 * b * k - 4 * R * R * g1,
                       k * k - 4 * R * R * g0], axis=1)
    # companion matrices of the monic quartics, all rays at once
    monic = coeffs[:, 1:] / coeffs[:, :1]
    comp = np.zeros((len(o), 4, 4))
    comp[:, 0, :] = -monic
    comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1.0
    roots = np.linalg.eigvals(comp)
    real = np.abs(roots.imag) <= 1e-6 * (1 + np.abs(roots.real))
    t = np.where(real & (roots.real > 1e-9), roots.real, np.inf).min(axis=1)
    hit = np.isfinite(t)
    tt = np.where(hit, t, 0.0)
    for _ in range(3):  # Newton on the quartic: eigenvalues are accurate to ~1e-8, this to round-off
        val = sum(coeffs[:, i] * tt ** (4 - i) for i in range(5))
        der = sum((4 - i) * coeffs[:, i] * tt ** (3 - i) for i in range(4))
        tt = np.where(hit & (der != 0), tt - val / np.where(der != 0, der, 1.0), tt)
    p_obj = oo + tt[:, None] * dd
    ring = np.linalg.norm(p_obj[:, [0, 2]], axis=1, keepdims=True)
    centre = R * np.c_[p_obj[:, 0:1], np.zeros_like(ring), p_obj[:, 2:3]] / np.maximum(ring, 1e-300)
    n_obj = p_obj - centre
    n = n_obj @ np.linalg.inv(M[:3, :3])  # (M⁻¹)ᵀ applied to row vectors
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return hit, o + tt[:, None] * d, n


class TruthRenderer(Renderer):
    """Per-sample Phong shading of the exact spheres (or the one torus) of a scene.

    Nothing to prepare but Mitsuba's sphere shapes, rebuilt when the objects change.
    """

    def __init__(self, scene: Scene, *, device: str, backend):
        super().__init__(scene, device=device, backend=backend)
        self.mi = mitsuba_module(device)
        self._spheres: dict = {}

    def _rays(self, scene: Scene):
        cam, k = scene.camera, scene.render.ssaa
        W, H = cam.width * k, cam.height * k
        sensor = self.mi.load_dict(sensor_dict(self.mi, scene, W, H))
        return pixel_rays(self.mi, sensor, W, H, scene.render.pixel_offset), W, H

    def _frame(self, scene: Scene) -> np.ndarray:
        scene = relative_to(scene, frame_origin(scene))
        return self._torus(scene, scene.objects[0]) if _is_torus(scene) else self._sphere_frame(scene)

    def _torus(self, scene: Scene, obj) -> np.ndarray:
        rays, W, H = self._rays(scene)
        o = np.asarray(rays.o, dtype=np.float64).reshape(3, -1).T
        d = np.asarray(rays.d, dtype=np.float64).reshape(3, -1).T
        hit, p, n = _torus_hits(o, d, obj)
        T = types(self.device, "double")
        ctx, needs = _phong_lighting(scene)
        if needs.two_sided:  # the inside seen: lit from its own side
            n = np.where(np.sum(n * d, axis=1, keepdims=True) > 0, -n, n)
        as3 = lambda a: T.Array3(*(np.ascontiguousarray(a[:, j]) for j in range(3)))  # noqa: E731
        colour = evaluate(T, ctx, as3(p) if needs.positions else None, as3(n) if needs.normals else None,
                          material_fields(T, scene_materials(scene)[:1], None))
        return finish_image(self.mi, scene, colour, T.Bool(hit), W, H)

    def _sphere_frame(self, scene: Scene) -> np.ndarray:
        mi = self.mi
        T = types(self.device, "single", ad=True)
        spheres = [_sphere_of(o, f"objects[{i}]") for i, o in enumerate(scene.objects)]
        key = tuple((tuple(c), r) for c, r in spheres)
        if key not in self._spheres:
            self._spheres.clear()
            shapes = {f"s{i}": {"type": "sphere", "center": c.tolist(), "radius": r} for i, (c, r) in enumerate(spheres)}
            self._spheres[key] = mi.load_dict({"type": "scene", **shapes})
        rays, W, H = self._rays(scene)
        si = self._spheres[key].ray_intersect(rays)
        hit = si.is_valid()
        # which sphere: the nearest centre at distance r from the hit point
        p = T.Array3(si.p)
        obj = T.UInt32(0)
        if len(spheres) > 1:
            best = T.Float(np.inf)
            for i, (c, rad) in enumerate(spheres):
                d = dr.abs(dr.norm(p - T.Array3(*map(float, c))) - rad)
                obj = dr.select(d < best, T.UInt32(i), obj)
                best = dr.minimum(best, d)
        centre = dr.gather(T.Array3, T.Array3(*(np.array([c[j] for c, _ in spheres]) for j in range(3))), obj)
        n = dr.normalize(p - centre)
        ctx, needs = _phong_lighting(scene)
        if needs.two_sided:  # the inside seen: lit from its own side
            n = dr.select(dr.dot(n, T.Array3(rays.d)) > 0, -n, n)
        mats = scene_materials(scene)  # generators: one material per object
        colour = evaluate(T, ctx, p if needs.positions else None, n if needs.normals else None,
                          material_fields(T, mats, obj if len(mats) > 1 else None))
        return finish_image(mi, scene, colour, T.Bool(hit), W, H)

    def close(self) -> None:
        self._spheres.clear()
