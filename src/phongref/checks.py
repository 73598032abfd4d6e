"""Scene warnings: suspicious but renderable input, as :class:`~phongref.SceneWarning`.

:func:`scene_warnings` lists them (pure); :func:`warn_scene` issues each with
:func:`warnings.warn`. :func:`~phongref.loader.load_scene` and
:func:`~phongref.loader.scene_from_dict` warn when they build a scene; a scene built in
Python warns at its first render (a scene already checked is not checked again). What is
warned about: no lights; a mesh file's notes (missing MTL, texture maps, other ``illum``
values, corners without normals, faces with fewer than three corners); a material table
that hides the file's materials; ``normals = "file"`` on a mesh that stores none (angle
weights are used); inconsistent or inside-out winding of a mesh kept as it is
(``orient = "keep"``); ``render.two_sided = true`` with ``cull = "back"`` (no back face is
drawn, so it has no effect); a light's ``attenuate_ambient = true`` without an attenuation
(``attenuation`` or ``falloff``) to scale by (no effect).
"""

from __future__ import annotations

import warnings

from .errors import SceneWarning
from .modes import MODES
from .meshes import repeated_faces, resolve_materials, sharp_edges, winding, zero_area_faces
from .sources import mesh_key, object_mesh

__all__ = ["scene_warnings", "warn_scene"]

#: What the warnings of scenes already checked depended on (see :func:`_signature`).
_CHECKED: set = set()


def _material_kind(material) -> str:
    return "table" if material not in (None, "file") else str(material)


def scene_warnings(scene, *, tables: bool = False) -> list[str]:
    """The warnings ``scene`` deserves, one line each (loads its meshes, through the mesh cache).

    ``tables``: the scene came from a file or dictionary, whose ``[objects.material]``
    tables hide the mesh file's materials (a Material passed in Python is taken as meant).
    """
    out = []
    if not scene.lights:
        out.append("the scene has no lights: every object renders black (only the background shows)")
    if scene.render.two_sided and scene.render.cull == "back":
        out.append("render.two_sided = true has no effect with render.cull = 'back': back faces are culled, "
                   "so none is lit from its other side (cull = 'none' draws them)")
    for i in _idle_ambient_attenuation(scene):
        out.append(f"lights[{i}].attenuate_ambient = true has no effect: the light has no attenuation "
                   f"(give lights[{i}].attenuation or falloff)")
    for i, obj in enumerate(scene.objects):
        where = f"objects[{i}]"
        mesh = object_mesh(obj, scene.base_dir, where)
        out += [text for topic, text in mesh.notes if topic == "mesh"]
        if tables or _material_kind(obj.material) != "table":
            out += resolve_materials(mesh, obj.material, where)[2]
        if obj.normals in ("auto", "file"):
            out += [text for topic, text in mesh.notes if topic == "normals"]
        if (obj.normals == "auto" and obj.crease_deg is None and obj.weld and mesh.normals is None
                and MODES[scene.render.shading].vertex_normals and sharp_edges(mesh)):  # flat shading: face normals
            out.append(f"{where}.normals = 'auto' averages the normals of the mesh {mesh.name!r} where its faces meet "
                       "at an edge (a rounded look); normals = 'analytic' gives its exact normals, 'face' flat faces")
        if obj.normals == "file" and mesh.normals is None and not any(t == "normals" for t, _ in mesh.notes):
            out.append(f"{where}.normals = 'file': the mesh {mesh.name!r} stores no vertex normals; "
                       "angle-weighted averages are used (normals = 'auto' says so without a warning)")
        if not isinstance(obj.mesh, dict):  # generators make neither
            flat = zero_area_faces(mesh)
            if flat:
                out.append(f"{where}: {flat} of {len(mesh.faces)} faces of the mesh {mesh.name!r} "
                           f"{'have' if flat != 1 else 'has'} zero area (collinear or repeated corners): "
                           f"{'they draw' if flat != 1 else 'it draws'} nothing")
        if obj.orient == "keep" and not isinstance(obj.mesh, dict):  # generators wind CCW outward by construction
            w = winding(mesh)  # measured once per mesh, cached with it
            repeated = repeated_faces(mesh) if w.disagree else 0
            if repeated:  # copies share every edge: no orientation agrees, and welded normals cancel
                out.append(f"{where}: {repeated} of {len(mesh.faces)} faces of the mesh {mesh.name!r} "
                           f"{'repeat' if repeated != 1 else 'repeats'} another face's corners (a duplicated face: "
                           "remove it; orient = 'outward' cannot repair it)")
            elif w.disagree:
                out.append(f"{where}: {w.disagree} of {len(mesh.faces)} faces of the mesh {mesh.name!r} disagree "
                           "with the majority orientation (orient = 'outward' repairs it)")
            elif w.inside_out:
                out.append(f"{where}: the closed mesh {mesh.name!r} is inside out (signed volume {w.volume:.4g}); "
                           "orient = 'outward' repairs it")
    return out


def _idle_ambient_attenuation(scene) -> list[int]:
    """The lights that ask for their ambient term attenuated but have no attenuation."""
    return [i for i, L in enumerate(scene.lights) if L.attenuate_ambient and L.attenuation_factors is None]


def _signature(scene) -> tuple:
    """What :func:`scene_warnings` reads: per object its mesh and options, whether there are lights,
    whether two-sided lighting meets culling and which lights attenuate an ambient term by nothing."""
    return (bool(scene.lights), scene.render.two_sided and scene.render.cull == "back",
            tuple(_idle_ambient_attenuation(scene)), tuple(
        (mesh_key(o, scene.base_dir, f"objects[{i}]"), o.normals, o.orient, _material_kind(o.material))
        for i, o in enumerate(scene.objects)))


def warn_scene(scene, *, loaded: bool = False) -> None:
    """Issue :func:`scene_warnings` as :class:`~phongref.SceneWarning`.

    ``loaded``: the scene was just read (:func:`~phongref.loader.scene_from_dict`): warn,
    material tables included. Otherwise (a render) a scene whose meshes and options were
    already checked — loaded, or rendered before, or a frame's change of camera, lights or
    materials — is not checked again.
    """
    key = _signature(scene)
    if key in _CHECKED and not loaded:
        return
    for text in scene_warnings(scene, tables=loaded):
        warnings.warn(text, SceneWarning, stacklevel=3)
    if len(_CHECKED) > 256:  # bounded: keys of meshes built in Python hold those meshes
        _CHECKED.clear()
    _CHECKED.add(key)
