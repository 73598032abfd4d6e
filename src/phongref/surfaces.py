"""Surfaces from user functions, tessellated into meshes with exact normals.

* :func:`parametric_mesh`: any p(u, v) written with Dr.Jit ops, on a u × v grid, vertex
  normals by :func:`~phongref.normals.parametric_normals` (AD).
* :func:`implicit_mesh`: any f(p) = 0 written with Dr.Jit ops, tessellated with
  scikit-image's marching cubes, vertex normals by :func:`~phongref.normals.implicit_normals`
  (AD) at the vertices.

Both return a :class:`~phongref.meshes.Mesh` whose ``analytic`` normals are those exact
normals, so a scene object made from it can use ``normals = "analytic"``. Scene files reach
the built-in implicit surfaces through ``{ generator = "implicit", surface = "torus" }``.
"""

from __future__ import annotations

import numpy as np

from .meshes import Mesh, validate_mesh
from .normals import face_normals, implicit_normals, parametric_normals

__all__ = ["parametric_mesh", "implicit_mesh", "IMPLICIT_SURFACES"]


def parametric_mesh(p, nu: int, nv: int, *, u_range=(0.0, 1.0), v_range=(0.0, 1.0),
                    wrap_u: bool = False, wrap_v: bool = False, name: str = "parametric") -> Mesh:
    """Tessellate p(u, v) on an ``nu × nv`` grid of quads (two triangles each).

    Parameters
    ----------
    p : callable
        ``p(u, v) -> Array3f64`` (or a tuple of three ``Float64``), Dr.Jit ops.
    nu, nv : int
        Quads along u and v.
    wrap_u, wrap_v : bool
        The surface is closed along u (v): the last column (row) is welded to the first.

    Returns
    -------
    Mesh
        Triangles wound so that their normal agrees with ∂p/∂u × ∂p/∂v.
    """
    if nu < 1 or nv < 1:
        raise ValueError("nu and nv must be >= 1")
    cols, rows = (nu if wrap_u else nu + 1), (nv if wrap_v else nv + 1)
    u = u_range[0] + (u_range[1] - u_range[0]) * np.arange(cols) / nu
    v = v_range[0] + (v_range[1] - v_range[0]) * np.arange(rows) / nv
    U, V = np.meshgrid(u, v)
    U, V = U.ravel(), V.ravel()
    points = _evaluate(p, U, V)
    normals = parametric_normals(p, U, V, domain=(u_range, v_range))
    faces = []
    for r in range(nv):
        for c in range(nu):
            a, b = r * cols + c, r * cols + (c + 1) % cols
            d, e = ((r + 1) % rows) * cols + (c + 1) % cols, ((r + 1) % rows) * cols + c
            faces += [(a, b, d), (a, d, e)]
    F = np.array(faces, dtype=np.int64)
    # drop triangles that collapsed to a point or an edge (at poles), keep the rest
    keep = np.linalg.norm(np.cross(points[F[:, 1]] - points[F[:, 0]], points[F[:, 2]] - points[F[:, 0]]), axis=1) > 1e-14
    return validate_mesh(Mesh(points, F[keep], None, normals, name))


def _evaluate(p, U, V) -> np.ndarray:
    import drjit.llvm.ad as ad

    from ._platform import check_llvm

    check_llvm()
    q = p(ad.Float64(U), ad.Float64(V))
    q = ad.Array3f64(*q) if isinstance(q, (tuple, list)) else q
    return np.array(q).T.reshape(-1, 3).astype(np.float64)


def implicit_mesh(f, bounds, resolution: int = 64, *, name: str = "implicit") -> Mesh:
    """Tessellate f(p) = 0 inside ``bounds`` with marching cubes; exact normals by AD.

    Parameters
    ----------
    f : callable
        ``f(p) -> Float`` on an ``Array3f64``, negative inside, positive outside.
    bounds : ((x0, y0, z0), (x1, y1, z1))
    resolution : int
        Grid samples per axis.

    Returns
    -------
    Mesh
        Faces oriented outward (along ∇f).
    """
    import drjit.llvm.ad as ad
    from skimage.measure import marching_cubes

    lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
    axes = [np.linspace(lo[k], hi[k], resolution) for k in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    values = np.array(f(ad.Array3f64(X.ravel(), Y.ravel(), Z.ravel()))).reshape(X.shape)
    spacing = tuple((hi - lo) / (resolution - 1))
    verts, faces, _, _ = marching_cubes(values, level=0.0, spacing=spacing)
    verts = verts + lo
    normals = implicit_normals(f, verts)
    faces = faces.astype(np.int64)
    # orient every face along the gradient (outward for f < 0 inside)
    fn = face_normals(verts, faces)
    flip = np.einsum("ij,ij->i", fn, normals[faces].sum(axis=1)) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return validate_mesh(Mesh(verts, faces, None, normals, name))


def _sphere(p):
    return p.x * p.x + p.y * p.y + p.z * p.z - 1.0


def _torus(p, major=1.0, minor=0.4):
    import drjit as dr

    q = dr.sqrt(p.x * p.x + p.z * p.z) - major
    return q * q + p.y * p.y - minor * minor


#: Built-in implicit surfaces for scene files: name -> (f, bounds).
IMPLICIT_SURFACES = {
    "sphere": (_sphere, ((-1.2, -1.2, -1.2), (1.2, 1.2, 1.2))),
    "torus": (_torus, ((-1.5, -0.5, -1.5), (1.5, 0.5, 1.5))),
}
