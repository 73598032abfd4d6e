"""The ``vtk`` peer's child side: VTK's own pipeline (the PyPI wheel) rendering off-screen through Mesa.

Runs in :mod:`phongref.references.peer_worker`. Per frame it builds what a VTK program builds:
a ``vtkPolyData`` per material slot with the mesh's point normals, a ``vtkPolyDataMapper``
(scalars off), a ``vtkActor`` whose ``vtkProperty`` holds the colours and the interpolation,
``vtkLight`` scene lights (no light kit, no automatic headlight), a ``vtkCamera``, an off-screen
``vtkRenderWindow`` (OSMesa: ``VTK_DEFAULT_OPENGL_WINDOW=vtkOSOpenGLRenderWindow``, no display
and no EGL needed; no multisampling, no FXAA), and reads the 8-bit RGBA pixels back. How
phongref's quantities map onto these is :func:`phongref.references.vtk_peer.payload`.

Message: ``width``, ``height``, ``camera`` (``eye``, ``target``, ``up``, ``view_angle``,
``parallel``, ``parallel_scale``, ``near``, ``far``), ``background``, ``lights`` (``positional``,
``position``, ``focal_point``, ``color``, ``attenuation``), ``objects`` (``points``, ``normals``,
``faces``, ``ambient_color``, ``diffuse_color``, ``specular_color``, ``specular_power``,
``interpolation``, ``backface_culling``). Answer: (uint8 [H, W, 3], row 0 at the top; seconds).
"""

from __future__ import annotations

import os
import time

import numpy as np

__all__ = ["draw", "versions"]

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")


def _polydata(points, normals, faces):
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData

    pts = vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(points, dtype=np.float64), deep=True))
    cells = vtkCellArray()
    offsets = np.arange(0, 3 * len(faces) + 1, 3, dtype=np.int64)
    cells.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True),
                  numpy_to_vtkIdTypeArray(np.ascontiguousarray(faces, dtype=np.int64).reshape(-1), deep=True))
    poly = vtkPolyData()
    poly.SetPoints(pts)
    poly.SetPolys(cells)
    n = numpy_to_vtk(np.ascontiguousarray(normals, dtype=np.float32), deep=True)
    n.SetName("Normals")
    poly.GetPointData().SetNormals(n)
    return poly


def draw(m: dict):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkUnsignedCharArray
    from vtkmodules.vtkRenderingCore import (vtkActor, vtkLight, vtkPolyDataMapper, vtkRenderer,
                                             vtkRenderWindow)
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (registers the OpenGL implementations)

    t0 = time.perf_counter()
    W, H = m["width"], m["height"]
    ren = vtkRenderer()
    ren.SetBackground(*m["background"])
    ren.AutomaticLightCreationOff()
    ren.RemoveAllLights()
    ren.SetTwoSidedLighting(True)  # VTK's default
    for L in m["lights"]:
        light = vtkLight()
        light.SetLightTypeToSceneLight()
        light.SetPositional(L["positional"])
        light.SetPosition(*L["position"])
        light.SetFocalPoint(*L["focal_point"])
        light.SetDiffuseColor(*L["color"])
        light.SetSpecularColor(*L["color"])
        light.SetAmbientColor(0.0, 0.0, 0.0)
        light.SetIntensity(1.0)
        light.SetAttenuationValues(*L["attenuation"])
        light.SetConeAngle(180.0)  # no spot
        ren.AddLight(light)
    for o in m["objects"]:
        mapper = vtkPolyDataMapper()
        mapper.SetInputData(_polydata(o["points"], o["normals"], o["faces"]))
        mapper.ScalarVisibilityOff()
        actor = vtkActor()
        actor.SetMapper(mapper)
        p = actor.GetProperty()
        p.SetAmbient(1.0)
        p.SetDiffuse(1.0)
        p.SetSpecular(1.0)
        p.SetAmbientColor(*o["ambient_color"])
        p.SetDiffuseColor(*o["diffuse_color"])
        p.SetSpecularColor(*o["specular_color"])
        p.SetSpecularPower(o["specular_power"])
        {"flat": p.SetInterpolationToFlat, "gouraud": p.SetInterpolationToGouraud,
         "phong": p.SetInterpolationToPhong}[o["interpolation"]]()
        p.SetBackfaceCulling(o["backface_culling"])
        ren.AddActor(actor)
    c = m["camera"]
    cam = ren.GetActiveCamera()
    cam.SetPosition(*c["eye"])
    cam.SetFocalPoint(*c["target"])
    cam.SetViewUp(*c["up"])
    cam.SetViewAngle(c["view_angle"])
    cam.SetParallelProjection(c["parallel"])
    cam.SetParallelScale(c["parallel_scale"])
    cam.SetClippingRange(c["near"], c["far"])
    win = vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetMultiSamples(0)
    win.SetSize(W, H)
    win.AddRenderer(ren)
    ren.SetUseFXAA(False)
    win.Render()
    data = vtkUnsignedCharArray()
    win.GetRGBACharPixelData(0, 0, W - 1, H - 1, 0, data)
    image = vtk_to_numpy(data).reshape(H, W, 4)[::-1, :, :3]  # rows bottom first
    image = np.ascontiguousarray(image)
    win.Finalize()
    return image, time.perf_counter() - t0


def versions(message: dict | None = None) -> dict:
    from vtkmodules.vtkCommonCore import vtkVersion
    from vtkmodules.vtkRenderingCore import vtkRenderer, vtkRenderWindow
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401

    win = vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetSize(4, 4)
    win.AddRenderer(vtkRenderer())
    win.Render()
    caps = {line.split(":", 1)[0].strip(): line.split(":", 1)[1].strip()
            for line in win.ReportCapabilities().splitlines() if ":" in line}
    out = {"VTK": vtkVersion.GetVTKVersion(), "window": type(win).__name__,
           "GL_VERSION": caps.get("OpenGL version string", "?"), "GL_RENDERER": caps.get("OpenGL renderer string", "?")}
    win.Finalize()
    return out
