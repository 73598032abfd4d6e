"""The Phong reflection model and the three shading modes, in Dr.Jit.

    I = Ra·ΣLa + Σ_lights [ Rd·Ld·max(0, n·l) + Rs·Ls·spec ]
    spec = max(0, v·r)^α, r = 2(n·l)n − l        ("phong")
         = max(0, n·h)^α, h = normalize(l + v)    ("blinn")
    spec = 0 where n·l ≤ 0;  x^0 = 1;  no attenuation, no shadows, linear colour.

Only what the scene needs is traced into the kernel: a term whose coefficient
products are all zero, a light with nothing to add, positions where no light
or viewer needs them — none of it is computed (see :mod:`phongref.geometry`).

``flat`` evaluates once per triangle at its centroid with its CCW face normal,
``gouraud`` once per vertex (colours interpolated), ``phong`` once per pixel
with the interpolated normal renormalized.
"""

from __future__ import annotations

from dataclasses import dataclass

import drjit as dr
import numpy as np

from .backend import Types
from .camera import view_direction
from .geometry import Geometry, Needs
from .scene import Scene

__all__ = ["Lighting", "DeviceGeometry", "evaluate", "shade_surface", "normalize_safe", "vec3"]


def vec3(T: Types, v):
    """A constant 3-vector (broadcast to every lane)."""
    return T.Array3(*(float(c) for c in v))


def normalize_safe(T: Types, v):
    """v / ‖v‖, and the zero vector (not NaN) where ‖v‖ = 0."""
    n2 = dr.dot(v, v)
    return dr.select(n2 > 0, v / dr.sqrt(dr.select(n2 > 0, n2, 1.0)), T.Array3(0.0))


@dataclass(frozen=True)
class Lighting:
    """Everything the model needs besides the surface: lights, viewer, options."""

    scene: Scene
    needs: Needs

    @property
    def specular(self) -> str:
        return self.scene.render.specular

    @property
    def highlight_guard(self) -> bool:
        return self.scene.render.highlight_guard

    @property
    def perspective(self) -> bool:
        return self.scene.camera.projection == "perspective"


@dataclass
class DeviceGeometry:
    """:class:`~phongref.geometry.Geometry` as Dr.Jit arrays (only the needed attributes)."""

    vertices: object
    faces: tuple
    normals: object | None
    face_object: object | None
    vertex_object: object | None
    materials: tuple

    @classmethod
    def upload(cls, T: Types, geo: Geometry) -> "DeviceGeometry":
        dtype = np.float64 if T.double else np.float32
        V = np.ascontiguousarray(geo.vertices.astype(dtype))
        several = len(geo.materials) > 1
        vertex_object = None
        if several:
            vo = np.zeros(len(geo.vertices), dtype=np.uint32)
            for k in range(3):
                vo[geo.faces[:, k]] = geo.face_object
            vertex_object = T.UInt32(vo)
        return cls(
            vertices=T.Array3(V[:, 0], V[:, 1], V[:, 2]),
            faces=tuple(T.UInt32(np.ascontiguousarray(geo.faces[:, k].astype(np.uint32))) for k in range(3)),
            normals=None if geo.normals is None else T.Array3(*(np.ascontiguousarray(geo.normals[:, k].astype(dtype)) for k in range(3))),
            face_object=T.UInt32(geo.face_object.astype(np.uint32)) if several else None,
            vertex_object=vertex_object,
            materials=geo.materials,
        )


@dataclass
class _Fields:
    ambient: object
    diffuse: object
    specular: object
    shininess: object  # a Python float (one material) or a Float


def _material(T: Types, materials, obj):
    """Material coefficients: literals for one material, gathered per lane for several."""
    if obj is None:
        m = materials[0]
        return _Fields(vec3(T, m.ambient), vec3(T, m.diffuse), vec3(T, m.specular), float(m.shininess))

    def field(name):
        arr = np.array([getattr(m, name) for m in materials], dtype=np.float64)
        if arr.ndim == 1:
            return dr.gather(T.Float, T.Float(arr), obj)
        return dr.gather(T.Array3, T.Array3(arr[:, 0], arr[:, 1], arr[:, 2]), obj)

    return _Fields(field("ambient"), field("diffuse"), field("specular"), field("shininess"))


