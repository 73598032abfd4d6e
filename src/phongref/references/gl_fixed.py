"""The ``gl-fixed`` peer: OpenGL's fixed-function lighting (Mesa OSMesa, llvmpipe), no shader.

A phongref scene drawn the way a fixed-function program draws it: ``glLight*`` per light,
``glMaterial*`` per material, ``glLightModel*`` for the viewer and two-sided lighting,
``glShadeModel(GL_SMOOTH | GL_FLAT)`` and the 8-bit framebuffer read back. The drawing happens
in a child process (:mod:`phongref.references.gl_fixed_draw` under
:mod:`phongref.references.peer_worker`).

The mapping (the one place; docs/references.md, "gl-fixed"):

* ``GL_LIGHT_MODEL_AMBIENT`` = 0 (GL's default is 0.2), emission 0: the ambient is Σ La·Ra only;
* per light ``GL_AMBIENT`` = La, ``GL_DIFFUSE`` = Ld, ``GL_SPECULAR`` = Ls; a point light's
  ``GL_POSITION`` = (p, 1), a directional light's (−d/|d|, 0), both given under the view
  matrix (world space, as GL users set lights); spot cutoff 180;
* attenuation (kc, kl, kq): (1, 0, 0) for no falloff, (0, 0, 1) for ``falloff =
  "inverse_square"``, or ``lights[i].attenuation``; GL scales the light's ambient term too;
* ``GL_AMBIENT`` / ``GL_DIFFUSE`` / ``GL_SPECULAR`` / ``GL_SHININESS`` of the material
  (front and back) = Ra, Rd, Rs, α (GL allows α ≤ 128);
* ``GL_LIGHT_MODEL_LOCAL_VIEWER`` = the scene's viewer (``render.viewer``),
  ``GL_LIGHT_MODEL_TWO_SIDE`` = ``render.two_sided``, ``GL_CULL_FACE`` = ``render.cull``;
* gouraud → ``GL_SMOOTH`` with the vertex normals; flat → ``GL_FLAT``, the provoking vertex
  ``render.flat_at`` (``glProvokingVertex``), each corner carrying the face normal
  (``render.flat_normal = "face"``) or its own vertex normal (``"vertex"``);
* ``GL_NORMALIZE`` on; the projection and view matrices are phongref's own (gluPerspective /
  glOrtho, gluLookAt), relative to the frame's origin as the other references.

Its conventions (declared in its registry row; those that depend on another option checked by
:func:`check_limits`): Blinn's half vector, the highlight only where n·l > 0, no normalization,
per-vertex clamping (``render.gouraud_clamp = "vertex"``), flat shading at the first or last
vertex, an attenuated light's ambient attenuated too, pixel centres, standard depth, clamped
8-bit output.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..camera import projection_matrix, view_matrix
from ..errors import SceneError
from ..geometry import assemble, frame_origin, object_materials, relative_to, requirements
from ..normals import face_normals
from ..environment import importable
from ..scene import Scene
from . import split_materials
from .peers import PeerRenderer, as_f32, call, missing_runtime, require

__all__ = ["GLFixedRenderer", "check_limits", "runtime", "payload", "versions", "MAX_LIGHTS", "MAX_SHININESS", "NAME"]

NAME = "gl-fixed"
MAX_LIGHTS = 8  # GL_MAX_LIGHTS of every implementation (the GL minimum)
MAX_SHININESS = 128.0  # glMaterialf(GL_SHININESS) accepts [0, 128]
_DRAW = "phongref.references.gl_fixed_draw"


def runtime() -> None:
    """What the peer runs on (PyOpenGL, Mesa's OSMesa); a :class:`SceneError` naming what is not installed."""
    if not importable("OpenGL"):
        raise missing_runtime(NAME, "PyOpenGL", "pip install pyopengl; Debian: apt-get install libosmesa6")
    import ctypes.util

    if ctypes.util.find_library("OSMesa") is None:
        raise missing_runtime(NAME, "Mesa's OSMesa library", "Debian: apt-get install libosmesa6")


def check_limits(scene: Scene) -> None:
    """The fixed function's conventions that depend on other options (the registry row declares the
    rest): flat shading at the provoking vertex, Gouraud clamped per vertex, an attenuated light's
    ambient attenuated too; GL's limits (8 lights, α ≤ 128); the runtime."""
    r = scene.render
    p = NAME
    if r.shading == "flat":
        require(p, "render.flat_at", r.flat_at, ("last", "first"), "GL_FLAT takes the provoking vertex's colour")
    else:
        require(p, "render.gouraud_clamp", r.gouraud_clamp, ("vertex",),
                "GL clamps each vertex colour before interpolation")
    if len(scene.lights) > MAX_LIGHTS:
        raise SceneError("lights", f"{len(scene.lights)} lights", f"backend {p!r} has GL_MAX_LIGHTS = {MAX_LIGHTS}")
    for i, L in enumerate(scene.lights):
        if L.attenuation_factors is not None:
            require(p, f"lights[{i}].attenuate_ambient", L.attenuate_ambient, (True,),
                    "GL attenuates the light's ambient term with its diffuse and specular")
    for i, o in enumerate(scene.objects):
        require(p, f"objects[{i}].flat_per", o.flat_per, ("triangle",), "GL draws triangles")
        for m in object_materials(o, scene.base_dir, f"objects[{i}]")[0]:
            if m.shininess > MAX_SHININESS:
                raise SceneError(f"objects[{i}].material.shininess", m.shininess,
                                 f"backend {p!r}: GL_SHININESS is at most 128")
    runtime()


def _objects(scene: Scene, origin) -> list[dict]:
    """Per material slot: corners (flat with face normals: three per triangle), normals, faces."""
    r = scene.render
    flat = r.shading == "flat"
    face_normal = flat and r.flat_normal == "face"
    needs = replace(requirements(scene), vertex_normals=not face_normal)
    geo = assemble(scene, needs)
    geo = replace(geo, vertices=geo.vertices - np.asarray(origin, dtype=np.float64))
    out = []
    for slot, (V, F, N) in split_materials(geo):
        m = geo.materials[slot]
        if face_normal:
            fn = face_normals(V, F)
            obj = {"positions": as_f32(V[F].reshape(-1, 3)), "normals": as_f32(np.repeat(fn, 3, axis=0)),
                   "faces": np.arange(3 * len(F), dtype=np.uint32).reshape(-1, 3)}
        else:
            obj = {"positions": as_f32(V), "normals": as_f32(N), "faces": F.astype(np.uint32)}
        obj.update(ambient=m.ambient, diffuse=m.diffuse, specular=m.specular, shininess=float(m.shininess))
        out.append(obj)
    return out


def payload(scene: Scene) -> dict:
    """The draw message of one frame: phongref's quantities set as GL state (the mapping above)."""
    origin = frame_origin(scene)
    rel = relative_to(scene, origin)
    r, cam, k = scene.render, rel.camera, scene.render.ssaa
    lights = []
    for L in rel.lights:
        if L.kind == "point":
            position = (*L.position, 1.0)
        else:
            d = -np.asarray(L.direction, dtype=np.float64)
            position = (*(d / np.linalg.norm(d)), 0.0)
        lights.append({"position": position, "ambient": L.ambient, "diffuse": L.diffuse, "specular": L.specular,
                       "attenuation": L.attenuation_factors or (1.0, 0.0, 0.0)})
    return {
        "width": cam.width * k, "height": cam.height * k,
        "projection": projection_matrix(cam), "modelview": view_matrix(cam),
        "background": tuple(float(np.clip(c, 0, 1)) for c in r.background), "cull": r.cull,
        "smooth": r.shading != "flat", "provoking": r.flat_at if r.shading == "flat" else "last",
        "local_viewer": scene.local_viewer, "two_side": r.two_sided, "lights": lights,
        "objects": _objects(scene, origin),
    }


class GLFixedRenderer(PeerRenderer):
    """OpenGL's fixed function drawing the scene (each frame sends the whole scene: small scenes)."""

    draw, label = _DRAW, "gl-fixed (OSMesa)"

    def message(self, scene: Scene) -> dict:
        return payload(scene)


def versions() -> dict:
    """The OpenGL version and renderer strings of the context the peer draws with."""
    return call(_DRAW, GLFixedRenderer.label, {"versions": True})
