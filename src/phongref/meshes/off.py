"""Object File Format: :func:`read_off` reads ``OFF`` (and its ``C``/``N``/``ST`` variants)
polygons into a :class:`~phongref.meshes.Mesh`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from .mesh import Mesh
from .polygons import float_rows, triangulate

__all__ = ["read_off"]


def read_off(path: Path, where: str) -> Mesh:
    lines = [ln.split("#", 1)[0].split() for ln in path.read_text(encoding="utf-8", errors="replace").splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines or not lines[0][0].endswith("OFF"):
        raise SceneError(where, str(path), "cannot be read as a mesh (no OFF header)")
    head = lines[0][0]
    if head.lstrip("STCN") != "OFF":
        raise SceneError(where, str(path), f"unsupported OFF variant {head!r}")
    rest = lines[0][1:]
    body = lines[1:]
    if not rest:
        rest, body = body[0], body[1:]
    nv, nf = int(rest[0]), int(rest[1])
    V = float_rows([ln[:3] for ln in body[:nv]], where, str(path))
    if len(V) != nv:
        raise SceneError(where, str(path), f"the header promises {nv} vertices, the file has {len(V)}")
    normals = None
    if "N" in head:
        normals = float_rows([ln[3:6] for ln in body[:nv]], where, str(path))
    counts, corners = [], []
    for ln in body[nv:nv + nf]:
        k = int(ln[0])
        counts.append(k)
        corners += [int(x) for x in ln[1:1 + k]]
    faces, polygon = triangulate(np.array(corners, dtype=np.int64), np.array(counts, dtype=np.int64))
    counts = np.array(counts)
    return Mesh(V, faces, normals, None, path.stem, None if (counts == 3).all() else polygon)

