"""Triangle meshes: the :class:`Mesh` noun, mesh files and the built-in generators.

Every mesh that reaches the renderer passes :func:`validate_mesh`: finite
vertices and normals, ``(m, 3)`` integer faces with indices in range, at least
one face. Generators that know their surface exactly also return its exact
(``analytic``) vertex normals.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .errors import SceneError

__all__ = ["Mesh", "validate_mesh", "load_mesh_file", "read_mtl", "triangulate", "Winding", "winding",
           "orient_outward", "resolve_materials", "generate", "generator_defaults", "GENERATORS"]


@dataclass(frozen=True, eq=False)
class Mesh:
    """An indexed triangle mesh.

    Attributes
    ----------
    vertices : ndarray, [n, 3] float64
    faces : ndarray, [m, 3] int64
        Counter-clockwise seen from outside (the face normal points out).
    normals : ndarray, [n, 3] float64 or None
        Vertex normals stored with the mesh (a file's normals).
    analytic : ndarray, [n, 3] float64 or None
        Exact normals of the surface the mesh samples, where known.
    face_polygon : ndarray, [m] int64 or None
        The source polygon of each triangle (polygons are triangulated as fans from their
        first corner, see :func:`triangulate`); None: every triangle is its own polygon.
    materials : tuple of Material
        The file's materials (an OBJ's MTL); empty when the file names none.
    face_material : ndarray, [m] int64 or None
        Index into ``materials`` per triangle (None with no file materials).
    notes : tuple of (topic, message)
        What the loader found suspicious, issued as :class:`~phongref.SceneWarning` when a
        scene using the mesh is loaded. Topics: ``"material"`` (only matters where the file's
        materials are used), ``"normals"`` (only where the file's normals are used).
    mtl : bool
        The file names a material library (an OBJ's ``mtllib``), found or not.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    analytic: np.ndarray | None = None
    name: str = "mesh"
    face_polygon: np.ndarray | None = None
    materials: tuple = ()
    face_material: np.ndarray | None = None
    notes: tuple = ()
    mtl: bool = False


def _finite_rows(where: str, array: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(array).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise SceneError(f"{where}.{what}[{i}]", array[i].tolist(), "must be finite (no NaN or Inf)")


def validate_mesh(mesh: Mesh, where: str = "mesh") -> Mesh:
    """Check a mesh and return a copy with contiguous float64/int64 arrays.

    Raises
    ------
    SceneError
        NaN/Inf vertices or normals, faces that are not triangles, indices out
        of range or negative, an empty mesh.
    """
    try:
        V = np.ascontiguousarray(np.asarray(mesh.vertices, dtype=np.float64))
    except (TypeError, ValueError):
        raise SceneError(f"{where}.vertices", type(mesh.vertices).__name__, "must be numeric") from None
    if V.ndim != 2 or V.shape[1] != 3:
        raise SceneError(f"{where}.vertices", f"shape {V.shape}", "expected shape (n, 3)")
    F = np.asarray(mesh.faces)
    if F.size == 0 or len(V) == 0:
        raise SceneError(f"{where}.faces", f"{len(F)} faces, {len(V)} vertices", "the mesh is empty")
    if F.ndim != 2 or F.shape[1] != 3:
        raise SceneError(f"{where}.faces", f"shape {F.shape}", "expected triangles, shape (m, 3)")
    if not np.issubdtype(F.dtype, np.integer):
        if not np.all(np.isfinite(F)) or not np.all(F == np.round(F)):
            raise SceneError(f"{where}.faces", F.dtype.name, "face indices must be integers")
    F = np.ascontiguousarray(F.astype(np.int64))
    lo, hi = int(F.min()), int(F.max())
    if lo < 0:
        i = int(np.argmax((F < 0).any(axis=1)))
        raise SceneError(f"{where}.faces[{i}]", F[i].tolist(), "negative vertex index")
    if hi >= len(V):
        i = int(np.argmax((F >= len(V)).any(axis=1)))
        raise SceneError(f"{where}.faces[{i}]", F[i].tolist(), f"index out of range for {len(V)} vertices")
    _finite_rows(where, V, "vertices")
    if np.abs(V).max() > 1e18:
        i = int(np.argmax(np.abs(V).max(axis=1)))
        raise SceneError(f"{where}.vertices[{i}]", V[i].tolist(), "must be within ±1e18")
    normals = {}
    for what in ("normals", "analytic"):
        N = getattr(mesh, what)
        if N is None:
            normals[what] = None
            continue
        N = np.ascontiguousarray(np.asarray(N, dtype=np.float64))
        if N.shape != V.shape:
            raise SceneError(f"{where}.{what}", f"shape {N.shape}", f"expected one normal per vertex, {V.shape}")
        _finite_rows(where, N, what)
        normals[what] = N
    per_face = {}
    for what, count in (("face_polygon", None), ("face_material", len(mesh.materials))):
        A = getattr(mesh, what)
        if A is None:
            per_face[what] = None
            continue
        A = np.ascontiguousarray(np.asarray(A, dtype=np.int64))
        if A.shape != (len(F),):
            raise SceneError(f"{where}.{what}", f"shape {A.shape}", f"expected one entry per face, ({len(F)},)")
        if A.min() < 0 or (count is not None and A.max() >= count):
            raise SceneError(f"{where}.{what}", int(A.max() if A.min() >= 0 else A.min()),
                             f"index out of range for {count} materials" if count is not None else "negative index")
        per_face[what] = A
    return Mesh(V, F, normals["normals"], normals["analytic"], mesh.name, per_face["face_polygon"],
                tuple(mesh.materials), per_face["face_material"], tuple(mesh.notes), bool(mesh.mtl))


# ---- files -------------------------------------------------------------------
#
# OBJ, PLY and OFF are read here (polygons of any size, PLY triangle strips, OBJ materials);
# every other format trimesh reads (STL, GLB, ...) goes through trimesh's loaders.

def triangulate(corners: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split polygons into triangles: a fan from each polygon's first corner.

    A polygon (c0, c1, …, ck−1) becomes (c0, c1, c2), (c0, c2, c3), …, (c0, ck−2, ck−1): the
    same winding, and the same split every time for the same file. Which diagonal a quad gets
    therefore depends on which corner the file lists first; Gouraud and Phong shading of a
    non-planar or unevenly lit quad depend on that diagonal (the seed's orientation-dependence
    problem): the rule makes the result reproducible, not independent of the file's order.
    ``flat_per = "polygon"`` shades a polygon as one piece, whatever its split. A fan covers a
    convex (or star-shaped from c0) polygon exactly; a non-convex one may get overlapping
    triangles. Polygons with fewer than three corners are dropped.

    Parameters
    ----------
    corners : ndarray, [Σk] int
        All polygons' vertex indices, one polygon after another.
    counts : ndarray, [p] int
        Corners per polygon.

    Returns
    -------
    faces : ndarray, [m, 3] int64
    polygon : ndarray, [m] int64
        The polygon (index into ``counts``) each triangle came from.
    """
    corners = np.asarray(corners, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    starts = np.cumsum(counts) - counts
    tris = np.maximum(counts - 2, 0)
    polygon = np.repeat(np.arange(len(counts), dtype=np.int64), tris)
    first = np.cumsum(tris) - tris
    i = np.arange(len(polygon), dtype=np.int64) - np.repeat(first, tris) + 1  # 1 … k−2
    s = starts[polygon]
    faces = np.stack([corners[s], corners[s + i], corners[s + i + 1]], axis=1) if len(polygon) else \
        np.zeros((0, 3), dtype=np.int64)
    return faces, polygon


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


def _floats(values, where: str, what: str) -> np.ndarray:
    try:
        return np.array(values, dtype=np.float64).reshape(-1, 3)
    except ValueError:
        raise SceneError(where, what, "holds a vertex that is not three numbers") from None


# ---- MTL ---------------------------------------------------------------------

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
    from .scene import Material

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


# ---- OBJ ---------------------------------------------------------------------

def _read_obj(path: Path, where: str) -> Mesh:
    from .scene import Material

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
    V = _floats(V, where, str(path))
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
        VN = _floats(VN, where, str(path))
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


# ---- OFF ---------------------------------------------------------------------

def _read_off(path: Path, where: str) -> Mesh:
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
    V = _floats([ln[:3] for ln in body[:nv]], where, str(path))
    if len(V) != nv:
        raise SceneError(where, str(path), f"the header promises {nv} vertices, the file has {len(V)}")
    normals = None
    if "N" in head:
        normals = _floats([ln[3:6] for ln in body[:nv]], where, str(path))
    counts, corners = [], []
    for i, ln in enumerate(body[nv:nv + nf]):
        k = int(ln[0])
        if not 0 <= k <= len(ln) - 1:  # 4294967295 would be a fan of billions of triangles; −1 shifts the rest
            raise SceneError(where, str(path), f"face {i} promises {k} corners, its line holds {len(ln) - 1}")
        counts.append(k)
        corners += [int(x) for x in ln[1:1 + k]]
    faces, polygon = triangulate(np.array(corners, dtype=np.int64), np.array(counts, dtype=np.int64))
    counts = np.array(counts)
    return Mesh(V, faces, normals, None, path.stem, None if (counts == 3).all() else polygon)


# ---- PLY ---------------------------------------------------------------------

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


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


def _read_ply(path: Path, where: str) -> Mesh:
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


_READERS = {"obj": _read_obj, "off": _read_off, "ply": _read_ply}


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
        try:
            mesh = _READERS[file_type](path, where)
        except SceneError:
            raise
        except (ValueError, IndexError, KeyError, TypeError, OverflowError, UnicodeDecodeError) as exc:
            raise SceneError(where, str(path), f"cannot be read as a mesh ({exc.__class__.__name__}: {exc})") from None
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
    from .scene import Material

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


# ---- winding -------------------------------------------------------------------

@dataclass(frozen=True)
class Winding:
    """How a mesh's faces are oriented, measured on the mesh welded by position.

    Attributes
    ----------
    disagree : int
        Faces whose winding disagrees with the majority of their connected piece (faces
        joined through shared edges).
    closed : bool
        Every edge (after welding) is shared by exactly two faces.
    volume : float
        Signed volume Σ p0 · (p1 × p2) / 6 (negative: the closed mesh is inside out).
    """

    disagree: int
    closed: bool
    volume: float

    @property
    def inside_out(self) -> bool:
        return self.closed and self.disagree == 0 and self.volume < 0


def _welded(mesh: Mesh):
    import trimesh

    from .normals import weld

    ids = weld(mesh.vertices)
    P = np.zeros((int(ids.max()) + 1, 3))
    P[ids] = mesh.vertices
    return trimesh.Trimesh(P, ids[mesh.faces], process=False, validate=False)


def _flipped(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Faces whose corner order was reversed (not just rotated)."""
    same = np.zeros(len(before), dtype=bool)
    for r in range(3):
        same |= (np.roll(before, r, axis=1) == after).all(axis=1)
    return ~same


def winding(mesh: Mesh) -> Winding:
    """Measure ``mesh``'s orientation (see :class:`Winding`), with trimesh's graph tools."""
    import trimesh

    tm = _welded(mesh)
    fixed = tm.copy()
    trimesh.repair.fix_winding(fixed)
    flipped = _flipped(np.asarray(tm.faces), np.asarray(fixed.faces))
    disagree = 0
    if flipped.any():
        labels = trimesh.graph.connected_component_labels(tm.face_adjacency, node_count=len(tm.faces))
        size = np.bincount(labels)
        flip = np.bincount(labels, weights=flipped.astype(float)).astype(np.int64)
        disagree = int(np.minimum(flip, size - flip).sum())
    T = tm.vertices[tm.faces]
    volume = float(np.einsum("ij,ij->i", T[:, 0], np.cross(T[:, 1], T[:, 2])).sum() / 6.0)
    return Winding(disagree, bool(tm.is_watertight), volume)


def orient_outward(mesh: Mesh) -> Mesh:
    """``mesh`` with consistent, outward winding: trimesh's repair (``fix_winding``, then
    ``fix_inversion`` per closed body) on the welded mesh, applied to the file's faces.
    Per-face data (polygons, materials) and vertex normals stay as they are."""
    import trimesh

    tm = _welded(mesh)
    before = np.asarray(tm.faces).copy()
    trimesh.repair.fix_normals(tm, multibody=True)
    flipped = _flipped(before, np.asarray(tm.faces))
    if not flipped.any():
        return mesh
    F = mesh.faces.copy()
    F[flipped] = F[flipped][:, [0, 2, 1]]
    return replace(mesh, faces=F)


# ---- generators ----------------------------------------------------------------

def _grid(nu: int, nv: int, point, normal, *, close_u: bool, pole_lo=None, pole_hi=None):
    """Tessellate a parametric surface on (u, v) ∈ [0, 1]², CCW outward.

    ``point(u, v)`` and ``normal(u, v)`` take arrays and return ``[..., 3]``.
    ``close_u`` wraps u (a seam without duplicate vertices); ``pole_lo`` /
    ``pole_hi`` collapse the v = 0 / v = 1 rows into one vertex with the given
    normal (a triangle fan instead of degenerate triangles).
    """
    cols = nu if close_u else nu + 1
    v_lo = 1 if pole_lo is not None else 0
    v_hi = nv - 1 if pole_hi is not None else nv
    us = np.arange(cols) / nu
    vs = np.arange(v_lo, v_hi + 1) / nv
    U, Vv = np.meshgrid(us, vs)
    P = point(U, Vv).reshape(-1, 3)
    N = normal(U, Vv).reshape(-1, 3)
    rows = len(vs)

    def idx(r, c):
        return r * cols + (c % cols)

    faces = []
    for r in range(rows - 1):
        for c in range(nu):
            a, b, cc, d = idx(r, c), idx(r, c + 1), idx(r + 1, c + 1), idx(r + 1, c)
            faces += [(a, b, cc), (a, cc, d)]
    extra_p, extra_n = [], []
    if pole_lo is not None:
        k = len(P)
        extra_p.append(pole_lo[0]); extra_n.append(pole_lo[1])
        faces += [(k, idx(0, c + 1), idx(0, c)) for c in range(nu)]
    if pole_hi is not None:
        k = len(P) + len(extra_p)
        extra_p.append(pole_hi[0]); extra_n.append(pole_hi[1])
        faces += [(k, idx(rows - 1, c), idx(rows - 1, c + 1)) for c in range(nu)]
    if extra_p:
        P = np.vstack([P, np.array(extra_p, dtype=float)])
        N = np.vstack([N, np.array(extra_n, dtype=float)])
    F = np.array(faces, dtype=np.int64)
    return P, F, N


def _uv_sphere(rows: int = 16, cols: int = 32, radius: float = 1.0):
    # u: longitude, v: from the south pole (v = 0) to the north pole (v = 1); y is up.
    def n(u, v):
        th, ph = 2 * np.pi * u, np.pi * v
        return np.stack([np.sin(ph) * np.sin(th), -np.cos(ph), np.sin(ph) * np.cos(th)], axis=-1)

    P, F, N = _grid(cols, rows, lambda u, v: radius * n(u, v), n, close_u=True,
                    pole_lo=((0, -radius, 0), (0, -1, 0)), pole_hi=((0, radius, 0), (0, 1, 0)))
    return P, F, N


def _torus(major: float = 1.0, minor: float = 0.35, rows: int = 16, cols: int = 32):
    def n(u, v):
        th, ph = 2 * np.pi * u, 2 * np.pi * v
        return np.stack([np.cos(ph) * np.sin(th), np.sin(ph), np.cos(ph) * np.cos(th)], axis=-1)

    def p(u, v):
        th = 2 * np.pi * u
        ring = np.stack([np.sin(th), np.zeros_like(th), np.cos(th)], axis=-1)
        return major * ring + minor * n(u, v)

    # v wraps too: tessellate one extra row and weld the seam.
    P, F, N = _grid(cols, rows, p, n, close_u=True)
    F = np.where(F >= rows * cols, F - rows * cols, F)
    keep = rows * cols
    return P[:keep], F, N[:keep]


def _cylinder(radius: float = 0.5, height: float = 2.0, cols: int = 32, rows: int = 1, apex: float = 1.0):
    """A side surface from radius r (bottom) to r·apex (top); apex = 0 makes a cone."""
    slope = radius * (1 - apex) / height

    def p(u, v):
        th = 2 * np.pi * u
        r = radius * (1 - v * (1 - apex))
        return np.stack([r * np.sin(th), (v - 0.5) * height + 0 * th, r * np.cos(th)], axis=-1)

    def n(u, v):
        th = 2 * np.pi * u
        d = np.stack([np.sin(th), np.full_like(th, slope), np.cos(th)], axis=-1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    if apex == 0.0:
        top = ((0, height / 2, 0), (0, 1, 0))  # the apex: its limit normal is undefined; use the axis
        return _grid(cols, max(rows, 1), p, n, close_u=True, pole_hi=top)
    return _grid(cols, max(rows, 1), p, n, close_u=True)


def _cube(size: float = 1.0):
    h = size / 2
    P, F, N = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3); n[axis] = sign
            a, b = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]  # a × b = +n
            a, b = (a, b) if sign > 0 else (b, a)
            k = len(P)
            for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                P.append(h * (n + s * a + t * b)); N.append(n)
            F += [(k, k + 1, k + 2), (k, k + 2, k + 3)]
    return np.array(P), np.array(F, dtype=np.int64), np.array(N)


#: The regular icosahedron inscribed in the unit sphere: 12 vertices (golden-ratio rectangles), 20 faces CCW outward.
_T = (1.0 + 5.0 ** 0.5) / 2.0
_ICO_V = np.array([[-1, _T, 0], [1, _T, 0], [-1, -_T, 0], [1, -_T, 0], [0, -1, _T], [0, 1, _T],
                   [0, -1, -_T], [0, 1, -_T], [_T, 0, -1], [_T, 0, 1], [-_T, 0, -1], [-_T, 0, 1]]) / np.sqrt(1 + _T * _T)
_ICO_F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                   [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                   [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)


def _icosphere(subdivisions: int = 3, radius: float = 1.0):
    """The icosahedron, each triangle split into four at its edge midpoints ``subdivisions`` times,
    every new vertex pushed out onto the unit sphere (the same surface as trimesh's icosphere):
    20·4^s faces, CCW outward, closed (each edge shared by two faces), then scaled by ``radius``."""
    V, F = _ICO_V.copy(), _ICO_F.copy()
    for _ in range(int(subdivisions)):
        edges = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = V[unique].sum(axis=1)
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = inverse.reshape(-1, 3) + len(V)  # midpoints of edges 0-1, 1-2, 2-0 of each face
        V = np.vstack([V, mid])
        F = np.column_stack([F[:, 0], m[:, 0], m[:, 2], m[:, 0], F[:, 1], m[:, 1],
                             m[:, 2], m[:, 1], F[:, 2], m[:, 0], m[:, 1], m[:, 2]]).reshape(-1, 3)
    N = V / np.linalg.norm(V, axis=1, keepdims=True)
    return N * radius, F, N.copy()


def _plane(size: float = 2.0, diagonal: int = 0):
    """A square in z = 0 facing +z, split along the diagonal 0–2 (``diagonal = 0``) or 1–3 (``1``)."""
    h = size / 2
    P = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], dtype=float)
    F = [[0, 1, 2], [0, 2, 3]] if diagonal == 0 else [[1, 2, 3], [1, 3, 0]]
    return P, np.array(F, dtype=np.int64), np.tile([0.0, 0.0, 1.0], (4, 1))


def _triangle(vertices=((-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (0.0, 1.0, 0.0))):
    P = np.array(vertices, dtype=float)
    if P.shape != (3, 3):
        raise ValueError("vertices must be three 3-vectors")
    n = np.cross(P[1] - P[0], P[2] - P[0])
    norm = np.linalg.norm(n)
    return P, np.array([[0, 1, 2]], dtype=np.int64), np.tile(n / norm if norm > 0 else n, (3, 1))


def _implicit(surface: str = "sphere", resolution: int = 48):
    from .surfaces import IMPLICIT_SURFACES, implicit_mesh

    if surface not in IMPLICIT_SURFACES:
        raise ValueError(f"surface = {surface!r}: expected one of {', '.join(IMPLICIT_SURFACES)}")
    f, bounds = IMPLICIT_SURFACES[surface]
    m = implicit_mesh(f, bounds, resolution)
    return m.vertices, m.faces, m.analytic


#: name -> (function, {parameter: (kind, lower bound, upper bound)}); kind "int", "float" or "any".
GENERATORS = {
    "icosphere": (_icosphere, {"subdivisions": ("int", 0, 8), "radius": ("float", 0, None)}),
    "uv_sphere": (_uv_sphere, {"rows": ("int", 2, 4096), "cols": ("int", 3, 4096), "radius": ("float", 0, None)}),
    "torus": (_torus, {"major": ("float", 0, None), "minor": ("float", 0, None),
                       "rows": ("int", 3, 4096), "cols": ("int", 3, 4096)}),
    "cylinder": (_cylinder, {"radius": ("float", 0, None), "height": ("float", 0, None),
                             "cols": ("int", 3, 4096), "rows": ("int", 1, 4096), "apex": ("float", -1, 1)}),
    "cube": (_cube, {"size": ("float", 0, None)}),
    "plane": (_plane, {"size": ("float", 0, None), "diagonal": ("int", 0, 1)}),
    "triangle": (_triangle, {"vertices": ("any", None, None)}),
    "implicit": (_implicit, {"surface": ("any", None, None), "resolution": ("int", 8, 256)}),
}


def generator_defaults(name: str) -> dict:
    """A generator's default parameters (from its own signature: one owner for each default)."""
    import inspect

    func = GENERATORS[name][0]
    return {k: p.default for k, p in inspect.signature(func).parameters.items()
            if p.default is not inspect.Parameter.empty}


def generate(table: dict, where: str = "mesh") -> Mesh:
    """Build a mesh from a generator table such as ``{"generator": "torus", "rows": 24}``.

    ``cone`` is ``cylinder`` with ``apex = 0``. Returns a validated mesh whose
    ``analytic`` normals are the exact surface normals.
    """
    from .scene import check_number  # one set of field checks for the whole package

    table = dict(table)
    name = table.pop("generator", None)
    if name == "cone":
        name, table = "cylinder", {**table, "apex": 0.0}
    if not isinstance(name, str) or name not in GENERATORS:
        raise SceneError(f"{where}.generator", name, "expected one of " + ", ".join(sorted([*GENERATORS, "cone"])))
    func, params = GENERATORS[name]
    kwargs = {}
    for key, value in table.items():
        if key not in params:
            raise SceneError(f"{where}.{key}", value, f"unknown parameter of generator {name!r}; allowed: "
                             + ", ".join(sorted(params)))
        kind, lo, hi = params[key]
        if kind == "any":
            kwargs[key] = value
            continue
        kwargs[key] = check_number(f"{where}.{key}", value, lo=lo, hi=hi, integer=kind == "int",
                              lo_open=kind == "float" and lo == 0)
    try:
        V, F, N = func(**kwargs)
    except (ValueError, TypeError) as exc:
        raise SceneError(where, table, f"generator {name!r} failed: {exc}") from None
    return validate_mesh(Mesh(V, F, None, N, name), where)