def _pow(T: Types, x, alpha):
    """max(0, x)^α with x^0 = 1 and no NaN (α ≥ 0; exp2(α·log2 x) like GLSL's pow)."""
    if isinstance(alpha, float):
        if alpha == 0.0:
            return T.Float(1.0)
        return dr.select(x > 0, dr.exp2(alpha * dr.log2(dr.select(x > 0, x, 1.0))), 0.0)
    powered = dr.select(x > 0, dr.exp2(alpha * dr.log2(dr.select(x > 0, x, 1.0))), 0.0)
    return dr.select(alpha == 0, 1.0, powered)


def evaluate(T: Types, ctx: Lighting, p, n, mat: _Fields):
    """The model at surface points ``p`` (Array3 or None) with unit normals ``n`` (Array3 or None)."""
    scene, needs = ctx.scene, ctx.needs
    colour = T.Array3(0.0)
    if needs.ambient:
        la = np.sum([L.ambient for L in scene.lights], axis=0)
        colour += mat.ambient * vec3(T, la)
    if not needs.normals:
        return colour
    v = None
    if any(s for _, s in needs.lights):
        if ctx.perspective:
            v = normalize_safe(T, vec3(T, scene.camera.eye) - p)
        else:  # orthographic: the viewer is at infinity
            v = vec3(T, -view_direction(scene.camera))
    for light, (want_d, want_s) in zip(scene.lights, needs.lights):
        if not (want_d or want_s):
            continue
        if light.kind == "point":
            l = normalize_safe(T, vec3(T, light.position) - p)
        else:
            d = np.asarray(light.direction, dtype=np.float64)
            l = vec3(T, -d / np.linalg.norm(d))
        ndl = dr.dot(n, l)
        if want_d:
            colour += mat.diffuse * vec3(T, light.diffuse) * dr.maximum(ndl, 0.0)
        if want_s:
            if ctx.specular == "phong":
                x = dr.dot(v, 2.0 * ndl * n - l)
            else:
                x = dr.dot(n, normalize_safe(T, l + v))
            s = _pow(T, x, mat.shininess)
            if ctx.highlight_guard:
                s = dr.select(ndl > 0, s, 0.0)
            colour += mat.specular * vec3(T, light.specular) * s
    return colour


def _gather3(T: Types, arr, idx):
    return dr.gather(T.Array3, arr, idx)


def shade_surface(T: Types, dg: DeviceGeometry, ctx: Lighting, tri, bary, *, mode: str, renormalize: bool = True):
    """Colour of each visible sample (triangle ``tri`` [K], weights ``bary`` 3 × [K]).

    Returns
    -------
    Array3, [K] working precision
    """
    needs = ctx.needs
    F = dg.faces
    if mode == "flat":
        # once per polygon: at the centroid, with the CCW face normal
        p0, p1, p2 = (_gather3(T, dg.vertices, f) for f in F)
        n = normalize_safe(T, dr.cross(p1 - p0, p2 - p0)) if needs.normals else None
        c = (p0 + p1 + p2) * (1.0 / 3.0) if needs.positions else None
        per_tri = evaluate(T, ctx, c, n, _material(T, dg.materials, dg.face_object))
        return _gather3(T, per_tri, tri)
    idx = [dr.gather(T.UInt32, f, tri) for f in F]
    if mode == "gouraud":
        per_vertex = evaluate(T, ctx, dg.vertices if needs.positions else None,
                              dg.normals if needs.normals else None,
                              _material(T, dg.materials, dg.vertex_object))
        return sum((_gather3(T, per_vertex, i) * b for i, b in zip(idx, bary)), T.Array3(0.0))
    # phong: interpolate position and normal, renormalize, evaluate per fragment
    p = n = None
    if needs.positions:
        p = sum((_gather3(T, dg.vertices, i) * b for i, b in zip(idx, bary)), T.Array3(0.0))
    if needs.normals:
        n = sum((_gather3(T, dg.normals, i) * b for i, b in zip(idx, bary)), T.Array3(0.0))
        if renormalize:
            n = normalize_safe(T, n)
    obj = None if dg.face_object is None else dr.gather(T.UInt32, dg.face_object, tri)
    return evaluate(T, ctx, p, n, _material(T, dg.materials, obj))
