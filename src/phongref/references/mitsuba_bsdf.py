"""``mitsuba-bsdf``: the model from Mitsuba's own physics, sharing none of phongref's shading code.

Mitsuba's stock ``direct`` integrator is run on one ray through each sample
position (pixel centres, as every other backend):

* **diffuse**: the stock ``diffuse`` BSDF (reflectance Rd) under a stock
  ``directional`` emitter of irradiance π·Ld reflects Rd·Ld·cosθ.
* **ambient**: a stock ``constant`` emitter of radiance L seen through a
  diffuse BSDF reflects Rd·L on an unoccluded (convex) surface; L = ΣLa·Ra/Rd
  gives Ra·ΣLa.
* **specular**: a Python BSDF registered with ``mi.register_bsdf``
  (``phongref_phong``) adds Rs·q·spec/π to Rd/π (times cosθ), where Ls = q·Ld.

Each directional light is its own pass (a delta light: one emitter sample is
exact) and the ambient pass uses BSDF sampling only (cosine sampling of a
diffuse BSDF under a constant emitter has zero variance): the image is noise-free.

What it can represent, and refuses otherwise with a SceneError:

* one object, and it must be convex (no shadows, no occluded sky);
* directional lights only (Mitsuba's point emitter has 1/r² falloff);
* ambient and specular terms not both present (the constant emitter would be
  reflected by the specular lobe too);
* Ra a multiple of Rd per channel, and Ls = q·Ld with one q for every light;
* shading ``phong`` (Mitsuba shades with its interpolated normal), or ``flat``
  with face normals per fragment (``flat_at = "fragment"``), or at any ``flat_at``
  when there is no specular term (then per-fragment and per-centroid evaluation
  agree); perspective-correct interpolation;
* the viewer where Mitsuba's camera puts it (``render.viewer`` at the eye for a
  perspective camera, at infinity for an orthographic one) when there is a specular
  term; one-sided lighting (no ``two_sided`` with ``cull = "none"``: the BSDFs light
  front sides only). ``specular_normalization = "energy"`` or ``"brdf"`` scales the Phong
  BSDF's lobe; ``specular_nl`` multiplies it by n·l; ``fresnel = "schlick"`` replaces its Rs by
  Schlick's F at the BSDF's own v·h.
"""

from __future__ import annotations

from dataclasses import replace

import drjit as dr
import numpy as np

from ..backends import Renderer
from ..errors import SceneError
from ..geometry import DeviceGeometry, assemble, frame_origin, geometry_key, relative_to, requirements, scene_materials
from ..normals import face_normals
from ..scene import Scene
from ..shade import specular_brdf, specular_energy
from .mitsuba import finish_image, mesh_from_arrays, mitsuba_module, pixel_rays, sensor_dict

__all__ = ["MitsubaBsdfRenderer", "check_supported"]

_REGISTERED: set = set()


def check_supported(scene: Scene) -> None:
    """Raise SceneError unless ``mitsuba-bsdf`` can represent ``scene`` (see the module docstring)."""
    r = scene.render
    if len(scene.objects) != 1:
        raise SceneError("objects", f"{len(scene.objects)} objects", "mitsuba-bsdf represents one convex object only")
    needs = requirements(scene)
    specular = any(s for _, s in needs.lights)
    if needs.ambient and specular:
        raise SceneError("objects[0].material", "ambient and specular",
                         "mitsuba-bsdf cannot show both (its sky would be reflected by the specular lobe)")
    if r.shading == "flat" and specular and r.flat_at != "fragment":
        raise SceneError("render.shading", r.shading, "mitsuba-bsdf shades per fragment: use phong, flat with "
                         "flat_at = 'fragment', or flat without a specular term")
    if specular and scene.local_viewer != (scene.camera.projection == "perspective"):
        raise SceneError("render.viewer", r.viewer, f"mitsuba-bsdf sees from its {scene.camera.projection} camera: "
                         "the viewer at the eye for a perspective camera, at infinity for an orthographic one")
    materials = scene_materials(scene)
    if len(materials) != 1:
        raise SceneError("objects[0].material", f"{len(materials)} materials", "mitsuba-bsdf represents one material")
    m = materials[0]
    Ra, Rd = np.asarray(m.ambient), np.asarray(m.diffuse)
    if needs.ambient and np.any((Ra > 0) & (Rd <= 0)):
        raise SceneError("objects[0].material.diffuse", m.diffuse, "mitsuba-bsdf needs Rd > 0 where Ra > 0")
    if specular:
        _specular_ratio(scene)


