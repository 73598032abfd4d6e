"""The OpenGL reference: pyrender on Mesa OSMesa (llvmpipe) running phongref's GLSL.

Same scene, camera, pixel-centre sampling and linear colours as the rasterizer.
OSMesa has one sample per pixel, so SSAA renders k× larger and box-filters with
the same filter. OpenGL writes 8-bit colour, so every sample is clamped to
[0, 1] and quantized (``render.clamp = false`` cannot be honoured here).

Rendering happens in a worker process (:mod:`phongref.references.gl_worker`)
that keeps its renderer and the prepared meshes across frames: a camera, light
or material change sends only the frame's uniforms. A driver crash or hang
becomes a :class:`~phongref.errors.BackendError` for that frame, and the next
call starts a fresh worker (and sends the meshes again).
"""

from __future__ import annotations

import atexit
import itertools
from dataclasses import replace

import numpy as np

from ..backends import Renderer
from ..camera import projection_matrix, view_direction, view_matrix
from ..errors import BackendError, SceneError
from ..geometry import (DeviceGeometry, assemble, frame_origin, geometry_key, object_materials, relative_to,
                        requirements, scene_materials)
from ..normals import face_normals
from ..scene import PROVOKING, Light, Material, Scene
from ..shade import SHADING_MODES
from . import box_filter, split_materials
from .peers import TIMEOUT, ChildProcess

__all__ = ["OpenGLRenderer", "SeedRenderer", "seed_equivalent", "check_limits", "check_seed", "MAX_LIGHTS", "close"]

MAX_LIGHTS = 8  # model.glsl


class _Worker(ChildProcess):
    """``python -m phongref.references.gl_worker`` with pickles over its stdin/stdout."""

    #: The worker's command line (tests point it at a crashing or hanging stand-in).
    COMMAND = ("-m", "phongref.references.gl_worker")
    GRACE = 2.0

    def __init__(self):
        super().__init__(self.COMMAND, "pyrender worker")

    def render(self, payload: dict, timeout: float) -> np.ndarray:
        status, value = self.exchange(payload, timeout)
        if status == "missing":
            return None  # the worker no longer holds these meshes (it keeps KEEP_SCENES): send them again
        if status != "ok":
            raise BackendError(f"pyrender: {value}")
        return value  # (uint8 image, seconds the worker spent rendering and reading back)


_worker: _Worker | None = None


def close() -> None:
    """Stop the worker process (it is restarted on the next render)."""
    global _worker
    if _worker is not None:
        _worker.stop()
        _worker = None


atexit.register(close)


def _f32(v):
    return np.asarray(v, dtype=np.float32)


def _material_uniforms(m: Material) -> dict:
    return {"mat_ambient": _f32(m.ambient), "mat_diffuse": _f32(m.diffuse), "mat_specular": _f32(m.specular),
            "mat_shininess": float(m.shininess)}


def _light_uniforms(lights) -> dict:
    if len(lights) > MAX_LIGHTS:
        raise SceneError("lights", f"{len(lights)} lights", f"the OpenGL reference shader takes at most {MAX_LIGHTS}")
    u = {"n_lights": len(lights)}
    for i, L in enumerate(lights):
        if L.kind == "point":
            u[f"light_vec[{i}]"] = _f32([*L.position, 1.0])
        else:
            d = -np.asarray(L.direction, dtype=np.float64)
            u[f"light_vec[{i}]"] = _f32([*(d / np.linalg.norm(d)), 0.0])
        u[f"light_ambient[{i}]"] = _f32(L.ambient)
        u[f"light_diffuse[{i}]"] = _f32(L.diffuse)
        u[f"light_specular[{i}]"] = _f32(L.specular)
    if any(L.attenuation_factors is not None for L in lights):  # model.glsl's ATTENUATION: only when a light asks
        for i, L in enumerate(lights):
            k = L.attenuation_factors
            u[f"light_attenuation[{i}]"] = _f32([0.0, 0.0, 0.0, 0.0] if k is None
                                                 else [*k, 2.0 if L.attenuate_ambient else 1.0])
    return u


