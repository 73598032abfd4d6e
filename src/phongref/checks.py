"""Scene warnings: suspicious but renderable input, as :class:`~phongref.SceneWarning`.

:func:`scene_warnings` lists them (pure); :func:`warn_scene` issues each with
:func:`warnings.warn`. :func:`~phongref.scene.load_scene` and
:func:`~phongref.scene.scene_from_dict` warn when they build a scene; a scene built in
Python warns at its first render (a scene already checked is not checked again). What is
warned about: no lights; a mesh file's notes (missing MTL, texture maps, other ``illum``
values, corners without normals, faces with fewer than three corners); a material table
that hides the file's materials; ``normals = "file"`` on a mesh that stores none (angle
weights are used); inconsistent or inside-out winding of a mesh kept as it is
(``orient = "keep"``).
"""

from __future__ import annotations

import warnings
import weakref

from .errors import SceneWarning

__all__ = ["scene_warnings", "warn_scene"]

_CHECKED: "weakref.WeakValueDictionary[int, object]" = weakref.WeakValueDictionary()


def scene_warnings(scene) -> list[str]:
    """The warnings ``scene`` deserves, one line each (loads its meshes, through the mesh cache)."""
    from .geometry import object_mesh
    from .meshes import resolve_materials, winding

    out = []
    if not scene.lights:
        out.append("the scene has no lights: every object renders black (only the background shows)")
    for i, obj in enumerate(scene.objects):
        where = f"objects[{i}]"
        mesh = object_mesh(obj, scene.base_dir, where)
        out += [text for topic, text in mesh.notes if topic == "mesh"]
        out += resolve_materials(mesh, obj.material, where)[2]
        if obj.normals in ("auto", "file"):
            out += [text for topic, text in mesh.notes if topic == "normals"]
        if obj.normals == "file" and mesh.normals is None and not any(t == "normals" for t, _ in mesh.notes):
            out.append(f"{where}.normals = 'file': the mesh {mesh.name!r} stores no vertex normals; "
                       "angle-weighted averages are used (normals = 'auto' says so without a warning)")
        if obj.orient == "keep":
            w = winding(mesh)
            if w.disagree:
                out.append(f"{where}: {w.disagree} of {len(mesh.faces)} faces of the mesh {mesh.name!r} disagree "
                           "with the majority orientation (orient = 'outward' repairs it)")
            elif w.inside_out:
                out.append(f"{where}: the closed mesh {mesh.name!r} is inside out (signed volume {w.volume:.4g}); "
                           "orient = 'outward' repairs it")
    return out


def warn_scene(scene) -> None:
    """Issue :func:`scene_warnings` as :class:`~phongref.SceneWarning`, once per scene object."""
    if _CHECKED.get(id(scene)) is scene:
        return
    for text in scene_warnings(scene):
        warnings.warn(text, SceneWarning, stacklevel=3)
    _CHECKED[id(scene)] = scene