def _specular_ratio(scene: Scene) -> np.ndarray:
    """q with Ls = q·Ld for every light (per channel)."""
    q = None
    for i, L in enumerate(scene.lights):
        Ld, Ls = np.asarray(L.diffuse), np.asarray(L.specular)
        if np.any((Ls > 0) & (Ld <= 0)):
            raise SceneError(f"lights[{i}].diffuse", L.diffuse, "mitsuba-bsdf needs Ld > 0 where Ls > 0")
        qi = np.divide(Ls, Ld, out=np.zeros(3), where=Ld > 0)
        if q is not None and not np.allclose(qi, q):
            raise SceneError(f"lights[{i}].specular", L.specular, "mitsuba-bsdf needs one ratio Ls/Ld for all lights")
        q = qi
    return q if q is not None else np.zeros(3)


def _register(mi) -> None:
    if mi.variant() in _REGISTERED:
        return

    class PhongBSDF(mi.BSDF):
        """Rd/π + Rs·q·spec/π (phongref's model under irradiance π·Ld), cosine-weighted.

        Plugin properties: ``rd``, ``rs`` (colours; ``rs`` already times q and the lobe's
        normalization), ``alpha``, ``blinn``, ``guard`` and ``nl`` (booleans: the highlight times
        n·l, and ``fresnel``: Schlick's F in place of Rs, Rs·(1 − w) + ``white``·w with
        w = (1 − v·h)^5 and ``white`` the colour q times the normalization).
        """

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.rd = mi.Color3f(*(float(c) for c in props["rd"]))
            self.rs = mi.Color3f(*(float(c) for c in props["rs"]))
            self.alpha = float(props["alpha"])
            self.blinn = bool(props["blinn"])
            self.guard = bool(props["guard"])
            self.nl = bool(props["nl"])
            white = mi.Color3f(*(float(c) for c in props["white"]))  # read always: Mitsuba refuses unread properties
            self.white = white if bool(props["fresnel"]) else None
            flags = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            self.m_components = [flags]
            self.m_flags = flags

        def _value(self, si, wo):
            wi = si.wi
            ndl = mi.Frame3f.cos_theta(wo)
            if self.blinn:
                x = mi.Frame3f.cos_theta(dr.normalize(wi + wo))
            else:
                x = 2.0 * ndl * mi.Frame3f.cos_theta(wi) - dr.dot(wi, wo)
            spec = mi.Float(1.0) if self.alpha == 0 else dr.select(
                x > 0, dr.exp2(self.alpha * dr.log2(dr.select(x > 0, x, 1.0))), 0.0)
            if self.guard:
                spec = dr.select(ndl > 0, spec, 0.0)
            if self.nl:
                spec = spec * dr.maximum(ndl, 0.0)
            rs = self.rs
            if self.white is not None:  # Schlick: F = Rs + (1 − Rs)(1 − v·h)^5
                m = 1.0 - dr.clip(dr.dot(wi, dr.normalize(wi + wo)), 0.0, 1.0)
                w = m * m * m * m * m
                rs = self.rs * (1.0 - w) + self.white * w
            value = (self.rd * dr.maximum(ndl, 0.0) + rs * spec) * dr.inv_pi
            return dr.select(mi.Frame3f.cos_theta(wi) > 0, value, 0.0)

        def eval(self, ctx, si, wo, active=True):
            return self._value(si, wo)

        def pdf(self, ctx, si, wo, active=True):
            return mi.warp.square_to_cosine_hemisphere_pdf(wo)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self._value(si, wo), self.pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            wo = mi.warp.square_to_cosine_hemisphere(sample2)
            bs = mi.BSDFSample3f()
            bs.wo = wo
            bs.pdf = mi.warp.square_to_cosine_hemisphere_pdf(wo)
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
            bs.sampled_component = mi.UInt32(0)
            value = self._value(si, wo) / dr.select(bs.pdf > 0, bs.pdf, 1.0)
            return bs, dr.select(bs.pdf > 0, value, 0.0)

        def traverse(self, callback):
            pass

        def to_string(self):
            return "PhongBSDF[phongref]"

    mi.register_bsdf("phongref_phong", lambda props: PhongBSDF(props))
    _REGISTERED.add(mi.variant())


def _convex(V: np.ndarray, F: np.ndarray) -> bool:
    import trimesh

    return bool(trimesh.Trimesh(V, F, process=True).is_convex)


def _pass(mi, mesh, emitter: dict, rays, *, emitter_samples: int, bsdf_samples: int):
    """(colour, the Mitsuba scene) of one integrator pass with one emitter."""
    scene = mi.load_dict({"type": "scene", "mesh": mesh, "light": emitter})
    integrator = mi.load_dict({"type": "direct", "emitter_samples": emitter_samples, "bsdf_samples": bsdf_samples})
    sampler = mi.load_dict({"type": "independent", "sample_count": 1})
    sampler.seed(0, dr.width(rays.o))
    colour, _, _ = integrator.sample(scene, sampler, mi.RayDifferential3f(rays))
    return colour, scene


