"""Built-in mesh generators: :data:`GENERATORS` (name -> function and parameter bounds),
:func:`generate` (a validated mesh from a generator table, with its exact ``analytic``
normals) and :func:`generator_defaults`."""

from __future__ import annotations

import numpy as np

from ..errors import SceneError
from .mesh import Mesh, validate_mesh

__all__ = ["GENERATORS", "generate", "generator_defaults"]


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
    from ..implicit import IMPLICIT_SURFACES, tessellate

    if surface not in IMPLICIT_SURFACES:
        raise ValueError(f"surface = {surface!r}: expected one of {', '.join(IMPLICIT_SURFACES)}")
    f, bounds = IMPLICIT_SURFACES[surface]
    return tessellate(f, bounds, resolution)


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
    from ..scene import check_number  # one set of field checks for the whole package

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
