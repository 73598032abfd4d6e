"""The Phong reflection model and the three shading modes, in Dr.Jit.

    I = Ra·ΣLa + Σ_lights [ Rd·Ld·max(0, n·l) + Rs·Ls·spec ]
    spec = max(0, v·r)^α, r = 2(n·l)n − l        ("phong")
         = max(0, n·h)^α, h = normalize(l + v)    ("blinn")
    spec = 0 where n·l ≤ 0;  x^0 = 1;  no shadows, linear colour;
    no attenuation unless a point light asks for one: ``attenuation = (kc, kl, kq)``
    (its diffuse and specular terms · 1/(kc + kl·d + kq·d²), and its ambient term too with
    ``attenuate_ambient``), or ``falloff = "inverse_square"``, the spelling of (0, 0, 1);
    v = normalize(eye − p) for a viewer at the eye, −view direction at infinity
    (``render.viewer``; :attr:`~phongref.scene.Scene.local_viewer`);
    spec · (α + 2)/(2π) ("phong") or · (α + 8)/(8π) ("blinn") with
    ``render.specular_normalization = "energy"``, · (α + 2)/8 with ``"brdf"``;
    spec · max(0, n·l) with ``render.specular_nl``; with ``render.fresnel = "schlick"`` the
    specular term's Rs is Schlick's F = Rs + (1 − Rs)(1 − v·h)^5, h = normalize(l + v).

Only what the scene needs is traced into the kernel: a term whose coefficient
products are all zero, a light with nothing to add, positions where no light
or viewer needs them — none of it is computed (see :mod:`phongref.geometry`).

``flat`` evaluates once per triangle at its centroid with its CCW face normal (or, with
``flat_per = "polygon"``, at its polygon's area centroid with its Newell normal; with
``flat_at = "fragment"`` once per sample at its own position, with the same normal),
``gouraud`` once per vertex (colours interpolated; with ``gouraud_clamp = "vertex"`` each
vertex colour clamped to [0, 1] first), ``phong`` once per pixel with the interpolated normal
renormalized. ``flat_normal = "vertex"`` (with ``flat_at = "first"`` / ``"last"``) lights a
flat triangle at its provoking vertex with that vertex's own normal: its Gouraud colour there.

Two-sided lighting (``render.two_sided`` with ``cull = "none"``; ``Needs.two_sided``): a sample
of a back-facing triangle (``Surface.back``, from its window-space winding) is lit with −n —
``flat`` and ``gouraud`` evaluate their per-triangle or per-vertex colours for −n too, and a
back-facing sample takes those (the ``terms`` of that second evaluation go to ``terms["back"]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Callable

import drjit as dr
import numpy as np

from .backend import Types, uniform3, uniforms
from .records import Layout, from_bits, pack, unpack
from .camera import view_direction
from .modes import MODES, Mode

if TYPE_CHECKING:
    from .geometry import DeviceGeometry, Needs
    from .scene import Scene

__all__ = ["Lighting", "ShadingMode", "SHADING_MODES", "MaterialFields", "evaluate", "shade_surface",
           "interpolate", "material_fields", "normalize_safe", "vec3", "evaluated_at", "ENERGY_DIVISOR",
           "specular_energy", "specular_brdf", "SCHLICK_POWER", "vertex_records", "interpolate_records", "corner_ids",
           "VERTEX_SLOTS", "VERTEX"]

#: Energy-normalized specular (``render.specular_normalization = "energy"``): spec · (α + k)/(k·π),
#: k per specular form (the normalization of the cosine lobe max(0, v·r)^α and of max(0, n·h)^α).
ENERGY_DIVISOR = {"phong": 2.0, "blinn": 8.0}


def specular_energy(shininess, specular: str):
    """The energy normalization (α + k)/(k·π) of the specular lobe, k = :data:`ENERGY_DIVISOR`
    of ``specular`` (``"phong"`` or ``"blinn"``); ``shininess`` a number or a per-lane Float."""
    k = ENERGY_DIVISOR[specular]
    return (shininess + k) * (1.0 / (k * math.pi))


def specular_brdf(shininess):
    """The lobe normalization (α + 2)/8 of ``render.specular_normalization = "brdf"`` (three.js's
    ``BRDF_BlinnPhong`` (α + 2)/(2π) · 1/4 under its light intensity π); a number or a per-lane Float."""
    return (shininess + 2.0) * 0.125


#: The power of (1 − v·h) in Schlick's Fresnel approximation (``render.fresnel = "schlick"``).
SCHLICK_POWER = 5


def vec3(T: Types, v):
    """A constant 3-vector (broadcast to every lane)."""
    return T.Array3(*(float(c) for c in v))


def normalize_safe(T: Types, v):
    """v / ‖v‖, and the zero vector (not NaN) where ‖v‖ = 0."""
    n2 = dr.dot(v, v)
    inv = 1.0 / dr.sqrt(dr.select(n2 > 0, n2, 1.0))  # one division, three products
    return dr.select(n2 > 0, v * inv, T.Array3(0.0))


@dataclass(frozen=True)
class Lighting:
    """Everything the model needs besides the surface: lights, viewer, options."""

    scene: "Scene"
    needs: "Needs"

    @property
    def specular(self) -> str:
        return self.scene.render.specular

    @property
    def highlight_guard(self) -> bool:
        return self.scene.render.highlight_guard

    @property
    def local_viewer(self) -> bool:
        return self.scene.local_viewer


@dataclass
class MaterialFields:
    """Ra, Rd, Rs (Array3) and α (a Python float for one material, else a Float) per lane;
    ``one``: the material itself when there is one (its colours then reach the kernel as
    uniforms, products with the lights' taken on the host: a colour change compiles nothing)."""

    ambient: object
    diffuse: object
    specular: object
    shininess: object
    one: object = None


def material_fields(T: Types, materials, index) -> MaterialFields:
    """Material coefficients: literals for one material (``index`` None), gathered per lane by ``index``."""
    if index is None:
        m = materials[0]
        return MaterialFields(vec3(T, m.ambient), vec3(T, m.diffuse), vec3(T, m.specular), float(m.shininess), m)
    obj = index

    def field(name):
        arr = np.array([getattr(m, name) for m in materials], dtype=np.float64)
        if arr.ndim == 1:
            return dr.gather(T.Float, T.Float(arr), obj)
        return dr.gather(T.Array3, T.Array3(arr[:, 0], arr[:, 1], arr[:, 2]), obj)

    return MaterialFields(field("ambient"), field("diffuse"), field("specular"), field("shininess"))


#: Integer shininess up to this is raised by repeated squaring (as ``dr.power`` does for an
#: integer exponent): a handful of multiplications instead of exp2 and log2.
SQUARING_MAX = 1024


def _pow(T: Types, x, alpha):
    """max(0, x)^α with x^0 = 1 and no NaN (α ≥ 0; exp2(α·log2 x) like GLSL's pow, or repeated
    squaring for one material's integer α ≤ :data:`SQUARING_MAX`)."""
    if isinstance(alpha, float):
        if alpha == 0.0:
            return T.Float(1.0)
        if alpha.is_integer() and alpha <= SQUARING_MAX:
            base, k, out = dr.maximum(x, 0.0), int(alpha), None
            while k:
                if k & 1:
                    out = base if out is None else out * base
                k >>= 1
                if k:
                    base = base * base
            return dr.select(x > 0, out, 0.0)
        return dr.select(x > 0, dr.exp2(alpha * dr.log2(dr.select(x > 0, x, 1.0))), 0.0)
    powered = dr.select(x > 0, dr.exp2(alpha * dr.log2(dr.select(x > 0, x, 1.0))), 0.0)
    return dr.select(alpha == 0, 1.0, powered)


def evaluate(T: Types, ctx: Lighting, p, n, mat: MaterialFields, *, terms: dict | None = None):
    """The model at surface points ``p`` (Array3 or None) with unit normals ``n`` (Array3 or None).

    ``terms`` (for :mod:`phongref.inspection`; the renderer passes None and records nothing): a dict
    that receives the arrays on the way to the colour — ``position``, ``normal``, ``view`` and
    ``lights``, per light ``ambient``, ``l``, ``n_dot_l``, ``r`` or ``h``, ``diffuse``, ``specular``
    — each only where the scene needs it.
    """
    scene, needs = ctx.scene, ctx.needs
    # the frame's lights, viewer and (one) material as uniforms (values outside the kernel's code:
    # a moved camera or light, a new colour compile nothing; α stays code: integer powers are
    # repeated squaring); a surface-free ambient-only colour stays a literal
    width = dr.width(p) if p is not None else (dr.width(n) if n is not None else 0)
    const = (lambda v: uniform3(T, v)) if width else (lambda v: vec3(T, v))  # noqa: E731

    def coef(field: str, light_value, scale=None):
        """R·L(·scale) of one term: one uniform (the product taken on the host) for one material."""
        if width and mat.one is not None:
            product = np.multiply(getattr(mat.one, field), light_value)
            return const(product if scale is None else product * scale)
        product = getattr(mat, field) * const(light_value)
        return product if scale is None else product * scale

    def scalar(value):
        """A per-frame number: an opaque uniform (a change compiles nothing) or a literal without lanes."""
        return uniforms(T, [value])[0] if width else T.Float(float(value))

    towards: dict = {}
    attenuations: dict = {}

    def to_light(i: int, light):
        """position − p of point light ``i`` (once per light)."""
        if i not in towards:
            towards[i] = const(light.position) - p
        return towards[i]

    def attenuation(i: int, light):
        """1/(kc + kl·d + kq·d²) of point light ``i`` at ``p`` (0, not Inf, where that is 0), or None;
        only the terms it has are traced (inverse square: 1/d², no square root)."""
        if i not in attenuations:
            k = light.attenuation_factors if light.kind == "point" else None
            att = None
            if k is not None:
                d = to_light(i, light)
                d2 = dr.dot(d, d)
                denom = None
                for c, x in ((k[0], None), (k[1], (lambda: dr.sqrt(d2))), (k[2], (lambda: d2))):
                    if not c:
                        continue
                    term = scalar(c) if x is None else (x() if c == 1.0 else x() * scalar(c))
                    denom = term if denom is None else denom + term
                att = dr.select(denom > 0, 1.0 / dr.select(denom > 0, denom, 1.0), 0.0)
            attenuations[i] = att
        return attenuations[i]

    colour = T.Array3(0.0)
    rec = None
    dimmed = [i for i, L in enumerate(scene.lights)  # lights whose ambient term is attenuated
              if needs.ambient and L.attenuate_ambient and L.attenuation_factors is not None]
    if terms is not None:
        rec = terms.setdefault("lights", [{} for _ in scene.lights])
        terms.update(position=p, normal=n, view=None)
        for i, (r, L) in enumerate(zip(rec, scene.lights)):
            if needs.ambient:
                r["ambient"] = mat.ambient * vec3(T, L.ambient)
                if i in dimmed:
                    r["ambient"] = r["ambient"] * attenuation(i, L)
    if needs.ambient:
        la = np.sum([L.ambient for i, L in enumerate(scene.lights) if i not in dimmed], axis=0) \
            if len(dimmed) < len(scene.lights) else None
        if la is not None:
            colour += coef("ambient", la)
        for i in dimmed:
            colour += coef("ambient", scene.lights[i].ambient) * attenuation(i, scene.lights[i])
    if not needs.normals:
        return colour
    settings = scene.render
    v = None
    if any(s for _, s in needs.lights):
        if ctx.local_viewer:
            v = normalize_safe(T, const(scene.camera.eye) - p)
        else:  # the viewer at infinity (orthographic, or render.viewer = "infinite")
            v = const(-view_direction(scene.camera))
        if terms is not None:
            terms["view"] = v
    energy = None  # the specular term's lobe normalization: a float, or per lane
    if settings.specular_normalization == "energy":
        energy = specular_energy(mat.shininess, ctx.specular)
    elif settings.specular_normalization == "brdf":
        energy = specular_brdf(mat.shininess)
    for i, (light, (want_d, want_s)) in enumerate(zip(scene.lights, needs.lights)):
        if not (want_d or want_s):
            continue
        if light.kind == "point":
            l = normalize_safe(T, to_light(i, light))
        else:
            d = np.asarray(light.direction, dtype=np.float64)
            l = const(-d / np.linalg.norm(d))
        att = attenuation(i, light)
        ndl = dr.dot(n, l)
        if rec is not None:
            rec[i].update(l=l, n_dot_l=ndl)
            if att is not None:  # the point light's distance and its factor 1/(kc + kl·d + kq·d²)
                rec[i].update(distance=dr.norm(to_light(i, light)), attenuation=att)
        if want_d:
            lambert = dr.maximum(ndl, 0.0)
            diffuse = coef("diffuse", light.diffuse) * (lambert if att is None else lambert * att)
            colour += diffuse
            if rec is not None:
                rec[i]["diffuse"] = diffuse
        if want_s:
            h = None
            if ctx.specular == "phong":
                r = 2.0 * ndl * n - l
                x = dr.dot(v, r)
            else:
                r = h = normalize_safe(T, l + v)
                x = dr.dot(n, r)
            s = _pow(T, x, mat.shininess)
            if ctx.highlight_guard:
                s = dr.select(ndl > 0, s, 0.0)
            if settings.specular_nl:
                s = s * dr.maximum(ndl, 0.0)
            if att is not None:
                s = s * att
            if settings.fresnel == "schlick":  # Rs → F = Rs + (1 − Rs)(1 − v·h)^5 = Rs·(1 − w) + w
                if h is None:
                    h = normalize_safe(T, l + v)
                w = _pow(T, 1.0 - dr.clip(dr.dot(v, h), 0.0, 1.0), float(SCHLICK_POWER))
                white = const(light.specular) if energy is None else (
                    const(np.multiply(light.specular, energy)) if isinstance(energy, float)
                    else const(light.specular) * energy)
                fresnel = coef("specular", light.specular, energy) * (1.0 - w) + white * w
                specular = fresnel * s
                if rec is not None:
                    rec[i]["fresnel"] = w
            else:
                specular = coef("specular", light.specular, energy) * s
            colour += specular
            if rec is not None:
                rec[i].update({"r" if ctx.specular == "phong" else "h": r, "specular": specular})
    return colour


def interpolate(T: Types, attr, faces, surface):
    """Barycentric interpolation of per-vertex data at visible samples (nvdiffrast's ``interpolate``).

    Parameters
    ----------
    attr : Array3, [n]
        One value per vertex.
    faces : tuple of 3 UInt32, [m]
        The index buffer ``attr`` is indexed by.
    surface : Surface
        ``tri`` UInt32 [K] (triangle per sample) and ``bary`` 3 × Float [K] (weights of its vertices).

    Returns
    -------
    Array3, [K]
    """
    out = None
    for i, b in zip(corner_ids(T, faces, surface), surface.bary):
        term = dr.gather(type(attr), attr, i) * b
        out = term if out is None else out + term
    return out


def corner_ids(T: Types, faces, surface) -> list:
    """The vertices (of ``faces``, the index buffer the surface was drawn from) of each sample's
    triangle: ``surface.corners`` where the rasterizer read them with the primitive's record, else
    gathered from ``surface.tri``."""
    return surface.corners or [dr.gather(T.UInt32, f, surface.tri) for f in faces]


def _array3(T: Types, slots):
    return T.Array3(*(from_bits(T, b, T.Float) for b in slots))


#: The slots of a vertex record (:func:`vertex_records`): the position, then the normal.
VERTEX_SLOTS = ("x", "y", "z", "nx", "ny", "nz")
#: Its slots by name, and its width (8).
VERTEX = Layout(VERTEX_SLOTS)


def vertex_records(T: Types, dg: "DeviceGeometry"):
    """The positions and normals of ``dg``'s vertices interleaved, one record of :data:`VERTEX_SLOTS`
    per vertex (:func:`~phongref.records.pack`; 8 slots, two unused), evaluated; None
    without normals. What :func:`shade_surface` takes as ``records``: Phong shading then reads a
    corner's position and normal with one packet gather instead of six gathers."""
    if dg.normals is None:
        return None
    v, n = dg.vertices, dg.normals
    records = pack(T, [v.x, v.y, v.z, n.x, n.y, n.z], VERTEX.width)
    dr.eval(records)
    return records


def interpolate_records(T: Types, records, width: int, firsts, faces, surface, *, corners=None) -> list:
    """:func:`interpolate` of Array3 attributes kept in per-vertex records of ``width`` slots
    (:func:`~phongref.backend.pack`), the attribute in slots ``first`` … ``first + 2`` for each of
    ``firsts``: one packet gather per corner for all of them, or none where ``corners`` holds the
    three corners' slots of those records already (read with the primitive's:
    ``Surface.corner_slots``). The same arithmetic as :func:`interpolate` (bit-identical results)."""
    if corners is None:
        corners = [unpack(T, records, i, width) for i in corner_ids(T, faces, surface)]
    out = []
    for first in firsts:
        acc = None
        for c, b in zip(corners, surface.bary):
            term = _array3(T, c[first:first + 3]) * b
            acc = term if acc is None else acc + term
        out.append(acc)
    return out


def _packed(T: Types, values, n: int):
    """One or two Array3 ``values`` of ``n`` > 1 lanes each as one record per element (slots 0–2,
    then 3–5: :func:`~phongref.records.pack`), and the record width; None otherwise (a
    literal colour without lanes stays a gather)."""
    if n > 1 and all(dr.width(v) == n for v in values):
        width = 4 if len(values) == 1 else 8
        return pack(T, [c for v in values for c in (v.x, v.y, v.z)], width), width
    return None


def _per_element(T: Types, values, index, n: int) -> list:
    """``[dr.gather(T.Array3, v, index) for v in values]`` for Array3 values of one width: read with
    one packet gather per lane when they pack (:func:`_packed`)."""
    packed = _packed(T, values, n)
    if packed is None:
        return [dr.gather(T.Array3, v, index) for v in values]
    got = unpack(T, packed[0], index, packed[1])
    return [_array3(T, got[3 * k:3 * k + 3]) for k in range(len(values))]


def _interpolate_all(T: Types, values, faces, surface, n: int) -> list:
    """:func:`interpolate` of each of ``values`` (per-vertex Array3 of ``n`` lanes): one packet
    gather per corner when they pack (:func:`_packed`)."""
    packed = _packed(T, values, n)
    if packed is None:
        return [interpolate(T, v, faces, surface) for v in values]
    return interpolate_records(T, packed[0], packed[1], [3 * k for k in range(len(values))], faces, surface)


def _back_terms(terms):
    """Where the −n evaluation of a two-sided back face records its terms (see :func:`evaluate`)."""
    return None if terms is None else terms.setdefault("back", {})


def _flat(T: Types, dg: "DeviceGeometry", ctx: Lighting, surface, renormalize: bool, terms=None, records=None):
    # once per polygon: at the centroid (or the corner render.flat_at names), with the CCW face normal;
    # flat_at = "fragment": once per sample at its own position, with the same normal
    needs = ctx.needs
    at = ctx.scene.render.flat_at
    # flat_normal = "vertex" (flat_at first | last): the provoking vertex's own normal, not the face's
    own = ctx.scene.render.flat_normal == "vertex"
    polygon = dg.flat_points is not None  # flat_per = "polygon": its area centroid and Newell normal
    per_sample = at == "fragment"
    at_point = needs.positions and not per_sample
    corners = None
    if (needs.normals and not polygon and not own) or (at_point and not (polygon and at == "centroid")):
        corners = [dr.gather(T.Array3, dg.vertices, f) for f in dg.faces]
    n = c = None
    if needs.normals and own:
        n = dr.gather(T.Array3, dg.normals, dg.faces[0] if at == "first" else dg.faces[2])
    elif needs.normals:
        p0, p1, p2 = corners or (None,) * 3
        n = dg.flat_normals if polygon else normalize_safe(T, dr.cross(p1 - p0, p2 - p0))
    if at_point:
        if at == "first" or at == "last":  # a triangle's corner (render.flat_at), polygon or not
            c = corners[0] if at == "first" else corners[2]
        else:
            c = dg.flat_points if polygon else (corners[0] + corners[1] + corners[2]) * (1.0 / 3.0)
    if per_sample:  # the face normal at every sample, the position interpolated (as Phong's)
        if n is not None:
            n = dr.gather(T.Array3, n, surface.tri)
            if needs.two_sided:
                n = dr.select(surface.back, -n, n)
        p = interpolate(T, dg.vertices, dg.faces, surface) if needs.positions else None
        mat = None if dg.face_material is None else dr.gather(T.UInt32, dg.face_material, surface.tri)
        return evaluate(T, ctx, p, n, material_fields(T, dg.materials, mat), terms=terms)
    mat = material_fields(T, dg.materials, dg.face_material)
    front = evaluate(T, ctx, c, n, mat, terms=terms)
    if not needs.two_sided:
        return _per_element(T, [front], surface.tri, dr.width(dg.faces[0]))[0]
    # the same point lit with −n, for the back-facing samples
    back = evaluate(T, ctx, c, -n, mat, terms=_back_terms(terms))
    colour, back = _per_element(T, [front, back], surface.tri, dr.width(dg.faces[0]))
    return dr.select(surface.back, back, colour)


def _gouraud(T: Types, dg: "DeviceGeometry", ctx: Lighting, surface, renormalize: bool, terms=None, records=None):
    # once per vertex, colours interpolated (two-sided: the vertex colours for −n too, as fixed-function GL)
    needs = ctx.needs
    p = dg.vertices if needs.positions else None
    mat = material_fields(T, dg.materials, dg.vertex_material)
    # gouraud_clamp = "vertex": each vertex colour clamped to [0, 1] before it is interpolated (OpenGL)
    clamped = (lambda c: dr.clip(c, 0.0, 1.0)) if ctx.scene.render.gouraud_clamp == "vertex" else (lambda c: c)  # noqa: E731
    front = clamped(evaluate(T, ctx, p, dg.normals if needs.normals else None, mat, terms=terms))
    nv = dr.width(dg.vertices)
    if not needs.two_sided:
        return _interpolate_all(T, [front], dg.faces, surface, nv)[0]
    back = clamped(evaluate(T, ctx, p, -dg.normals, mat, terms=_back_terms(terms)))
    colour, back = _interpolate_all(T, [front, back], dg.faces, surface, nv)
    return dr.select(surface.back, back, colour)


def _phong(T: Types, dg: "DeviceGeometry", ctx: Lighting, surface, renormalize: bool, terms=None, records=None):
    # once per sample: position and normal interpolated, the normal renormalized (and −n on a two-sided back face)
    needs = ctx.needs
    p = n = None
    if records is not None and needs.normals:  # one packet gather per corner (vertex_records), or none
        p, n = interpolate_records(T, records, VERTEX.width, (VERTEX.x, VERTEX.nx), dg.faces, surface,
                                   corners=surface.corner_slots)
        p = p if needs.positions else None
    elif needs.positions:
        p = interpolate(T, dg.vertices, dg.faces, surface)
    if needs.normals:
        if n is None:
            n = interpolate(T, dg.normals, dg.faces, surface)
        if renormalize:
            n = normalize_safe(T, n)
        if needs.two_sided:
            n = dr.select(surface.back, -n, n)
    mat = None if dg.face_material is None else dr.gather(T.UInt32, dg.face_material, surface.tri)
    return evaluate(T, ctx, p, n, material_fields(T, dg.materials, mat), terms=terms)


@dataclass(frozen=True)
class ShadingMode(Mode):
    """A row of :data:`phongref.modes.MODES` with its shading function attached.

    ``shade(T, dg, ctx, surface, renormalize, terms=None, records=None)``: the colour of each visible
    sample (``terms``: see :func:`evaluate`; its arrays are per ``evaluated`` unit: face, vertex or
    sample; ``records``: :func:`vertex_records`, which Phong reads its corners from, the others ignore).
    """

    shade: Callable


#: Each mode's shading function (the modes themselves, as data: :data:`phongref.modes.MODES`).
_SHADE = {"flat": _flat, "gouraud": _gouraud, "phong": _phong}

#: The modes of :data:`phongref.modes.MODES`, each with its function (same names, same order).
SHADING_MODES = {name: ShadingMode(**{f.name: getattr(mode, f.name) for f in fields(Mode)}, shade=_SHADE[name])
                 for name, mode in MODES.items()}


def evaluated_at(render) -> str:
    """Where ``render`` (:class:`~phongref.scene.RenderSettings`) evaluates the model: its mode's
    ``evaluated``, except flat shading with ``flat_at = "fragment"``, which evaluates per sample."""
    evaluated = SHADING_MODES[render.shading].evaluated
    return "fragment" if evaluated == "face" and render.flat_at == "fragment" else evaluated


def shade_surface(T: Types, dg: "DeviceGeometry", ctx: Lighting, surface, *, mode: str, renormalize: bool = True,
                  terms: dict | None = None, records=None):
    """Colour of each visible sample of ``surface`` (``tri`` [K], ``bary`` 3 × [K]) in shading ``mode``.

    ``terms``: a dict to receive the model's intermediate arrays (:func:`evaluate`), or None.
    ``records``: ``dg``'s :func:`vertex_records` (Phong reads its corners from them, or from the
    surface's ``corner_slots`` where the rasterizer's primitives carry them), or None.

    Returns
    -------
    Array3, [K] working precision
    """
    return SHADING_MODES[mode].shade(T, dg, ctx, surface, renormalize, terms, records)