def _mesh_objects(geo, flat: bool, flat_at: str = "centroid", flat_normal: str = "face") -> list[dict]:
    """One GL primitive per material slot: positions, normals, faces (and, for flat shading, one
    vertex per corner carrying the face normal — or, with ``flat_normal = "vertex"``, the
    provoking vertex's own — and the centroid — or the corner ``flat_at`` names — in ``tangents``)."""
    objects = []
    for slot, (V, F, N) in split_materials(geo):
        if flat:
            if geo.flat_points is None:
                fn, centroid = face_normals(V, F), V[F].mean(axis=1)
            else:  # flat_per = "polygon": the polygon's Newell normal and area centroid
                mask = geo.face_material == slot
                fn, centroid = geo.flat_normals[mask], geo.flat_points[mask]
            if flat_at in PROVOKING:  # the corner render.flat_at names (the diagnosis of a common mistake)
                corner = F[:, 0] if flat_at == "first" else F[:, 2]
                centroid = V[corner]
                if flat_normal == "vertex":  # GL_FLAT: the provoking vertex's own normal
                    fn = N[corner]
            obj = {"positions": _f32(V[F].reshape(-1, 3)), "normals": _f32(np.repeat(fn, 3, axis=0)),
                   "tangents": _f32(np.repeat(np.c_[centroid, np.ones(len(F))], 3, axis=0)),
                   "faces": np.arange(3 * len(F), dtype=np.uint32).reshape(-1, 3)}
        else:
            obj = {"positions": _f32(V), "normals": _f32(N), "faces": F.astype(np.uint32)}
        obj["material"] = slot
        objects.append(obj)
    return objects


def _sample_shift(P: np.ndarray, offset: float, width: int, height: int) -> np.ndarray:
    """``P`` moved so that GL's pixel-centre samples land where ``render.pixel_offset`` puts them.

    Sampling at (i + offset) equals sampling the image moved by 0.5 − offset samples at the
    centres: right in x, down in y (row 0 at the top), i.e. NDC x + 2s/W, y − 2s/H.
    """
    s = 0.5 - offset
    if not s:
        return P
    P = P.copy()
    P[0] += (2 * s / width) * P[3]
    P[1] -= (2 * s / height) * P[3]
    return P


def _frame_payload(scene: Scene, seed: bool) -> dict:
    """Everything of a frame but the meshes (see :mod:`phongref.references.gl_worker`)."""
    r, cam, k = scene.render, scene.camera, scene.render.ssaa
    materials = []
    for m in scene_materials(scene):
        u = _material_uniforms(m)
        if seed:
            L = scene.lights[0]
            u.update(seed_cr=_f32([*m.diffuse, 1.0]), seed_cl=_f32([*L.diffuse, 1.0]),
                     seed_light_position=_f32(L.position))
        materials.append(u)
    defines = {"INTERP": "noperspective" if r.interpolation == "affine" else "smooth"}
    for flag, on in (("BLINN", r.specular == "blinn"), ("VIEWER_AT_INFINITY", not scene.local_viewer),
                     ("GUARD", r.highlight_guard), ("NO_RENORMALIZE", not r.renormalize),
                     ("ATTENUATION", any(L.attenuation_factors is not None for L in scene.lights)),
                     ("ENERGY", r.specular_normalization == "energy"), ("BRDF", r.specular_normalization == "brdf"),
                     ("SPECULAR_NL", r.specular_nl), ("FRESNEL", r.fresnel == "schlick"),
                     ("VERTEX_CLAMP", r.gouraud_clamp == "vertex"), ("TWO_SIDED", scene.back_faces_lit),
                     ("FLAT_AT_FRAGMENT", r.flat_at == "fragment")):
        if on:
            defines[flag] = 1
    uniforms = _light_uniforms(scene.lights)
    uniforms["view_to_viewer"] = _f32(-view_direction(cam))
    return {
        "width": cam.width * k, "height": cam.height * k,
        "projection": _sample_shift(projection_matrix(cam), r.pixel_offset, cam.width * k, cam.height * k),
        "camera_pose": np.linalg.inv(view_matrix(cam)),
        "background": np.clip(_f32(r.background), 0, 1), "cull": r.cull,
        "shader": ("seed_" if seed else "") + SHADING_MODES[r.shading].glsl, "defines": defines,
        "uniforms": uniforms, "materials": materials,
    }


def check_limits(scene: Scene) -> None:
    """What the OpenGL reference cannot represent beyond the registry's options."""
    if len(scene.lights) > MAX_LIGHTS:
        raise SceneError("lights", f"{len(scene.lights)} lights",
                         f"backend 'pyrender' takes at most {MAX_LIGHTS} (model.glsl)")


_ids = itertools.count()


