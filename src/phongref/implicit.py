"""Implicit surfaces f(p) = 0 tessellated into arrays, and the built-in ones.

Contract
--------
:func:`tessellate` samples f on a grid inside ``bounds``, runs scikit-image's marching cubes
and returns plain arrays — positions, outward-wound triangles and the exact unit normals
(∇f by Dr.Jit's AD, :func:`~phongref.normals.implicit_normals`) at the vertices; no
:class:`~phongref.meshes.Mesh`. :data:`IMPLICIT_SURFACES` are the surfaces a scene file names
(``{ generator = "implicit", surface = "torus" }``). Both sit below mesh reading: the
``implicit`` generator of :mod:`phongref.meshes` and :func:`phongref.surfaces.implicit_mesh`
(the same arrays as a validated Mesh) use them. Dr.Jit and scikit-image load only when a
surface is tessellated.
"""

from __future__ import annotations

import numpy as np

from .normals import face_normals, implicit_normals

__all__ = ["tessellate", "IMPLICIT_SURFACES"]


def tessellate(f, bounds, resolution: int = 64) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """f(p) = 0 inside ``bounds`` by marching cubes on ``resolution`` samples per axis.

    Parameters
    ----------
    f : callable
        ``f(p) -> Float`` on an ``Array3f64``, negative inside, positive outside.
    bounds : ((x0, y0, z0), (x1, y1, z1))
    resolution : int
        Grid samples per axis.

    Returns
    -------
    vertices : ndarray, [n, 3] float64
    faces : ndarray, [m, 3] int64
        Oriented outward (along ∇f).
    normals : ndarray, [n, 3] float64
        The exact unit normals at the vertices.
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
    return verts, faces, normals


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
