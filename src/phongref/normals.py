"""Normal vectors: plane normals, averaged vertex normals, implicit and parametric normals.

numpy in, numpy out. Plane and vertex normals are plain float64 numpy: their
sums over incident faces run in a fixed order, so the result is bit-identical
across runs (a Dr.Jit float ``scatter_reduce`` add is order-dependent under
threads). Implicit (∇f) and parametric (∂p/∂u × ∂p/∂v) normals use Dr.Jit's
automatic differentiation in float64.

Why AD rather than finite differences: a finite difference needs a step size,
too large and it measures the secant rather than the tangent (truncation
error ∝ h²), too small and cancellation in f(p + h) − f(p − h) dominates (round-off
∝ ε/h). AD evaluates the derivative of the very expression you wrote, exact to
round-off, with no step to choose.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "cross_rows", "face_normals", "vertex_normals", "weld", "edge_angles", "corner_normals", "split_by_normals",
    "polygon_flat", "object_normals", "implicit_normals", "parametric_normals", "angular_error", "WEIGHTINGS",
]

WEIGHTINGS = ("uniform", "area", "angle")


def _unit(v: np.ndarray, eps: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``v`` normalized; zero (not NaN) where the norm is ≤ ``eps``. Returns (unit, norm)."""
    norm = np.sqrt(np.add.reduce(v * v, axis=-1))  # what np.linalg.norm computes, the same bits
    ok = norm > eps
    out = np.zeros_like(v)
    np.divide(v, norm[..., None], out=out, where=ok[..., None])
    return out, norm


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of two [m, 3] float64 arrays: the arithmetic of ``np.cross`` (the
    same bits), without its axis moves and copies (several times faster on millions of rows)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b, np.float64))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    np.multiply(a1, b2, out=out[..., 0])
    out[..., 0] -= a2 * b1
    np.multiply(a2, b0, out=out[..., 1])
    out[..., 1] -= a0 * b2
    np.multiply(a0, b1, out=out[..., 2])
    out[..., 2] -= a1 * b0
    return out


def face_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit outward normals of counter-clockwise triangles.

    n = normalize((p1 − p0) × (p2 − p0)). The seed writes (p2 − p0) × (p1 − p0):
    that is the normal for *clockwise* winding (it points the other way).

    Parameters
    ----------
    V : ndarray, [n, 3] float
    F : ndarray, [m, 3] int

    Returns
    -------
    ndarray, [m, 3] float64
        Zero vectors (never NaN) for zero-area faces.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return _unit(cross_rows(p1 - p0, p2 - p0))[0]


def _corner_angles(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, double_area: np.ndarray) -> np.ndarray:
    """[m, 3] interior angle (radians) of each triangle at each of its corners: atan2 of the
    doubled area (the cross product's length, the same at every corner) and the dot product of
    the corner's two edges."""
    e01, e02, e12 = p1 - p0, p2 - p0, p2 - p1
    dots = np.stack([np.einsum("ij,ij->i", e01, e02), -np.einsum("ij,ij->i", e01, e12),
                     np.einsum("ij,ij->i", e02, e12)], axis=1)
    return np.arctan2(double_area[:, None], dots)


