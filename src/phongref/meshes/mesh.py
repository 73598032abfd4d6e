"""The :class:`Mesh` noun and :func:`validate_mesh`, the check every mesh passes before it
reaches the renderer: finite vertices and normals, ``(m, 3)`` integer faces with indices in
range, at least one face. Generators that know their surface exactly also return its exact
(``analytic``) vertex normals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SceneError
from ..scene import MAX_MAGNITUDE

__all__ = ["Mesh", "validate_mesh"]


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
    notes: tuple = field(default=(), compare=False)  # what loading it noticed: not what it is
    mtl: bool = False


def _finite_rows(where: str, array: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(array).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise SceneError(f"{where}.{what}[{i}]", array[i].tolist(), "must be finite (no NaN or Inf)")


def validate_mesh(mesh: Mesh, where: str = "mesh") -> Mesh:
    """Check a mesh and return a copy with contiguous float64/int64 arrays.

    File normals of extreme length (beyond 1e±100 in their largest component) are rescaled
    to a largest component of 1: the same directions, whose norm can be taken.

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
    if np.abs(V).max() > MAX_MAGNITUDE:
        i = int(np.argmax(np.abs(V).max(axis=1)))
        # MAX_MAGNITUDE, spelled as this message always has (check_number's says ±1e+18)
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
        if what == "normals":  # a file's directions may have any finite length: keep each one's
            big = np.abs(N).max(axis=1)  # length where its norm neither overflows nor underflows (1e308 did)
            odd = (big > 1e100) | ((big > 0) & (big < 1e-100))
            if odd.any():
                N = N.copy()  # (never the caller's array)
                N[odd] /= big[odd, None]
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

