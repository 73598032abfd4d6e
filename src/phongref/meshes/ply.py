"""Stanford PLY: :func:`read_ply` reads ASCII and binary (either byte order) files, their
``vertex`` positions and normals, ``face`` polygons and ``tristrips`` strips."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from .mesh import Mesh
from .polygons import triangulate

__all__ = ["read_ply"]


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}



def _strips(strips: list) -> np.ndarray:
    """Triangles of triangle strips (index −1 restarts a strip); odd triangles are flipped to keep
    the strip's winding, and degenerate ones (a repeated index, used to join strips) dropped."""
    out = []
    for strip in strips:
        strip = np.asarray(strip, dtype=np.int64)
        for run in np.split(strip, np.nonzero(strip < 0)[0]):
            run = run[run >= 0]
            if len(run) < 3:
                continue
            a, b, c = run[:-2], run[1:-1], run[2:]
            odd = np.arange(len(a)) % 2 == 1
            t = np.stack([np.where(odd, b, a), np.where(odd, a, b), c], axis=1)
            out.append(t[(t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])])
    return np.concatenate(out) if out else np.zeros((0, 3), dtype=np.int64)



def _ply_header(data: bytes, where: str, path: Path):
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise SceneError(where, str(path), "cannot be read as a mesh (no PLY header)")
    body = data.index(b"\n", end) + 1
    fmt, elements = None, []
    for line in data[:end].decode("ascii", errors="replace").splitlines()[1:]:
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property" and elements:
            if parts[1] == "list":
                elements[-1][2].append((parts[4], _PLY_TYPES[parts[2]], _PLY_TYPES[parts[3]]))
            else:
                elements[-1][2].append((parts[2], _PLY_TYPES[parts[1]], None))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise SceneError(where, str(path), f"unsupported PLY format {fmt!r}")
    return fmt, elements, body


def _ply_binary(data: bytes, offset: int, count: int, props, order: str):
    """One element of a binary PLY: {property: array (scalars) or list of arrays (lists)}, new offset."""
    scalars = [(name, order + t) for name, t, lt in props if lt is None]
    if all(lt is None for _, _, lt in props):
        dt = np.dtype(scalars)
        arr = np.frombuffer(data, dtype=dt, count=count, offset=offset)
        return {name: arr[name] for name, _ in scalars}, offset + dt.itemsize * count
    # fast path: every list of the element has the length of the first item's
    sizes, pos = [], offset
    for name, t, lt in props:
        if lt is None:
            pos += np.dtype(t).itemsize
        else:
            k = int(np.frombuffer(data, dtype=order + t, count=1, offset=pos)[0])
            sizes.append(k)
            pos += np.dtype(t).itemsize + k * np.dtype(lt).itemsize
    fields, it = [], iter(sizes)
    for name, t, lt in props:
        if lt is None:
            fields.append((name, order + t))
        else:
            fields += [(name + "#n", order + t), (name, order + lt, (next(it),))]
    dt = np.dtype(fields)
    if offset + dt.itemsize * count <= len(data):
        arr = np.frombuffer(data, dtype=dt, count=count, offset=offset)
        if all((arr[name + "#n"] == k).all() for (name, _, lt), k in zip([p for p in props if p[2]], sizes)):
            out = {name: (arr[name] if lt is None else list(arr[name])) for name, _, lt in props}
            return out, offset + dt.itemsize * count
    out = {name: [] for name, _, _ in props}
    for _ in range(count):  # lists of varying length: item by item
        for name, t, lt in props:
            v = np.frombuffer(data, dtype=order + t, count=1, offset=offset)[0]
            offset += np.dtype(t).itemsize
            if lt is None:
                out[name].append(v)
            else:
                out[name].append(np.frombuffer(data, dtype=order + lt, count=int(v), offset=offset))
                offset += int(v) * np.dtype(lt).itemsize
    return {name: (np.array(vals) if lt is None else vals) for (name, _, lt), vals in
            zip(props, out.values())}, offset


def _ply_ascii(tokens: list, pos: int, count: int, props):
    if all(lt is None for _, _, lt in props):
        k = len(props)
        arr = np.array(tokens[pos:pos + k * count], dtype=np.float64).reshape(count, k)
        return {name: arr[:, j] for j, (name, _, _) in enumerate(props)}, pos + k * count
    out = {name: [] for name, _, _ in props}
    for _ in range(count):
        for name, t, lt in props:
            if lt is None:
                out[name].append(float(tokens[pos]))
                pos += 1
            else:
                k = int(tokens[pos])
                out[name].append(np.array(tokens[pos + 1:pos + 1 + k], dtype=np.int64))
                pos += 1 + k
    return {name: (np.array(v) if lt is None else v) for (name, _, lt), v in zip(props, out.values())}, pos


def read_ply(path: Path, where: str) -> Mesh:
    data = path.read_bytes()
    fmt, elements, offset = _ply_header(data, where, path)
    tokens = data[offset:].split() if fmt == "ascii" else None
    pos, read = 0, {}
    for name, count, props in elements:
        if fmt == "ascii":
            read[name], pos = _ply_ascii(tokens, pos, count, props)
        else:
            read[name], offset = _ply_binary(data, offset, count, props, "<" if fmt.endswith("little_endian") else ">")
    vertex = read.get("vertex", {})
    if not all(k in vertex for k in "xyz"):
        raise SceneError(where, str(path), "the file holds no vertex positions (x, y, z)")
    V = np.stack([np.asarray(vertex[k], dtype=np.float64) for k in "xyz"], axis=1)
    normals = None
    if all(k in vertex for k in ("nx", "ny", "nz")):
        normals = np.stack([np.asarray(vertex[k], dtype=np.float64) for k in ("nx", "ny", "nz")], axis=1)
    face = read.get("face", {})
    lists = face.get("vertex_indices", face.get("vertex_index", []))
    counts = np.array([len(c) for c in lists], dtype=np.int64)
    corners = np.concatenate([np.asarray(c, dtype=np.int64) for c in lists]) if len(lists) else np.zeros(0, np.int64)
    faces, polygon = triangulate(corners, counts)
    strips = _strips(read.get("tristrips", {}).get("vertex_indices", []))
    if len(strips):
        n_poly = len(counts)
        polygon = np.concatenate([polygon, n_poly + np.arange(len(strips))])
        faces = np.concatenate([faces, strips])
        counts = np.concatenate([counts, np.full(len(strips), 3)])
    if len(faces) == 0:
        raise SceneError(where, str(path), "the file holds no faces (neither `face` nor `tristrips`)")
    return Mesh(V, faces, normals, None, path.stem, None if (counts == 3).all() else polygon)

