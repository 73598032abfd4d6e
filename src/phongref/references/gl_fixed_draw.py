"""The ``gl-fixed`` peer's child side: OpenGL's fixed-function pipeline on Mesa OSMesa, no shader.

Runs in :mod:`phongref.references.peer_worker`. A compatibility-profile OSMesa context
(llvmpipe) draws client vertex arrays with ``glLight`` / ``glMaterial`` / ``glLightModel`` /
``glShadeModel`` exactly as a fixed-function program does, and reads back the 8-bit RGBA
framebuffer. What is set and how phongref's quantities map onto it is
:func:`phongref.references.gl_fixed.payload` (docs/references.md, "gl-fixed"): this module
only executes the message.

Message: ``width``, ``height``, ``projection`` and ``modelview`` (4×4 float64, row-major),
``background`` (3), ``cull`` ("back"/"none"), ``smooth`` (GL_SMOOTH or GL_FLAT),
``provoking`` ("first"/"last"; None: GL's default left alone), ``local_viewer``, ``two_side``, ``lights`` (dicts: ``position``
(4, in world space: set under the modelview, as GL users do), ``ambient``, ``diffuse``,
``specular``, ``attenuation`` (kc, kl, kq)) and ``objects`` (dicts: ``positions`` [n, 3]
float32, ``normals`` [n, 3] float32, ``faces`` [m, 3] uint32, ``ambient``, ``diffuse``,
``specular``, ``shininess``). Answer: (uint8 [H, W, 3] image, row 0 at the top; seconds).
"""

from __future__ import annotations

import os
import time

import numpy as np

__all__ = ["draw", "versions", "close"]

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

_state: dict = {"ctx": None}


def _context():
    from OpenGL import GL, osmesa

    if _state["ctx"] is None:
        attrs = [osmesa.OSMESA_FORMAT, osmesa.OSMESA_RGBA, osmesa.OSMESA_DEPTH_BITS, 24,
                 osmesa.OSMESA_PROFILE, osmesa.OSMESA_COMPAT_PROFILE, 0]
        ctx = osmesa.OSMesaCreateContextAttribs(attrs, None)
        if not ctx:
            raise RuntimeError("OSMesa could not create a compatibility-profile context")
        _state["ctx"] = ctx
    return _state["ctx"], GL, osmesa


def _bind(width: int, height: int):
    ctx, GL, osmesa = _context()
    if _state.get("size") != (width, height):
        _state["buffer"] = np.zeros((height, width, 4), dtype=np.uint8)
        _state["size"] = (width, height)
    if not osmesa.OSMesaMakeCurrent(ctx, _state["buffer"], GL.GL_UNSIGNED_BYTE, width, height):
        raise RuntimeError("OSMesaMakeCurrent failed")
    return GL


def _v4(v, w=1.0):
    return (float(v[0]), float(v[1]), float(v[2]), float(w))


