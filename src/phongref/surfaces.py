"""Surfaces from user functions, tessellated into meshes with exact normals.

* :func:`parametric_mesh`: any p(u, v) written with Dr.Jit ops, on a u × v grid, vertex
  normals by :func:`~phongref.normals.parametric_normals` (AD).
* :func:`implicit_mesh`: any f(p) = 0 written with Dr.Jit ops, tessellated with
  scikit-image's marching cubes, vertex normals by :func:`~phongref.normals.implicit_normals`
  (AD) at the vertices.

Both return a :class:`~phongref.meshes.Mesh` whose ``analytic`` normals are those exact
normals, so a scene object made from it can use ``normals = "analytic"``. Scene files reach
the built-in implicit surfaces (:data:`~phongref.implicit.IMPLICIT_SURFACES`) through
``{ generator = "implicit", surface = "torus" }``. This module sits above mesh reading (it
builds Meshes); the tessellation the ``implicit`` generator needs is :mod:`phongref.implicit`.
"""

from __future__ import annotations

import numpy as np

from .implicit import IMPLICIT_SURFACES, tessellate  # IMPLICIT_SURFACES re-exported (implicit.py owns it)
from .meshes import Mesh, validate_mesh
from .normals import parametric_normals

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

    ``f``, ``bounds`` and ``resolution`` as :func:`phongref.implicit.tessellate`, which makes the
    arrays; returns them as a validated :class:`~phongref.meshes.Mesh` (faces oriented outward,
    along ∇f; the exact normals as its ``analytic`` normals).
    """
    verts, faces, normals = tessellate(f, bounds, resolution)
    return validate_mesh(Mesh(verts, faces, None, normals, name))
