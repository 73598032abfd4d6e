"""Triangle meshes: the :class:`Mesh` noun, mesh files and the built-in generators.

Every mesh that reaches the renderer passes :func:`validate_mesh`: finite
vertices and normals, ``(m, 3)`` integer faces with indices in range, at least
one face. Generators that know their surface exactly also return its exact
(``analytic``) vertex normals.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SceneError

__all__ = ["Mesh", "validate_mesh", "load_mesh_file", "generate", "generator_defaults", "GENERATORS"]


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
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    analytic: np.ndarray | None = None
    name: str = "mesh"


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
    return Mesh(V, F, normals["normals"], normals["analytic"], mesh.name)


# ---- files -------------------------------------------------------------------

def load_mesh_file(path: str | Path, where: str = "mesh") -> Mesh:
    """Read any triangle mesh trimesh reads (OBJ, PLY, STL, OFF, GLB, ...).

    Vertex normals are kept where the file stores them (``Mesh.normals``).
    Polygons are triangulated by trimesh's loaders.
    """
    import trimesh
    from trimesh.exchange.load import mesh_loaders

    path = Path(path)
    if not path.is_file():
        raise SceneError(where, str(path), "mesh file not found")
    file_type = path.suffix.lower().lstrip(".")
    if file_type not in mesh_loaders:
        raise SceneError(where, str(path), f"unsupported mesh format {file_type!r}; trimesh reads "
                         + ", ".join(sorted(mesh_loaders)))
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
    if name not in GENERATORS:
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
