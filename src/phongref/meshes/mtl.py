"""Materials of mesh files: :func:`read_mtl` (a Wavefront MTL library as Phong materials) and
:func:`resolve_materials` (which materials one scene object shades with: its table's, or its
file's)."""

from __future__ import annotations

from pathlib import Path

from .mesh import Mesh

__all__ = ["read_mtl", "resolve_materials"]


#: MTL statements that name texture maps (read, not used).
_MTL_MAPS = ("map_", "bump", "disp", "decal", "refl")


def read_mtl(path: Path, where: str = "mesh") -> tuple[dict, list]:
    """Phong materials from a Wavefront MTL file.

    ``Ka → ambient``, ``Kd → diffuse``, ``Ks → specular``, ``Ns → shininess``, read as
    full-precision floats (``K? r`` alone means grey). ``illum 0`` and ``1`` have no specular
    term (``specular = 0``), ``2`` (and a missing ``illum``) is Phong; other ``illum`` values
    and texture maps are noted and rendered as ``illum 2`` without the maps. A colour a
    material does not state takes :class:`~phongref.scene.Material`'s default.

    Returns
    -------
    materials : dict
        name -> :class:`~phongref.scene.Material`, in the file's order.
    notes : list of str
        One per thing read but not rendered as the file says.
    """
    from ..scene import Material

    raw: dict = {}
    notes: list = []
    current = None
    for lineno, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        parts = line.split("#", 1)[0].split()
        if not parts:
            continue
        tag = parts[0]
        if tag == "newmtl":
            current = " ".join(parts[1:])
            raw[current] = {}
        elif current is None:
            continue
        elif tag in ("Ka", "Kd", "Ks"):
            try:
                rgb = [float(x) for x in parts[1:4]]
            except ValueError:
                notes.append(f"{path.name}: material {current!r} line {lineno}: {tag} {' '.join(parts[1:])!r} "
                             "is not an RGB colour; the default is used")
                continue
            if len(rgb) == 1:
                rgb = rgb * 3
            if len(rgb) != 3:
                notes.append(f"{path.name}: material {current!r} line {lineno}: {tag} needs 1 or 3 numbers; "
                             "the default is used")
                continue
            raw[current][tag] = tuple(rgb)
        elif tag == "Ns" and len(parts) > 1:
            raw[current]["Ns"] = float(parts[1])
        elif tag == "illum" and len(parts) > 1:
            raw[current]["illum"] = int(float(parts[1]))
        elif tag.startswith(_MTL_MAPS):
            raw[current].setdefault("maps", []).append(tag)
    materials = {}
    for name, r in raw.items():
        illum = r.get("illum", 2)
        if illum not in (0, 1, 2):
            notes.append(f"{path.name}: material {name!r} has illum {illum}; rendered as illum 2 (Phong)")
        if r.get("maps"):
            notes.append(f"{path.name}: material {name!r} has texture maps ({', '.join(r['maps'])}); "
                         "they are not used, its constant colours are")
        kwargs = {key: r[tag] for key, tag in (("ambient", "Ka"), ("diffuse", "Kd"), ("specular", "Ks"),
                                                ("shininess", "Ns")) if tag in r}
        if illum in (0, 1):
            kwargs["specular"] = (0.0, 0.0, 0.0)
        materials[name] = Material(**kwargs, where=f"{where} ({path.name}: {name})")
    return materials, notes



def resolve_materials(mesh: Mesh, material, where: str = "object"):
    """The materials one object shades with.

    ``material`` is the object's field: a :class:`~phongref.scene.Material` (wins over the
    file's, noted when the file has some), ``"file"`` or None (the file's materials where
    it has any, else the default ``Material()``; a ``"file"`` without any is noted).

    Returns
    -------
    materials : tuple of Material
    face_material : ndarray, [m] int64 or None
        Index into ``materials`` per face; None: every face uses ``materials[0]``.
    notes : list of str
    """
    from ..scene import Material

    mtl_notes = [text for topic, text in mesh.notes if topic == "material"]
    if isinstance(material, Material):
        notes = [f"{where}.material: the table is used, not the materials of the file {mesh.name!r}"] \
            if mesh.materials else []
        return (material,), None, notes
    if mesh.materials:
        return tuple(mesh.materials), mesh.face_material, mtl_notes
    if material == "file" and not mtl_notes:
        mtl_notes = [f"{where}.material = 'file': the mesh {mesh.name!r} has no materials; the default is used"]
    return (Material(where=f"{where}.material"),), None, mtl_notes

