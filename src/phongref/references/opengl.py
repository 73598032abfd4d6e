"""The OpenGL reference: pyrender on Mesa OSMesa (llvmpipe) running phongref's GLSL.

Same scene, camera, pixel-centre sampling and linear colours as the rasterizer.
OSMesa has one sample per pixel, so SSAA renders k× larger and box-filters with
the same filter. OpenGL writes 8-bit colour, so every sample is clamped to
[0, 1] and quantized (``render.clamp = false`` cannot be honoured here).

Rendering happens in a worker process that keeps its renderer across frames: a
driver crash or hang becomes a :class:`~phongref.errors.BackendError` for that
case, and the next call starts a fresh worker.
"""

from __future__ import annotations

import atexit
import pickle
import select
import subprocess
import sys
import tempfile
from dataclasses import replace

import numpy as np

from ..camera import projection_matrix, view_direction, view_matrix
from ..errors import BackendError, SceneError
from ..geometry import assemble, requirements
from ..normals import face_normals
from ..scene import Light, Material, Scene
from . import box_filter, split_objects

__all__ = ["OpenGLRenderer", "render_opengl", "seed_equivalent", "MAX_LIGHTS", "close"]

MAX_LIGHTS = 8  # model.glsl


class _Worker:
    """``python -m phongref.references._gl_worker`` with pickles over its stdin/stdout."""

    #: The worker's command line (tests point it at a crashing or hanging stand-in).
    COMMAND = ("-m", "phongref.references._gl_worker")

    def __init__(self):
        from ._gl_worker import _Pipe

        self.log = tempfile.TemporaryFile()  # a file, not a pipe: a chatty driver cannot block the worker
        self.proc = subprocess.Popen([sys.executable, *self.COMMAND],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log)
        self.pipe = _Pipe(self.proc.stdout, self.proc.stdin)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def render(self, payload: dict, timeout: float) -> np.ndarray:
        try:
            self.pipe.send(payload)
            ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
            if not ready:
                raise BackendError(f"pyrender worker timed out after {timeout:g} s")
            status, value = self.pipe.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError, pickle.UnpicklingError):
            self.proc.kill()
            self.log.seek(0)
            err = self.log.read().decode(errors="replace").strip().splitlines()
            last = err[-1] if err else "no message"
            raise BackendError(f"pyrender worker died (exit code {self.proc.wait()}): {last}") from None
        if status != "ok":
            raise BackendError(f"pyrender: {value}")
        return value  # (uint8 image, seconds the worker spent rendering and reading back)

    def stop(self):
        if self.alive():
            try:
                self.pipe.send(None)
                self.proc.wait(2)
            except (OSError, ValueError, subprocess.TimeoutExpired):
                self.proc.kill()
        self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout, self.log):
            try:
                f.close()
            except OSError:
                pass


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
    return u


def _payload(scene: Scene, seed: bool) -> dict:
    r, cam, k = scene.render, scene.camera, scene.render.ssaa
    needs = requirements(scene)
    if r.shading != "flat":  # the GL shaders always take a normal attribute
        needs = replace(needs, vertex_normals=True)
    geo = assemble(scene, needs)
    objects = []
    for i, (V, F, N) in enumerate(split_objects(geo)):
        if r.shading == "flat":
            # one vertex per corner carrying the face normal and the centroid (in `tangents`)
            fn = face_normals(V, F)
            centroid = V[F].mean(axis=1)
            obj = {"positions": _f32(V[F].reshape(-1, 3)), "normals": _f32(np.repeat(fn, 3, axis=0)),
                   "tangents": _f32(np.repeat(np.c_[centroid, np.ones(len(F))], 3, axis=0)),
                   "faces": np.arange(3 * len(F), dtype=np.uint32).reshape(-1, 3)}
        else:
            obj = {"positions": _f32(V), "normals": _f32(N), "faces": F.astype(np.uint32)}
        obj["material"] = _material_uniforms(geo.materials[i])
        if seed:
            m, L = scene.objects[i].material, scene.lights[0]
            obj["material"].update(seed_cr=_f32([*m.diffuse, 1.0]), seed_cl=_f32([*L.diffuse, 1.0]),
                                   seed_light_position=_f32(L.position))
        objects.append(obj)
    defines = {"INTERP": "noperspective" if r.interpolation == "affine" else "smooth"}
    for flag, on in (("BLINN", r.specular == "blinn"), ("ORTHO", cam.projection == "orthographic"),
                     ("GUARD", r.highlight_guard), ("NO_RENORMALIZE", not r.renormalize)):
        if on:
            defines[flag] = 1
    uniforms = _light_uniforms(scene.lights)
    uniforms["view_to_viewer"] = _f32(-view_direction(cam))
    return {
        "width": cam.width * k, "height": cam.height * k,
        "projection": projection_matrix(cam), "camera_pose": np.linalg.inv(view_matrix(cam)),
        "background": np.clip(_f32(r.background), 0, 1), "cull": r.cull,
        "shader": ("seed_" if seed else "") + r.shading, "defines": defines, "uniforms": uniforms,
        "objects": objects,
    }


