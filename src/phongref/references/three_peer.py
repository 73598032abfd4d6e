"""The ``three`` peer: three.js (npm, pinned in ``peers/package.json``) in headless Chromium.

A phongref scene drawn the way a three.js program draws it (the page is
``three_page/render.mjs``, driven by :mod:`phongref.references.three_draw` in a child process):
``MeshPhongMaterial`` (``MeshLambertMaterial`` where Rs = 0), ``PointLight`` /
``DirectionalLight`` / ``AmbientLight``, a ``PerspectiveCamera`` or ``OrthographicCamera``,
rendered into a float ``WebGLRenderTarget`` and read back as linear floats.

The mapping (the one place; docs/references.md, "three"):

* colours as linear values (``Color.setRGB(…, LinearSRGBColorSpace)``): the material's ``color``
  Rd and ``specular`` Rs, ``shininess`` α; a light's colour Ld (a three.js light has one colour
  for both terms: Ls must equal Ld);
* every intensity ·π: three's lights are physical (``BRDF_Lambert`` = Rd/π), so intensity π gives
  Rd·Ld·n·l; a point light's ``distance`` 0 and ``decay`` 0 (no falloff), 2 for
  ``falloff = "inverse_square"`` (three caps it at 1/0.01), or 1 for ``attenuation = [0, 1, 0]``;
  a directional light at −d/|d| shining on the origin;
* the ambient: one ``AmbientLight`` of colour k·ΣLa, intensity π — three.js lights the ambient with
  the diffuse colour (Rd/π), so Ra = k·Rd with one k per channel for every material;
* ``render.cull = "back"`` → ``side: FrontSide``, ``"none"`` → ``DoubleSide``; flat →
  ``flatShading: true``; the camera's eye, up, target, vertical fov (or ortho height), near, far;
  positions relative to the frame's origin.

Its conventions (three.js 0.187's shader chunks; measured in docs/established-renderers.md),
declared in its registry row (those that depend on another option checked by
:func:`check_limits`): per-fragment lighting only (no Gouraud), Blinn's half
vector with the highlight ·n·l (``render.specular_nl``), Schlick's Fresnel with F0 = Rs
(``render.fresnel``; three evaluates Epic's exp2 form of it), the BRDF normalization (α + 2)/8
(``render.specular_normalization = "brdf"``), the viewer at the eye for a perspective camera and
at infinity for an orthographic one (``render.viewer = "auto"``), back faces lit with −n, flat
shading with a per-fragment face normal, linear and unclamped floats (``render.clamp = false``).
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np

from ..errors import SceneError
from ..geometry import frame_origin, object_materials, relative_to, scene_materials
from ..environment import importable, peers_dir, three_dir  # three_dir re-exported: the package the peer runs
from ..scene import Scene
from .peers import PeerRenderer, call, mesh_slots, missing_runtime, require, require_per_fragment

__all__ = ["ThreeRenderer", "check_limits", "runtime", "payload", "NAME", "versions", "three_dir", "PACKAGE_JSON"]

NAME = "three"
_DRAW = "phongref.references.three_draw"
#: The npm package that pins three.js (its one owner); ``bash scripts/setup_peers.sh`` installs it.
PACKAGE_JSON = peers_dir() / "package.json"
#: three.js's point-light decay per phongref attenuation (kc, kl, kq): 1/d^decay.
_DECAY = {None: 0.0, (0.0, 0.0, 1.0): 2.0, (0.0, 1.0, 0.0): 1.0}


def runtime() -> tuple[str, str]:
    """What the peer runs on: (three.js's folder, Chromium's path); a :class:`SceneError` naming what is
    not installed (three.js at its pin, Playwright, Chromium)."""
    fix = "bash scripts/setup_peers.sh installs it"
    folder = three_dir()
    if not (folder / "build" / "three.module.js").is_file():
        raise missing_runtime(NAME, f"three.js (npm) at {folder}", fix)
    if PACKAGE_JSON.is_file():
        pinned = json.loads(PACKAGE_JSON.read_text())["dependencies"]["three"]
        have = json.loads((folder / "package.json").read_text()).get("version")
        if have != pinned:
            raise SceneError("backend", NAME, f"three.js {have} is installed, peers/package.json pins {pinned} ({fix})")
    if not importable("playwright"):
        raise missing_runtime(NAME, "Playwright (Python)", "pip install 'phongref[test]'")
    chromium = shutil.which("chromium")
    if chromium is None:
        raise missing_runtime(NAME, "Chromium", "Debian: apt-get install chromium")
    return str(folder), chromium


def _ambient_ratio(scene: Scene):
    """k with Ra = k·Rd per channel for every material (three lights the ambient with Rd), or None
    where the scene has no ambient term; a SceneError naming the material otherwise."""
    la = np.sum([L.ambient for L in scene.lights], axis=0) if scene.lights else np.zeros(3)
    if not np.any(la):
        return None
    k = [None, None, None]
    for i, o in enumerate(scene.objects):
        for m in object_materials(o, scene.base_dir, f"objects[{i}]")[0]:
            for c in range(3):
                if la[c] == 0 or m.ambient[c] == 0 and m.diffuse[c] == 0:
                    continue
                ratio = m.ambient[c] / m.diffuse[c] if m.diffuse[c] > 0 else math.inf
                if k[c] is None:
                    k[c] = ratio
                if not math.isfinite(ratio) or not math.isclose(ratio, k[c], rel_tol=1e-9):
                    raise SceneError(f"objects[{i}].material.ambient", m.ambient,
                                     f"backend {NAME!r}: three.js lights the ambient with the diffuse colour "
                                     f"(AmbientLight · Rd/π), so Ra must be k·Rd with one k per channel for "
                                     f"every material (Rd = {m.diffuse})")
    return tuple(0.0 if v is None else v for v in k)


def check_limits(scene: Scene) -> None:
    """three.js's conventions that depend on other options (the registry row declares the rest):
    the viewer, back faces, flat shading per fragment, the decay; one light colour, the ambient's
    diffuse colour; the runtime."""
    r = scene.render
    p = NAME
    if scene.local_viewer != (scene.camera.projection == "perspective"):
        require(p, "render.viewer", r.viewer, ("auto",), "three's view direction is (0, 0, 1) for an "
                "orthographic camera, the eye's for a perspective one")
    require_per_fragment(p, scene, "DoubleSide lights a back face with -n",
                         "flatShading: normal from dFdx/dFdy per fragment")
    specular = any(any(m.specular) for m in scene_materials(scene))
    for i, L in enumerate(scene.lights):
        att = L.attenuation_factors
        if att not in _DECAY:
            raise SceneError(f"lights[{i}].attenuation", att, f"backend {p!r}: a PointLight falls off as 1/d^decay "
                             "only: [0, 0, 1] (decay 2) or [0, 1, 0] (decay 1), or none")
        if specular and any(L.diffuse) and tuple(L.specular) != tuple(L.diffuse):
            raise SceneError(f"lights[{i}].specular", L.specular, f"backend {p!r}: a three.js light has one colour; "
                             f"Ls must equal Ld = {L.diffuse}")
    for i, o in enumerate(scene.objects):
        require(p, f"objects[{i}].flat_per", o.flat_per, ("triangle",), "three draws the triangles")
    _ambient_ratio(scene)
    runtime()


def payload(scene: Scene) -> dict:
    """The page's scene description of one frame (the mapping above)."""
    origin = frame_origin(scene)
    rel = relative_to(scene, origin)
    r, cam, k = scene.render, rel.camera, scene.render.ssaa
    objects = []
    for m, Vs, F, N in mesh_slots(scene, origin):
        objects.append({"positions": Vs.astype(np.float32).reshape(-1).tolist(),
                        "normals": N.astype(np.float32).reshape(-1).tolist(),
                        "faces": F.astype(np.uint32).reshape(-1).tolist(),
                        "color": list(m.diffuse), "specular": list(m.specular), "shininess": float(m.shininess),
                        "lambert": not any(m.specular), "flat": r.shading == "flat",
                        "double_sided": r.cull == "none"})
    lights = []
    ratio = _ambient_ratio(scene)
    if ratio is not None:
        la = np.sum([L.ambient for L in scene.lights], axis=0)
        lights.append({"type": "ambient", "color": list(np.multiply(ratio, la)), "intensity": math.pi})
    for L in rel.lights:
        if L.kind == "point":
            lights.append({"type": "point", "position": list(L.position), "color": list(L.diffuse),
                           "intensity": math.pi, "decay": _DECAY[L.attenuation_factors]})
        else:
            d = np.asarray(L.direction, dtype=np.float64)
            lights.append({"type": "directional", "position": list(-d / np.linalg.norm(d)),
                           "color": list(L.diffuse), "intensity": math.pi})
    return {
        "width": cam.width * k, "height": cam.height * k, "background": list(r.background),
        "camera": {"orthographic": cam.projection == "orthographic", "fov_y": cam.fov_y,
                   "ortho_height": cam.ortho_height, "eye": list(cam.eye), "target": list(cam.target),
                   "up": list(cam.up), "near": cam.near, "far": cam.far},
        "objects": objects, "lights": lights,
    }


class ThreeRenderer(PeerRenderer):
    """three.js drawing the scene in Chromium (browser and page kept by the child process)."""

    draw, label = _DRAW, "three (Chromium)"
    timeout = 180.0  # its own, longer than peers.TIMEOUT (the other peers')

    def message(self, scene: Scene) -> dict:
        folder, chromium = runtime()
        return {"scene": payload(scene), "three_dir": folder, "chromium": chromium}

    def pixels(self, image) -> np.ndarray:
        return np.asarray(image, dtype=np.float32)  # the page's float read-back


def versions() -> dict:
    """three.js's revision, Chromium's version and the WebGL renderer the page draws with."""
    folder, chromium = runtime()
    return call(_DRAW, ThreeRenderer.label, {"versions": True, "three_dir": folder, "chromium": chromium})
