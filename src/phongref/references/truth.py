"""Ground truth for accuracy: the smooth surface a tessellation approximates, ray-cast exactly.

A scene whose objects are spheres (``icosphere`` or ``uv_sphere`` generators,
uniform scale) is rendered with Mitsuba's analytic ``sphere`` shape — exact
intersection, exact normal — and the model evaluated per sample at the hit
point: per-pixel Phong shading of the surface itself. Comparing a tessellated
render with it measures how far each shading mode on each tessellation is from
the smooth surface (silhouette included).
"""

from __future__ import annotations

from dataclasses import replace

import drjit as dr
import numpy as np

from ..backend import default_device, types
from ..errors import SceneError
from ..geometry import requirements
from ..scene import Scene
from ..shade import Lighting, _material, evaluate
from .mitsuba import _finish, _pixel_rays, _sensor, mitsuba_module

__all__ = ["render_truth", "SPHERES"]

SPHERES = ("icosphere", "uv_sphere")


def _sphere_of(obj, where: str):
    mesh = obj.mesh
    if not (isinstance(mesh, dict) and mesh.get("generator") in SPHERES):
        raise SceneError(f"{where}.mesh", mesh if isinstance(mesh, (str, dict)) else "Mesh",
                         "ground truth needs a sphere generator (icosphere or uv_sphere)")
    s = np.asarray(obj.transform.scale)
    if not np.allclose(s, s[0]) or s[0] <= 0:
        raise SceneError(f"{where}.transform.scale", obj.transform.scale, "ground truth needs a uniform positive scale")
    return np.asarray(obj.transform.translate, float), float(mesh.get("radius", 1.0)) * float(s[0])


def render_truth(scene: Scene) -> np.ndarray:
    """Per-pixel Phong shading of the exact spheres of ``scene``, [H, W, 3] float32."""
    mi = mitsuba_module()
    T = types(default_device(), "single", ad=True)
    spheres = [_sphere_of(o, f"objects[{i}]") for i, o in enumerate(scene.objects)]
    shapes = {f"s{i}": {"type": "sphere", "center": c.tolist(), "radius": r} for i, (c, r) in enumerate(spheres)}
    mscene = mi.load_dict({"type": "scene", **shapes})
    r, cam, k = scene.render, scene.camera, scene.render.ssaa
    W, H = cam.width * k, cam.height * k
    sensor = mi.load_dict(_sensor(mi, scene, W, H))
    si = mscene.ray_intersect(_pixel_rays(mi, sensor, W, H))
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
    needs = requirements(scene, shading="phong")
    ctx = Lighting(replace(scene, render=replace(r, shading="phong")), needs, r.specular,
                   highlight_guard=r.highlight_guard)
    mats = tuple(o.material for o in scene.objects)
    colour = evaluate(T, ctx, p if needs.positions else None, n if needs.normals else None,
                      _material(T, mats, obj if len(mats) > 1 else None))
    return _finish(mi, scene, colour, T.Bool(hit), W, H)