class OpenGLRenderer(Renderer):
    """The OpenGL reference prepared for one scene: the worker keeps its meshes between frames.

    ``last_seconds`` is the worker's own time for the last frame (draw and ``glReadPixels``),
    without the pipe transfer.
    """

    seed = False
    #: Mesh layouts a renderer keeps (flat shading needs its own per-corner layout).
    KEEP = 4

    def __init__(self, scene: Scene, *, device: str, backend, timeout: float = TIMEOUT):
        super().__init__(scene, device=device, backend=backend)
        self.timeout = timeout
        self.last_seconds = None
        self._meshes: dict = {}  # (geometry key, flat) -> (wire key, objects)
        self._sent: set = set()  # wire keys the current worker holds
        self._worker = None
        self._objects(scene, requirements(scene))

    def _objects(self, scene: Scene, needs):
        """(wire key, GL mesh payload): vertex buffers relative to the frame's origin, so under
        ``render.origin = "camera"`` a camera change sends the meshes again (from the kept geometry)."""
        flat = SHADING_MODES[scene.render.shading].evaluated == "face"
        at = scene.render.flat_at if flat else None
        own = flat and scene.render.flat_normal == "vertex"  # flat with the provoking vertex's normal
        key = (geometry_key(scene), flat, at, own)
        origin = frame_origin(scene)
        got = self._meshes.get(key)
        if got is None:
            if len(self._meshes) >= self.KEEP:
                self._meshes.pop(next(iter(self._meshes)))
            # the GL shaders always take a normal attribute
            got = (assemble(scene, replace(needs, vertex_normals=not flat or own)), None, None, None)
        if got[3] != origin:
            geo = got[0]
            moved = replace(geo, vertices=DeviceGeometry.positions(geo, origin, np.float64),
                            flat_points=DeviceGeometry.positions(geo, origin, np.float64, "flat_points"))
            got = (geo, f"gl-{next(_ids)}", _mesh_objects(moved, flat, at, "vertex" if own else "face"), origin)
        self._meshes[key] = got
        return got[1], got[2]

    def _frame(self, scene: Scene) -> np.ndarray:
        global _worker
        if _worker is None or not _worker.alive():
            _worker = _Worker()
        if self._worker is not _worker:
            self._worker, self._sent = _worker, set()
        wire, objects = self._objects(scene, requirements(scene))
        message = {"key": wire, "frame": _frame_payload(relative_to(scene, frame_origin(scene)), self.seed)}
        if wire not in self._sent:
            message["objects"] = objects
        try:
            answer = _worker.render(message, self.timeout)
            if answer is None:
                message["objects"] = objects
                answer = _worker.render(message, self.timeout)
            image, self.last_seconds = answer
        except BackendError:
            close()
            raise
        self._sent.add(wire)
        self._info = {"primitives": len(objects), "meshes_sent": "objects" in message}
        return box_filter(image.astype(np.float32) / 255.0, scene.render.ssaa)

    def close(self) -> None:
        """Forget this renderer's meshes in the worker (the worker itself is shared; see :func:`close`)."""
        if self._worker is not None and self._worker is _worker and _worker.alive():
            for wire in self._sent:
                try:
                    _worker.render({"drop": wire}, self.timeout)
                except BackendError:
                    break
        self._sent, self._worker = set(), None


class SeedRenderer(OpenGLRenderer):
    """The seed's own two shaders (Gouraud vertex shader, Phong pixel shader: one point light,
    p = 16, ca = 0.2, Blinn half vector, no n·l guard); compare with :func:`seed_equivalent`
    rendered by phongref."""

    seed = True


def check_seed(scene: Scene) -> None:
    """The seed's shaders take exactly one point light (the registry checks the options they honour:
    none of those for other renderers' conventions)."""
    if len(scene.lights) != 1:
        raise SceneError("lights", f"{len(scene.lights)} lights", "the seed's shaders use one point light")


def seed_equivalent(scene: Scene) -> Scene:
    """phongref's setting equal to the seed's shaders on ``scene``.

    The seed computes ``cr·(ca + cl·max(0, n·l)) + cl·(h·n)^16`` (when h·n > 0) with
    ca = 0.2: that is Ra = Rd = cr, La = 0.2, Ld = Ls = cl, Rs = 1, α = 16, Blinn,
    no n·l guard on the highlight, and (pixel shader) no renormalization.
    """
    from ..backends import BACKENDS

    BACKENDS["pyrender-seed"].check(scene)
    L = scene.lights[0]
    light = Light(kind="point", position=L.position, ambient=(0.2, 0.2, 0.2), diffuse=L.diffuse, specular=L.diffuse)
    colours = []
    for i, o in enumerate(scene.objects):
        materials = object_materials(o, scene.base_dir, f"objects[{i}]")[0]
        if len(materials) != 1:
            raise SceneError(f"objects[{i}].material", f"{len(materials)} materials from the file",
                             "the seed's shaders take one colour per object")
        colours.append(materials[0].diffuse)
    objects = tuple(
        replace(o, material=Material(ambient=cr, diffuse=cr, specular=(1.0, 1.0, 1.0), shininess=16.0))
        for o, cr in zip(scene.objects, colours)
    )
    render = replace(scene.render, specular="blinn", highlight_guard=False,
                     renormalize=scene.render.shading != "phong")
    return replace(scene, lights=(light,), objects=objects, render=render)