class MitsubaBsdfRenderer(Renderer):
    """Mitsuba's own BSDFs, emitters and integrator (see the module docstring).

    The assembled mesh is kept per geometry; each frame builds its passes (one Mitsuba scene
    per delta light, as the emitters are part of a Mitsuba scene).
    """

    def __init__(self, scene: Scene, *, device: str, backend):
        super().__init__(scene, device=device, backend=backend)
        self.mi = mitsuba_module(device)
        self._geo: dict = {}

    def _arrays(self, scene: Scene):
        needs = requirements(scene, shading="phong")
        origin = frame_origin(scene)
        key = (geometry_key(scene), scene.render.shading == "flat", needs.vertex_normals, origin)
        if key not in self._geo:
            geo = assemble(scene, needs)
            geo = replace(geo, vertices=DeviceGeometry.positions(geo, origin, np.float64))
            if not _convex(geo.vertices, geo.faces):
                mesh = scene.objects[0].mesh
                raise SceneError("objects[0].mesh", mesh if isinstance(mesh, (str, dict)) else "Mesh",
                                 "mitsuba-bsdf represents convex objects only (no shadows, open sky)")
            V, F, N = geo.vertices, geo.faces, geo.normals
            if scene.render.shading == "flat":  # face (or polygon) normals: unshared vertices
                N = np.repeat(face_normals(V, F) if geo.flat_normals is None else geo.flat_normals, 3, axis=0)
                V, F = V[F].reshape(-1, 3), np.arange(3 * len(F)).reshape(-1, 3)
            self._geo.clear()
            self._geo[key] = (V, F, N)
        return self._geo[key]

    def _frame(self, scene: Scene) -> np.ndarray:
        mi = self.mi
        r, cam, k = scene.render, scene.camera, scene.render.ssaa
        W, H = cam.width * k, cam.height * k
        needs = requirements(scene)
        V, F, N = self._arrays(scene)
        scene = relative_to(scene, frame_origin(scene))
        m = scene_materials(scene)[0]
        specular = any(s for _, s in needs.lights)
        diffuse = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [float(c) for c in m.diffuse]}}
        bsdf = diffuse
        if specular:
            _register(mi)
            white = _specular_ratio(scene)
            if r.specular_normalization == "energy":  # the lobe's (α + k)/(k·π)
                white = white * specular_energy(m.shininess, r.specular)
            elif r.specular_normalization == "brdf":  # (α + 2)/8
                white = white * specular_brdf(m.shininess)
            rs = np.asarray(m.specular) * white
            bsdf = {"type": "phongref_phong", "rd": mi.ScalarColor3f(*map(float, m.diffuse)),
                    "rs": mi.ScalarColor3f(*map(float, rs)), "alpha": float(m.shininess),
                    "blinn": r.specular == "blinn", "guard": r.highlight_guard, "nl": r.specular_nl,
                    "fresnel": r.fresnel == "schlick", "white": mi.ScalarColor3f(*map(float, white))}
        sensor = mi.load_dict(sensor_dict(mi, scene, W, H))
        rays = pixel_rays(mi, sensor, W, H, scene.render.pixel_offset)
        total = mi.Color3f(0.0)
        mscene = None
        for L in scene.lights:
            if not np.any(np.asarray(L.diffuse) * np.asarray(m.diffuse) > 0) and not specular:
                continue
            emitter = {"type": "directional", "direction": [float(c) for c in L.direction],
                       "irradiance": {"type": "rgb", "value": [float(np.pi * c) for c in L.diffuse]}}
            colour, mscene = _pass(mi, mesh_from_arrays(mi, V, F, N, bsdf), emitter, rays,
                                   emitter_samples=1, bsdf_samples=0)
            total += colour
        if needs.ambient:
            La = np.sum([L.ambient for L in scene.lights], axis=0)
            Ra, Rd = np.asarray(m.ambient), np.asarray(m.diffuse)
            radiance = np.divide(Ra * La, Rd, out=np.zeros(3), where=Rd > 0)
            emitter = {"type": "constant", "radiance": {"type": "rgb", "value": [float(c) for c in radiance]}}
            # rays that miss the object see the sky: finish_image keeps hits only, the background elsewhere
            colour, mscene = _pass(mi, mesh_from_arrays(mi, V, F, N, diffuse), emitter, rays,
                                   emitter_samples=0, bsdf_samples=1)
            total += colour
        if mscene is None:  # no term to light: only the coverage is left to find
            mscene = mi.load_dict({"type": "scene", "mesh": mesh_from_arrays(mi, V, F, N, diffuse)})
        hit = mscene.ray_intersect_preliminary(rays).is_valid()
        self._info = {"needs": needs.describe(), "samples": W * H}
        return finish_image(mi, scene, total, hit, W, H)

    def close(self) -> None:
        self._geo.clear()