class OpenGLRenderer:
    """The OpenGL reference prepared for one scene: the worker keeps its meshes between frames.

    ``render()`` returns the image; ``last_seconds`` is the worker's own time for that
    frame (draw and ``glReadPixels``), without the pipe transfer.
    """

    _count = 0

    def __init__(self, scene: Scene, *, seed: bool = False, timeout: float = 120.0):
        if seed:
            _check_seed(scene)
        OpenGLRenderer._count += 1
        self.scene, self.timeout = scene, timeout
        self.key = f"{id(self)}-{OpenGLRenderer._count}"
        self.payload = {**_payload(scene, seed), "key": self.key}
        self.sent = False
        self.last_seconds = None

    def render(self) -> np.ndarray:
        global _worker
        if _worker is None or not _worker.alive():
            _worker, self.sent = _Worker(), False
        message = {"repeat": True, "key": self.key} if self.sent else self.payload
        try:
            image, self.last_seconds = _worker.render(message, self.timeout)
        except BackendError:
            close()
            raise
        self.sent = True
        return box_filter(image.astype(np.float32) / 255.0, self.scene.render.ssaa)


def render_opengl(scene: Scene, *, seed: bool = False, timeout: float = 120.0) -> np.ndarray:
    """Render ``scene`` with pyrender/OSMesa and phongref's GLSL (or the seed's own shaders).

    Parameters
    ----------
    seed : bool
        Use the seed's two shaders (Gouraud vertex shader, Phong pixel shader:
        one point light, p = 16, ca = 0.2, Blinn half vector, no n·l guard);
        compare with :func:`seed_equivalent` rendered by phongref.

    Returns
    -------
    ndarray, [height, width, 3] float32 in [0, 1] (8-bit values / 255, box-filtered).
    """
    return OpenGLRenderer(scene, seed=seed, timeout=timeout).render()


def _check_seed(scene: Scene) -> None:
    if scene.render.shading not in ("gouraud", "phong"):
        raise SceneError("render.shading", scene.render.shading,
                         "the seed's shaders are a Gouraud vertex shader and a Phong pixel shader")
    if len(scene.lights) != 1 or scene.lights[0].kind != "point":
        raise SceneError("lights", f"{len(scene.lights)} lights", "the seed's shaders use one point light")
    if scene.camera.projection != "perspective":
        raise SceneError("camera.projection", scene.camera.projection, "the seed's shaders assume a perspective eye")


def seed_equivalent(scene: Scene) -> Scene:
    """phongref's setting equal to the seed's shaders on ``scene``.

    The seed computes ``cr·(ca + cl·max(0, n·l)) + cl·(h·n)^16`` (when h·n > 0) with
    ca = 0.2: that is Ra = Rd = cr, La = 0.2, Ld = Ls = cl, Rs = 1, α = 16, Blinn,
    no n·l guard on the highlight, and (pixel shader) no renormalization.
    """
    _check_seed(scene)
    L = scene.lights[0]
    light = Light(kind="point", position=L.position, ambient=(0.2, 0.2, 0.2), diffuse=L.diffuse, specular=L.diffuse)
    objects = tuple(
        replace(o, material=Material(ambient=o.material.diffuse, diffuse=o.material.diffuse,
                                     specular=(1.0, 1.0, 1.0), shininess=16.0))
        for o in scene.objects
    )
    render = replace(scene.render, specular="blinn", highlight_guard=False,
                     renormalize=scene.render.shading != "phong")
    return replace(scene, lights=(light,), objects=objects, render=render)
