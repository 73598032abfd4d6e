"""Wavefront OBJ: :func:`read_obj` reads vertices, normals, polygon faces (``v``, ``v/vt``,
``v//vn``, ``v/vt/vn``; negative indices count back), ``usemtl`` groups and ``mtllib``
libraries into a :class:`~phongref.meshes.Mesh` with one vertex per distinct corner."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from .mesh import Mesh
from .mtl import read_mtl
from .polygons import float_rows, triangulate

__all__ = ["read_obj"]


def read_obj(path: Path, where: str) -> Mesh:
    from ..scene import Material

    V, VN, corner_keys, counts, face_slot = [], [], [], [], []
    n_vt = 0
    libs, slots, slot_of = [], [], {}
    slot = None
    text = path.read_text(encoding="utf-8", errors="replace").replace("\\\n", " ")
    for line in text.splitlines():
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        tag = parts[0]
        if tag == "v":
            V.append(parts[1:4])
        elif tag == "vn":
            VN.append(parts[1:4])
        elif tag == "vt":
            n_vt += 1
        elif tag == "f":
            nv, nvt, nvn = len(V), n_vt, len(VN)
            for c in parts[1:]:
                a = c.split("/")
                vi = int(a[0])
                ti = int(a[1]) if len(a) > 1 and a[1] else 0
                ni = int(a[2]) if len(a) > 2 and a[2] else 0
                # 1-based; negative indices count back from the last one read (0: none)
                corner_keys.append((vi - 1 if vi > 0 else nv + vi,
                                    ti - 1 if ti > 0 else (nvt + ti if ti < 0 else -1),
                                    ni - 1 if ni > 0 else (nvn + ni if ni < 0 else -1)))
            counts.append(len(parts) - 1)
            if slot not in slot_of:
                slot_of[slot] = len(slots)
                slots.append(slot)
            face_slot.append(slot_of[slot])
        elif tag == "usemtl":
            slot = " ".join(parts[1:])
        elif tag == "mtllib":
            libs.append(line.split(None, 1)[1].strip())
    if not counts:
        raise SceneError(where, str(path), "the file holds no faces")
    V = float_rows(V, where, str(path))
    keys = np.array(corner_keys, dtype=np.int64).reshape(-1, 3)
    bad = (keys[:, 0] < 0) | (keys[:, 0] >= len(V))
    if bad.any():
        raise SceneError(where, str(path), f"a face refers to vertex {int(keys[np.argmax(bad), 0]) + 1}, "
                         f"but the file has {len(V)} vertices")
    # the file's split: one vertex per distinct (v, vt, vn) corner
    unique, corner_vertex = np.unique(keys, axis=0, return_inverse=True)
    corner_vertex = corner_vertex.ravel()
    notes = []
    normals = None
    has_n = unique[:, 2] >= 0
    if has_n.any():
        VN = float_rows(VN, where, str(path))
        if has_n.all():
            if unique[:, 2].max() >= len(VN):
                raise SceneError(where, str(path), f"a face refers to normal {int(unique[:, 2].max()) + 1}, "
                                 f"but the file has {len(VN)}")
            normals = VN[unique[:, 2]]
        else:
            notes.append(("normals", f"{path.name}: {int((~has_n).sum())} of {len(unique)} vertices have no normal "
                          "in the file; averaged normals (angle-weighted) are used instead"))
    faces, polygon = triangulate(corner_vertex, np.array(counts))
    counts = np.array(counts)
    if (counts < 3).any():
        notes.append(("mesh", f"{path.name}: {int((counts < 3).sum())} faces with fewer than 3 corners were skipped"))
    materials, face_material = (), None
    if libs:
        found, mtl_notes, lost = {}, [], False
        for lib in libs:
            candidates = [lib] + (lib.split() if " " in lib else [])
            hit = next((path.parent / c for c in candidates if (path.parent / c).is_file()), None)
            if hit is None:
                mtl_notes.append(f"{path.name} names the material library {lib!r}, which is not there")
                lost = True
                continue
            mats, more = read_mtl(hit, where)
            found.update(mats)
            mtl_notes += more
        named = [s for s in slots if s is not None]
        if named and found:
            undefined = [s for s in named if s not in found]
            if undefined and not lost:
                mtl_notes.append(f"{path.name} uses materials its library does not define ("
                                 + ", ".join(repr(m) for m in undefined) + "); their faces use the default material")
            # faces before any usemtl, or with an undefined name: the default material
            materials = tuple(found.get(s) or Material(where=f"{where} (default)") for s in slots)
            face_material = np.array(face_slot, dtype=np.int64)[polygon]
        notes += [("material", n) for n in mtl_notes]
    return Mesh(V[unique[:, 0]], faces, normals, None, path.stem,
                None if (counts == 3).all() else polygon, materials, face_material, tuple(notes), bool(libs))