def draw(m: dict):
    W, H = m["width"], m["height"]
    GL = _bind(W, H)
    t0 = time.perf_counter()
    GL.glViewport(0, 0, W, H)
    GL.glDisable(GL.GL_DITHER)
    GL.glClearColor(*_v4(m["background"]))
    GL.glClearDepth(1.0)
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    GL.glEnable(GL.GL_DEPTH_TEST)
    GL.glDepthFunc(GL.GL_LESS)
    if m["cull"] == "back":
        GL.glEnable(GL.GL_CULL_FACE)
        GL.glCullFace(GL.GL_BACK)
        GL.glFrontFace(GL.GL_CCW)
    else:
        GL.glDisable(GL.GL_CULL_FACE)
    GL.glShadeModel(GL.GL_SMOOTH if m["smooth"] else GL.GL_FLAT)
    if m["provoking"] is not None:  # None: GL's own default (docs/established-renderers.md measures it)
        GL.glProvokingVertex(GL.GL_FIRST_VERTEX_CONVENTION if m["provoking"] == "first"
                             else GL.GL_LAST_VERTEX_CONVENTION)
    GL.glMatrixMode(GL.GL_PROJECTION)
    GL.glLoadMatrixd(np.ascontiguousarray(m["projection"].T))  # GL is column-major
    GL.glMatrixMode(GL.GL_MODELVIEW)
    GL.glLoadMatrixd(np.ascontiguousarray(m["modelview"].T))
    GL.glEnable(GL.GL_LIGHTING)
    GL.glEnable(GL.GL_NORMALIZE)
    GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, (0.0, 0.0, 0.0, 1.0))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, GL.GL_TRUE if m["local_viewer"] else GL.GL_FALSE)
    GL.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, GL.GL_TRUE if m["two_side"] else GL.GL_FALSE)
    GL.glLightModeli(GL.GL_LIGHT_MODEL_COLOR_CONTROL, GL.GL_SINGLE_COLOR)
    for i in range(GL.glGetIntegerv(GL.GL_MAX_LIGHTS)):
        GL.glDisable(GL.GL_LIGHT0 + i)
    for i, L in enumerate(m["lights"]):
        n = GL.GL_LIGHT0 + i
        GL.glEnable(n)
        GL.glLightfv(n, GL.GL_POSITION, tuple(float(c) for c in L["position"]))  # under the modelview
        GL.glLightfv(n, GL.GL_AMBIENT, _v4(L["ambient"]))
        GL.glLightfv(n, GL.GL_DIFFUSE, _v4(L["diffuse"]))
        GL.glLightfv(n, GL.GL_SPECULAR, _v4(L["specular"]))
        kc, kl, kq = L["attenuation"]
        GL.glLightf(n, GL.GL_CONSTANT_ATTENUATION, float(kc))
        GL.glLightf(n, GL.GL_LINEAR_ATTENUATION, float(kl))
        GL.glLightf(n, GL.GL_QUADRATIC_ATTENUATION, float(kq))
        GL.glLightf(n, GL.GL_SPOT_CUTOFF, 180.0)
    GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
    GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
    for o in m["objects"]:
        face = GL.GL_FRONT_AND_BACK  # two-sided lighting's back material is the front one
        GL.glMaterialfv(face, GL.GL_AMBIENT, _v4(o["ambient"]))
        GL.glMaterialfv(face, GL.GL_DIFFUSE, _v4(o["diffuse"]))
        GL.glMaterialfv(face, GL.GL_SPECULAR, _v4(o["specular"]))
        GL.glMaterialfv(face, GL.GL_EMISSION, (0.0, 0.0, 0.0, 1.0))
        GL.glMaterialf(face, GL.GL_SHININESS, float(o["shininess"]))
        positions = np.ascontiguousarray(o["positions"], dtype=np.float32)
        normals = np.ascontiguousarray(o["normals"], dtype=np.float32)
        faces = np.ascontiguousarray(o["faces"], dtype=np.uint32)
        GL.glVertexPointer(3, GL.GL_FLOAT, 0, positions)
        GL.glNormalPointer(GL.GL_FLOAT, 0, normals)
        GL.glDrawElements(GL.GL_TRIANGLES, faces.size, GL.GL_UNSIGNED_INT, faces)
    GL.glDisableClientState(GL.GL_VERTEX_ARRAY)
    GL.glDisableClientState(GL.GL_NORMAL_ARRAY)
    GL.glFinish()
    GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
    data = GL.glReadPixels(0, 0, W, H, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
    image = np.frombuffer(data, dtype=np.uint8).reshape(H, W, 3)[::-1]  # rows bottom first in GL
    err = GL.glGetError()
    if err != GL.GL_NO_ERROR:
        raise RuntimeError(f"OpenGL error 0x{err:x}")
    return np.ascontiguousarray(image), time.perf_counter() - t0


def versions(message: dict | None = None) -> dict:
    _bind(1, 1)
    from OpenGL import GL

    def s(name):
        v = GL.glGetString(name)
        return v.decode() if isinstance(v, bytes) else str(v)

    import OpenGL

    return {"GL_VERSION": s(GL.GL_VERSION), "GL_RENDERER": s(GL.GL_RENDERER), "PyOpenGL": OpenGL.__version__}


def close() -> None:
    if _state["ctx"] is not None:
        from OpenGL import osmesa

        osmesa.OSMesaDestroyContext(_state["ctx"])
        _state["ctx"] = None