def _mix(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finalizer, in place on uint64: every input bit reaches every output bit (the
    low mantissa bits of float32 data read as float64 are all zero; a plain product keeps them so)."""
    z ^= z >> np.uint64(30)
    z *= np.uint64(0xBF58476D1CE4E5B9)
    z ^= z >> np.uint64(27)
    z *= np.uint64(0x94D049BB133111EB)
    z ^= z >> np.uint64(31)
    return z


def weld(V: np.ndarray) -> np.ndarray:
    """Index of each vertex's position among the distinct positions (exact equality, −0 = +0),
    the positions numbered in the order they first occur.

    One ``argsort`` of a 64-bit hash of each position's bits (SplitMix64's finalizer); equal
    positions hash equally, and a hash shared by different positions (checked) falls back to a
    lexicographic sort.

    Returns
    -------
    ndarray, [n] int64
        Vertices with bit-for-bit equal coordinates (after parsing) share an index.
    """
    V = np.ascontiguousarray(np.asarray(V, dtype=np.float64) + 0.0)  # −0.0 + 0.0 = +0.0: one position
    n = len(V)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    bits = V.view(np.uint64).reshape(n, 3)
    h = _mix(_mix(_mix(bits[:, 0].copy()) ^ bits[:, 1]) ^ bits[:, 2])
    order = np.argsort(h)
    hs = h[order]
    new = np.empty(n, dtype=bool)
    new[0] = True
    np.not_equal(hs[1:], hs[:-1], out=new[1:])
    S = bits[order]
    if (S[1:][~new[1:]] != S[:-1][~new[1:]]).any():  # two positions share a hash: sort the positions
        order = np.lexsort((V[:, 2], V[:, 1], V[:, 0]))
        S = bits[order]
        new[1:] = (S[1:] != S[:-1]).any(axis=1)
    first = np.minimum.reduceat(order, np.flatnonzero(new))  # the first vertex of each position
    group = np.cumsum(new) - 1  # per sorted vertex: its position, in hash order
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))  # renumber by first occurrence
    ids = np.empty(n, dtype=np.int64)
    ids[order] = rank[group]
    return ids


def _weights(V: np.ndarray, F: np.ndarray, weighting: str):
    """Unit face normals [m, 3], doubled areas [m] and the per-corner weights [m, 3]."""
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting = {weighting!r}: expected one of {', '.join(WEIGHTINGS)}")
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    unit, double_area = _unit(cross_rows(p1 - p0, p2 - p0))
    if weighting == "uniform":
        w = np.repeat((double_area > 0).astype(np.float64)[:, None], 3, axis=1)
    elif weighting == "area":
        w = np.repeat(0.5 * double_area[:, None], 3, axis=1)
    else:
        w = _corner_angles(p0, p1, p2, double_area) * (double_area > 0)[:, None]
    return unit, double_area, w


def _average(keys: np.ndarray, count: int, unit: np.ndarray, double_area: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted sums of face normals per key (``keys`` [m, 3] gives each corner's key), normalized.

    Fallbacks (finite, never NaN): a key whose weighted sum cancels (a knife edge,
    ‖sum‖ ≤ 1e-12 × the summed weights) takes the unit normal of its largest face; a key no
    non-degenerate face reaches gets the zero vector.
    """
    # one bincount per component over the corners in a fixed order (corner 0 of every face,
    # then corner 1, then 2): deterministic sums, the order np.add.at per corner had
    flat = np.ascontiguousarray(keys.T).reshape(-1)
    wt = np.ascontiguousarray(w.T)                          # [3 corners, m]
    total = np.stack([np.bincount(flat, weights=(wt * unit[:, c]).reshape(-1), minlength=count)
                      for c in range(3)], axis=1)
    weight = np.bincount(flat, weights=wt.reshape(-1), minlength=count)
    out, norm = _unit(total)
    cancelled = (weight > 0) & (norm <= 1e-12 * np.maximum(weight, 1e-300))
    if cancelled.any():
        best = np.full(count, -1.0)
        for k in range(3):
            np.maximum.at(best, keys[:, k], double_area)
        for k in range(3):
            hit = cancelled[keys[:, k]] & (double_area == best[keys[:, k]]) & (double_area > 0)
            out[keys[hit, k]] = unit[hit]
    return out


