"""Face orientation: :func:`winding` measures how a mesh's faces are wound (measured on the
mesh welded by position), :func:`orient_outward` makes them consistent and outward."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .mesh import Mesh

__all__ = ["Winding", "winding", "orient_outward"]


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

    from ..normals import weld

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

