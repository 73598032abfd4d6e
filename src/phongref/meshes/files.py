"""Mesh files: :func:`load_mesh_file` reads OBJ (with its MTL materials), PLY (faces and
triangle strips) and OFF with phongref's own readers; every other format trimesh reads (STL,
GLB, ...) goes through trimesh's loaders."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..progress import step
from .mesh import Mesh, validate_mesh
from .obj import read_obj
from .off import read_off
from .ply import read_ply

__all__ = ["load_mesh_file"]

_READERS = {"obj": read_obj, "off": read_off, "ply": read_ply}


def load_mesh_file(path: str | Path, where: str = "mesh") -> Mesh:
    """Read a mesh file: OBJ (with its MTL materials), PLY (faces and triangle strips) and OFF
    here, any other format trimesh reads (STL, GLB, ...) through trimesh.

    Vertex normals are kept where the file stores them (``Mesh.normals``). Polygons are
    triangulated by :func:`triangulate` (a fan from the first corner) and each triangle
    remembers its polygon (``Mesh.face_polygon``). Vertices keep the file's split (an OBJ
    vertex per distinct ``v/vt/vn`` corner); welding by position is a normals option.
    """
    path = Path(path)
    if not path.is_file():
        raise SceneError(where, str(path), "mesh file not found")
    file_type = path.suffix.lower().lstrip(".")
    if file_type in _READERS:
        with step("read", f"{path.name} ({path.stat().st_size / 1e6:.0f} MB)"):
            try:
                mesh = _READERS[file_type](path, where)
            except SceneError:
                raise
            except (ValueError, IndexError, KeyError, TypeError, OverflowError, UnicodeDecodeError) as exc:
                raise SceneError(where, str(path), f"cannot be read as a mesh ({exc.__class__.__name__}: {exc})") \
                    from None
            return validate_mesh(mesh, where)
    import trimesh
    from trimesh.exchange.load import mesh_loaders

    if file_type not in mesh_loaders:
        raise SceneError(where, str(path), f"unsupported mesh format {file_type!r}; phongref reads "
                         + ", ".join(sorted({*mesh_loaders, *_READERS})))
    try:
        with open(path, "rb") as f:
            kwargs = mesh_loaders[file_type](f, file_type=file_type)
        parts = [kwargs] if "vertices" in kwargs else list(kwargs.get("geometry", {}).values())
        moved = any(not np.allclose(edge.get("matrix", np.eye(4)), np.eye(4)) for edge in kwargs.get("graph") or [])
        if len(parts) != 1 or moved:
            # Several parts or a scene graph: let trimesh apply the transforms (normals are dropped).
            tm = trimesh.load(path, force="mesh", process=False)
            parts = [{"vertices": tm.vertices, "faces": tm.faces}]
        part = parts[0]
        vertices, faces = part.get("vertices"), part.get("faces")
    except SceneError:
        raise
    except Exception as exc:  # trimesh raises many kinds; one clear error instead
        raise SceneError(where, str(path), f"cannot be read as a mesh ({exc.__class__.__name__}: {exc})") from None
    if vertices is None or faces is None or len(np.asarray(faces)) == 0:
        raise SceneError(where, str(path), "the file holds no triangles")
    normals = part.get("vertex_normals")
    if normals is not None and np.shape(normals) != np.shape(vertices):
        normals = None
    return validate_mesh(Mesh(np.asarray(vertices), np.asarray(faces), normals, None, path.stem), where)

