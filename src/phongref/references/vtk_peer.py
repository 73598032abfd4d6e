"""The ``vtk`` peer: VTK (the PyPI wheel) drawing the scene with its own OpenGL2 shaders, off-screen.

A phongref scene drawn the way a VTK program draws it (see
:mod:`phongref.references.vtk_draw`, which runs in a child process): ``vtkPolyData`` with the
mesh's point normals, ``vtkProperty`` colours and interpolation, scene ``vtkLight``s, a
``vtkCamera`` and an off-screen window through Mesa; 8-bit read-back.

The mapping (the one place; docs/references.md, "vtk"):

* the material's ambient term: ``SetAmbient(1)``, ``SetAmbientColor(Ra·ΣLa)`` — VTK's ambient
  is Ka·ambient colour, a property of the actor, not of its lights;
* ``SetDiffuse(1)``, ``SetDiffuseColor(Rd)``; ``SetSpecular(1)``, ``SetSpecularColor(Rs)``,
  ``SetSpecularPower(α)``;
* one ``vtkLight`` per light, ``SetLightTypeToSceneLight`` (world space), colour Ld (VTK's light
  has one colour for both terms: Ls must equal Ld), intensity 1, cone angle 180 (no spot);
  a point light ``SetPositional(True)`` at p, a directional light from p = −d to the focal point
  0; attenuation values (kc, kl, kq): (1, 0, 0), (0, 0, 1) for ``falloff = "inverse_square"``,
  or ``lights[i].attenuation`` — VTK scales only the diffuse and specular terms;
* phong → ``SetInterpolationToPhong``, flat → ``SetInterpolationToFlat``;
  ``render.cull = "back"`` → ``BackfaceCullingOn``; the camera's eye, target, up, vertical
  view angle (fov_y) or parallel scale (ortho_height / 2), near and far;
  positions relative to the frame's origin.

Its conventions (measured: docs/established-renderers.md; declared in its registry row, those
that depend on another option checked by :func:`check_limits`): per-fragment lighting in every interpolation (VTK's Gouraud is its Phong:
``render.shading = "gouraud"`` is refused), Phong's reflection vector, the viewer at the eye under
either projection (``render.viewer = "local"``), back faces lit with −n (``render.two_sided``),
flat shading with a per-fragment face normal (``render.flat_at = "fragment"``), the ambient not
attenuated, 8-bit clamped output.
"""

from __future__ import annotations


import numpy as np

from ..errors import SceneError
from ..geometry import frame_origin, relative_to, scene_materials
from ..environment import importable
from ..scene import Scene
from .peers import PeerRenderer, as_f32, call, mesh_slots, missing_runtime, require, require_per_fragment

__all__ = ["VTKRenderer", "check_limits", "runtime", "payload", "NAME", "versions"]

NAME = "vtk"
_DRAW = "phongref.references.vtk_draw"


def runtime() -> None:
    """What the peer runs on (the vtk wheel); a :class:`SceneError` naming what is not installed."""
    if not importable("vtkmodules"):
        raise missing_runtime(NAME, "VTK", "pip install 'phongref[peers]' installs the vtk wheel")


def check_limits(scene: Scene) -> None:
    """VTK's conventions that depend on other options (the registry row declares the rest): the
    viewer at the eye, back faces lit with −n, flat shading per fragment; one light colour; the runtime."""
    r = scene.render
    p = NAME
    if not scene.local_viewer:
        require(p, "render.viewer", r.viewer, ("local",), "VTK's highlight uses normalize(-position) in view space")
    require_per_fragment(p, scene, "VTK lights a back face with -n",
                         "VTK's flat normal comes from dFdx/dFdy per fragment")
    specular = any(any(m.specular) for m in scene_materials(scene))
    for i, L in enumerate(scene.lights):
        if specular and any(L.diffuse) and tuple(L.specular) != tuple(L.diffuse):
            raise SceneError(f"lights[{i}].specular", L.specular, f"backend {p!r}: a vtkLight has one colour for "
                             f"its diffuse and specular terms; Ls must equal Ld = {L.diffuse}")
    for i, o in enumerate(scene.objects):
        require(p, f"objects[{i}].flat_per", o.flat_per, ("triangle",), "VTK draws the triangles")
    runtime()


def payload(scene: Scene) -> dict:
    """The draw message of one frame: phongref's quantities set as VTK objects (the mapping above)."""
    origin = frame_origin(scene)
    rel = relative_to(scene, origin)
    r, cam, k = scene.render, rel.camera, scene.render.ssaa
    la = np.sum([L.ambient for L in scene.lights], axis=0) if scene.lights else np.zeros(3)
    objects = []
    for m, Vs, F, N in mesh_slots(scene, origin):
        objects.append({"points": Vs, "normals": as_f32(N), "faces": F,
                        "ambient_color": tuple(float(c) for c in np.multiply(m.ambient, la)),
                        "diffuse_color": m.diffuse, "specular_color": m.specular,
                        "specular_power": float(m.shininess), "interpolation": r.shading,
                        "backface_culling": r.cull == "back"})
    lights = []
    for L in rel.lights:
        if L.kind == "point":
            lights.append({"positional": True, "position": L.position, "focal_point": (0.0, 0.0, 0.0)})
        else:
            d = np.asarray(L.direction, dtype=np.float64)
            lights.append({"positional": False, "position": tuple(-d / np.linalg.norm(d)),
                           "focal_point": (0.0, 0.0, 0.0)})
        lights[-1].update(color=L.diffuse, attenuation=L.attenuation_factors or (1.0, 0.0, 0.0))
    return {
        "width": cam.width * k, "height": cam.height * k,
        "camera": {"eye": cam.eye, "target": cam.target, "up": cam.up, "view_angle": cam.fov_y,
                   "parallel": cam.projection == "orthographic", "parallel_scale": cam.ortho_height / 2,
                   "near": cam.near, "far": cam.far},
        "background": tuple(float(np.clip(c, 0, 1)) for c in r.background), "lights": lights, "objects": objects,
    }


class VTKRenderer(PeerRenderer):
    """VTK drawing the scene (each frame builds VTK's pipeline anew in the child process)."""

    draw, label = _DRAW, "vtk (OSMesa)"

    def message(self, scene: Scene) -> dict:
        return payload(scene)


def versions() -> dict:
    """VTK's version, its window class and the OpenGL it draws with."""
    return call(_DRAW, VTKRenderer.label, {"versions": True})