def vertex_normals(V: np.ndarray, F: np.ndarray, *, weighting: str = "uniform", weld_positions: bool = False,
                   welded: np.ndarray | None = None) -> np.ndarray:
    """Vertex normals averaged from the incident faces.

    ``"uniform"`` is the seed's n = (n1 + … + nk) / ‖n1 + … + nk‖ over unit face
    normals; ``"area"`` weights each face normal by the face's area; ``"angle"``
    by the corner angle at the vertex (Thürmer & Wüthrich 1998). With
    ``weld_positions`` the sum runs over every face that touches the vertex's
    *position* (:func:`weld`), so vertices a file split (UV seams, duplicated
    positions) get one normal; otherwise over the faces that index the vertex.

    Fallbacks (finite, never NaN): where the weighted sum cancels (a knife edge,
    ‖sum‖ ≤ 1e-12 × the summed weights) the vertex takes the unit normal of its
    largest incident face; a vertex that no non-degenerate face uses gets the
    zero vector (shading then gives it the ambient term only). ``welded``: :func:`weld` of
    ``V`` when the caller has it already (a mesh's cached topology).

    Returns
    -------
    ndarray, [n, 3] float64
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    unit, double_area, w = _weights(V, F, weighting)
    if not weld_positions:
        return _average(F, len(V), unit, double_area, w)
    ids = weld(V) if welded is None else welded
    return _average(ids[F], int(ids.max()) + 1, unit, double_area, w)[ids]


def edge_angles(V: np.ndarray, F: np.ndarray, keys: np.ndarray | None = None):
    """Edges shared by two faces and the angle between those faces' normals (0° when coplanar).

    Parameters
    ----------
    keys : ndarray, [m, 3] int or None
        The corners' vertex identities (welded ids; default ``F``).

    Returns
    -------
    pairs : ndarray, [e, 2, 2] int64
        Per shared edge, for its two faces: (face, corner of the edge's first vertex) and
        (face, corner of its second), as ``[[f, k_a], [g, l_a]]`` then ``[[f, k_b], [g, l_b]]``.
    angle : ndarray, [e] float64, degrees
        An edge shared by more than two faces links each consecutive pair in a fixed order.
    """
    keys = np.asarray(F if keys is None else keys, dtype=np.int64)
    m = len(keys)
    face = np.repeat(np.arange(m), 3)
    ka = np.tile(np.arange(3), m)
    kb = (ka + 1) % 3
    a, b = keys[face, ka], keys[face, kb]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((face, hi, lo))
    lo, hi, face, ka, kb, a = lo[order], hi[order], face[order], ka[order], kb[order], a[order]
    same = (lo[1:] == lo[:-1]) & (hi[1:] == hi[:-1]) & (lo[1:] != hi[1:])
    i = np.nonzero(same)[0]
    j = i + 1
    # corner of the edge's lower id in each face
    f_lo = np.where(a[i] == lo[i], ka[i], kb[i])
    f_hi = np.where(a[i] == lo[i], kb[i], ka[i])
    g_lo = np.where(a[j] == lo[j], ka[j], kb[j])
    g_hi = np.where(a[j] == lo[j], kb[j], ka[j])
    pairs = np.stack([np.stack([np.stack([face[i], f_lo], -1), np.stack([face[j], g_lo], -1)], 1),
                      np.stack([np.stack([face[i], f_hi], -1), np.stack([face[j], g_hi], -1)], 1)], 1)
    n = face_normals(V, F)
    n1, n2 = n[face[i]], n[face[j]]
    angle = np.degrees(np.arctan2(np.linalg.norm(np.cross(n1, n2), axis=1), np.einsum("ij,ij->i", n1, n2)))
    return pairs, angle


def corner_normals(V: np.ndarray, F: np.ndarray, *, weighting: str = "angle", weld_positions: bool = True,
                   crease_deg: float | None = None, welded: np.ndarray | None = None) -> np.ndarray:
    """Averaged normals per face corner, optionally split at crease edges.

    Without ``crease_deg`` each corner gets its vertex's :func:`vertex_normals`. With it,
    around each vertex (each position, with ``weld_positions``) the incident faces are
    split into groups at edges whose angle (between the two faces' normals, 0° for
    coplanar faces) is not below ``crease_deg``: faces joined through edges below it form
    one group, and each group averages only its own faces (the edge-based rule of DCC
    tools' auto-smooth). A cube with ``crease_deg = 30`` keeps its face normals; a finely
    tessellated sphere, whose edges are all flatter, stays smooth.

    Returns
    -------
    ndarray, [m, 3, 3] float64
        The normal at corner k of face f is ``[f, k]``.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if weld_positions and welded is None:
        welded = weld(V)
    keys = welded[F] if weld_positions else F
    if crease_deg is None:
        return vertex_normals(V, F, weighting=weighting, weld_positions=weld_positions, welded=welded)[F]
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    unit, double_area, w = _weights(V, F, weighting)
    pairs, angle = edge_angles(V, F, keys)
    smooth = pairs[angle < crease_deg]               # [s, 2 (edge ends), 2 (faces), 2 (face, corner)]
    nodes = smooth[..., 0] * 3 + smooth[..., 1]      # corner ids: [s, 2, 2]
    src, dst = nodes[:, :, 0].ravel(), nodes[:, :, 1].ravel()
    m3 = 3 * len(F)
    graph = coo_matrix((np.ones(len(src)), (src, dst)), shape=(m3, m3))
    _, group = connected_components(graph, directed=False)
    group = group.reshape(-1, 3).astype(np.int64)
    return _average(group, int(group.max()) + 1, unit, double_area, w)[group]


def split_by_normals(V: np.ndarray, F: np.ndarray, Nc: np.ndarray):
    """Vertices split so that each carries one normal: one vertex per distinct (vertex, corner normal).

    Parameters
    ----------
    Nc : ndarray, [m, 3, 3] float
        Normal per face corner (:func:`corner_normals`).

    Returns
    -------
    source : ndarray, [n'] int64
        The original vertex of each new vertex (positions are ``V[source]``).
    faces : ndarray, [m, 3] int64
    normals : ndarray, [n', 3] float64
    """
    F = np.asarray(F, dtype=np.int64)
    flat = np.concatenate([F.reshape(-1, 1).view(np.float64), np.asarray(Nc, np.float64).reshape(-1, 3) + 0.0], axis=1)
    _, first, inverse = np.unique(flat.view(np.void(flat.dtype.itemsize * 4)).ravel(),
                                  return_index=True, return_inverse=True)
    source = F.reshape(-1)[first]
    return source, inverse.reshape(-1, 3).astype(np.int64), np.asarray(Nc, np.float64).reshape(-1, 3)[first]


def polygon_flat(V: np.ndarray, F: np.ndarray, polygon: np.ndarray):
    """Per triangle, its source polygon's area centroid and unit Newell normal.

    The Newell normal of a polygon is its vector area, the sum of its fan triangles' halved
    cross products (exact for any polygon: the fan decomposition preserves the vector area).
    The area centroid weights each triangle's centroid by its area signed along that normal
    (exact for planar polygons, including non-convex ones). A polygon with zero vector area
    gets the zero normal and the mean of its triangles' centroids.

    Returns
    -------
    points, normals : ndarray, [m, 3] float64
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    polygon = np.asarray(polygon, dtype=np.int64)
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    cross = 0.5 * cross_rows(p1 - p0, p2 - p0)
    centre = (p0 + p1 + p2) / 3.0
    n_poly = int(polygon.max()) + 1
    area_vec = np.zeros((n_poly, 3))
    np.add.at(area_vec, polygon, cross)
    n, norm = _unit(area_vec)
    a = np.einsum("ij,ij->i", cross, n[polygon])
    total = np.zeros(n_poly)
    np.add.at(total, polygon, a)
    acc = np.zeros((n_poly, 3))
    np.add.at(acc, polygon, a[:, None] * centre)
    count = np.bincount(polygon, minlength=n_poly).astype(np.float64)
    mean = np.zeros((n_poly, 3))
    np.add.at(mean, polygon, centre)
    mean /= np.maximum(count, 1)[:, None]
    ok = np.abs(total) > 0
    points = mean.copy()
    points[ok] = acc[ok] / total[ok, None]
    return points[polygon], n[polygon]


def object_normals(mesh, mode: str, *, weld_positions: bool = True, crease_deg: float | None = None,
                   where: str = "object", welded=None):
    """The vertex normals one object shades with, and the vertices they need.

    ``mode`` is a ``normals`` option: ``"auto"`` (the file's normals when every corner has
    one and no ``crease_deg`` is set, else ``"angle"``), ``"file"`` (falls back to
    ``"angle"`` where the file has none: a warning at scene load), ``"face"`` (faceted:
    every triangle its own three vertices), ``"analytic"``, or a weighting of
    :func:`corner_normals`. Creases split vertices: one per distinct (vertex, normal).
    ``welded``: a function returning :func:`weld` of the mesh's vertices, called only where
    averages over positions are needed (the caller's cached weld, :func:`phongref.meshes.topology`).

    Returns
    -------
    source : ndarray, [n'] int64 or None
        The mesh vertex of each output vertex (None: the mesh's vertices as they are).
    faces : ndarray, [m, 3] int64
    normals : ndarray, [n', 3] float64
    """
    from .errors import SceneError

    V, F = mesh.vertices, mesh.faces
    if mode == "face":
        return F.reshape(-1), np.arange(3 * len(F), dtype=np.int64).reshape(-1, 3), \
            np.repeat(face_normals(V, F), 3, axis=0)
    if mode == "analytic":
        if mesh.analytic is None:
            raise SceneError(f"{where}.normals", "analytic", f"the mesh {mesh.name!r} has no analytic normals "
                             "(only generators know their exact surface); use 'auto'")
        return None, F, mesh.analytic
    if mode in ("auto", "file") and mesh.normals is not None and crease_deg is None:
        return None, F, mesh.normals
    weighting = "angle" if mode in ("auto", "file") else mode
    welded = welded() if welded is not None and weld_positions else None
    if crease_deg is None:
        return None, F, vertex_normals(V, F, weighting=weighting, weld_positions=weld_positions, welded=welded)
    return split_by_normals(V, F, corner_normals(V, F, weighting=weighting, weld_positions=weld_positions,
                                                  crease_deg=crease_deg, welded=welded))


# ---- AD normals ------------------------------------------------------------------

def _ad():
    from ._platform import check_llvm

    check_llvm()
    import drjit.llvm.ad as ad

    return ad


def implicit_normals(f, P: np.ndarray) -> np.ndarray:
    """Unit normals normalize(∇f) of an implicit surface f(p) = 0, by Dr.Jit AD.

    Parameters
    ----------
    f : callable
        ``f(p) -> Float`` written with Dr.Jit operations on an ``Array3f64`` of
        points (use ``p.x``, ``p.y``, ``p.z``).
    P : ndarray, [K, 3] float
        Points (on or near the surface).

    Returns
    -------
    ndarray, [K, 3] float64
        Zero vectors where ∇f = 0 (a singular point: no normal exists).
    """
    import drjit as dr

    ad = _ad()
    P = np.ascontiguousarray(np.asarray(P, dtype=np.float64))
    p = ad.Array3f64(P[:, 0], P[:, 1], P[:, 2])
    dr.enable_grad(p)
    value = f(p)
    if not dr.is_array_v(value):
        raise TypeError(f"f must return a Dr.Jit Float, not {type(value).__name__} "
                        "(use Python floats, not numpy scalars, inside f)")
    dr.backward(value)
    g = np.array(dr.grad(p)).T.reshape(-1, 3)
    return _unit(g)[0]


def _tangents(p, ad, U: np.ndarray, Vp: np.ndarray):
    """(∂p/∂u, ∂p/∂v) as [K, 3] float64 arrays, by forward-mode AD."""
    import drjit as dr

    out = []
    for which in (0, 1):
        u, v = ad.Float64(U), ad.Float64(Vp)
        seed = (u, v)[which]
        dr.enable_grad(seed)
        q = p(u, v)
        q = ad.Array3f64(*q) if isinstance(q, (tuple, list)) else q
        # ClearNone: a component that *is* the parameter (p.y = v) keeps its gradient of 1
        dr.forward(seed, flags=dr.ADFlag.ClearNone)
        out.append(np.array(dr.grad(q)).T.reshape(-1, 3))
    return out


def parametric_normals(p, U: np.ndarray, Vp: np.ndarray, *, step: float = 1e-4,
                       domain=((0.0, 1.0), (0.0, 1.0))) -> np.ndarray:
    """Unit normals normalize(∂p/∂u × ∂p/∂v) of a parametric surface, by Dr.Jit AD.

    Parameters
    ----------
    p : callable
        ``p(u, v)`` returning an ``Array3f64`` (or a tuple of three ``Float64``)
        of the same backend and AD mode as ``u`` and ``v``, written with Dr.Jit ops.
    U, Vp : ndarray, [K] float
        Parameter values.
    step : float
        Only used at degenerate points (see Notes).
    domain : ((u0, u1), (v0, v1))
        The parameter domain; at a degenerate point the step goes towards its centre.

    Returns
    -------
    ndarray, [K, 3] float64
        The order ∂p/∂u × ∂p/∂v fixes the orientation.

    Notes
    -----
    Where the cross product vanishes (a sphere's pole, a cone's apex) the result
    is the limit normal along the degenerate parameter, by L'Hôpital's rule:
    if ∂p/∂u vanishes, ∂p/∂u(u, v + s) ≈ s · ∂²p/∂u∂v, so ∂p/∂u is replaced by
    its value a small step ``step`` into the parameter ``domain`` (only its
    direction matters, which is exact for the usual trigonometric forms), and
    likewise for ∂p/∂v. A point that is still degenerate gets the zero vector.
    """
    ad = _ad()
    U = np.ascontiguousarray(np.asarray(U, dtype=np.float64).ravel())
    Vp = np.ascontiguousarray(np.asarray(Vp, dtype=np.float64).ravel())
    pu, pv = _tangents(p, ad, U, Vp)
    n, norm = _unit(np.cross(pu, pv))
    scale = np.linalg.norm(pu, axis=1) * np.linalg.norm(pv, axis=1)
    bad = norm <= 1e-10 * np.maximum(scale, 1e-300)
    if bad.any():
        idx = np.nonzero(bad)[0]
        (u0, u1), (v0, v1) = domain
        su = np.where(U[idx] <= 0.5 * (u0 + u1), step, -step)
        sv = np.where(Vp[idx] <= 0.5 * (v0 + v1), step, -step)
        lpu, lpv = pu[idx], pv[idx]
        small_u = np.linalg.norm(lpu, axis=1) <= np.linalg.norm(lpv, axis=1)
        # the vanishing tangent, taken a step into the domain along the other parameter
        pu_near = _tangents(p, ad, U[idx], Vp[idx] + sv)[0]
        pv_near = _tangents(p, ad, U[idx] + su, Vp[idx])[1]
        # the limit from inside the domain: the stepped tangent as it is
        cross = np.where(small_u[:, None], np.cross(pu_near, lpv), np.cross(lpu, pv_near))
        n[idx] = _unit(cross)[0]
    return n


def angular_error(A: np.ndarray, B: np.ndarray) -> dict:
    """Angle between two normal fields, in degrees.

    Parameters
    ----------
    A, B : ndarray, [K, 3] float

    Returns
    -------
    dict
        ``max``, ``mean``, ``p50``, ``p95``, ``p99`` (degrees) and ``angles``
        (the [K] per-normal angles). atan2(‖a × b‖, a · b) stays accurate for
        tiny angles, where acos(a · b) does not.
    """
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    ang = np.degrees(np.arctan2(np.linalg.norm(np.cross(A, B), axis=1), np.einsum("ij,ij->i", A, B)))
    return {
        "max": float(ang.max()), "mean": float(ang.mean()),
        "p50": float(np.percentile(ang, 50)), "p95": float(np.percentile(ang, 95)),
        "p99": float(np.percentile(ang, 99)), "angles": ang,
    }
