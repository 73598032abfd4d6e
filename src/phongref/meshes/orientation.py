"""Face orientation: :func:`winding` measures how a mesh's faces are wound (measured on the
mesh welded by position), :func:`orient_outward` makes them consistent and outward.

Both read the mesh's :func:`topology`: welded position ids and one sorted pass over its
undirected edges, computed once per mesh and cached with it (a mesh is immutable; the cache
holds it weakly). A closed, consistently wound mesh — the common case — costs one
``np.sort`` of its edge keys; only a mesh with an edge whose two faces run it the same way
pays for the face graph (connected components of the faces doubled by orientation, scipy).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, replace

import numpy as np

from ..normals import cross_rows, weld
from ..progress import step
from .mesh import Mesh

__all__ = ["Winding", "Topology", "topology", "winding", "orient_outward"]


@dataclass(frozen=True)
class Winding:
    """How a mesh's faces are oriented, measured on the mesh welded by position.

    Attributes
    ----------
    disagree : int
        Faces whose winding disagrees with the majority of their connected piece (faces
        joined through edges shared by exactly two faces). A piece no winding makes
        consistent (a Möbius strip) counts the edges its faces run the same way.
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


@dataclass(frozen=True, eq=False)
class Topology:
    """A mesh's connectivity after welding by position.

    Attributes
    ----------
    welded : ndarray, [n] int64
        Each vertex's position id (:func:`phongref.normals.weld`).
    positions : int
        Distinct positions.
    closed : bool
        Every undirected edge is shared by exactly two faces.
    consistent : bool
        Every edge shared by exactly two faces is run in opposite directions by them.
    """

    welded: np.ndarray
    positions: int
    closed: bool
    consistent: bool


_TOPOLOGY: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_PIECES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_WINDING: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _edge_keys(welded: np.ndarray, positions: int, faces: np.ndarray):
    """Per half-edge (face f's corner k to corner k+1, index 3f + k): its undirected key and
    whether it runs from the lower position id to the higher."""
    ids = welded.astype(np.int32) if positions < 2 ** 31 else welded  # half the memory traffic
    K = ids[faces]
    a, b = K.reshape(-1), np.roll(K, -1, axis=1).reshape(-1)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo.astype(np.int64)
    key *= positions
    key += hi
    return key, a < b, lo == hi


#: Exact normals at one position further apart than this (degrees) make an edge of the surface.
SHARP_DEG = 1.0
_SHARP: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def sharp_edges(mesh: Mesh) -> bool:
    """Whether ``mesh``'s exact normals (``Mesh.analytic``: a generator's) differ by more than
    :data:`SHARP_DEG` between vertices at one position — a cube's edges, a cone's apex: there an
    average over the position rounds off what the surface has (cached per mesh; False without them)."""
    got = _SHARP.get(mesh)
    if got is None:
        got = False
        if mesh.analytic is not None and len(mesh.vertices):
            welded = topology(mesh).welded
            n = np.asarray(mesh.analytic, dtype=np.float64)
            first = np.full(int(welded.max()) + 1, -1, dtype=np.int64)
            first[welded[::-1]] = np.arange(len(welded) - 1, -1, -1)  # each position's first vertex
            m = n[first[welded]]  # the normal of the first vertex at each vertex's position
            cos = np.einsum("ij,ij->i", n, m)
            got = bool((cos < np.cos(np.radians(SHARP_DEG)) * np.linalg.norm(n, axis=1) * np.linalg.norm(m, axis=1)).any())
        _SHARP[mesh] = got
    return got


def topology(mesh: Mesh) -> Topology:
    """``mesh``'s :class:`Topology` (cached per mesh)."""
    got = _TOPOLOGY.get(mesh)
    if got is not None:
        return got
    welded = weld(mesh.vertices)
    positions = int(welded.max()) + 1
    key, up, _ = _edge_keys(welded, positions, mesh.faces)
    key <<= 1
    key |= up
    del up
    key.sort()
    # closed and consistent: every key in exactly one pair (lower → higher, higher → lower)
    even, odd = key[0::2], key[1::2]
    tight = len(key) % 2 == 0 and bool((even & 1 == 0).all()) and bool((odd == even + 1).all()) \
        and bool((even[1:] > odd[:-1]).all())
    if tight:
        got = Topology(welded, positions, True, True)
    else:
        u = key >> 1
        new = np.empty(len(u), dtype=bool)
        new[0] = True
        np.not_equal(u[1:], u[:-1], out=new[1:])
        start = np.flatnonzero(new)
        size = np.diff(np.append(start, len(u)))
        pair = start[size == 2]
        got = Topology(welded, positions, bool((size == 2).all()), bool(((key[pair] ^ key[pair + 1]) & 1).all()))
    _TOPOLOGY[mesh] = got
    return got


def _pieces(mesh: Mesh):
    """Per face: its piece (faces joined through edges shared by exactly two faces), whether it is
    wound against its piece's reference side, and per piece whether it is orientable and tight
    (none of its faces touches a boundary or non-manifold edge)."""
    got = _PIECES.get(mesh)
    if got is not None:
        return got
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    top = topology(mesh)
    m = len(mesh.faces)
    key, up, degenerate = _edge_keys(top.welded, top.positions, mesh.faces)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    new = np.concatenate([[True], sorted_key[1:] != sorted_key[:-1]])
    start = np.flatnonzero(new)
    size = np.diff(np.append(start, len(key)))
    loose = np.zeros(m, dtype=bool)  # faces on a boundary or non-manifold edge
    loose[order[np.repeat(size != 2, size)] // 3] = True
    two = start[size == 2]
    h1, h2 = order[two], order[two + 1]
    keep = ~degenerate[h1]
    h1, h2 = h1[keep], h2[keep]
    f1, f2 = h1 // 3, h2 // 3
    same = up[h1] == up[h2]  # both faces run the edge the same way: one of them is flipped
    # faces doubled by orientation: (f, 0) is f as wound, (f, 1) f flipped
    src = np.concatenate([f1, f1 + m])
    dst = np.concatenate([np.where(same, f2 + m, f2), np.where(same, f2, f2 + m)])
    graph = coo_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(2 * m, 2 * m))
    _, label = connected_components(graph, directed=False)
    c0, c1 = label[:m], label[m:]
    piece = np.minimum(c0, c1)
    flipped = c0 > c1  # on the side of its piece that does not hold the piece's lowest label
    pieces = np.unique(piece, return_inverse=True)[1].ravel()
    count = int(pieces.max()) + 1 if m else 0
    orientable = np.bincount(pieces, weights=(c0 == c1), minlength=count) == 0
    tight = np.bincount(pieces, weights=loose, minlength=count) == 0
    bad_edges = np.bincount(pieces[f1[same]], minlength=count)  # edges run the same way, per piece
    got = (pieces, flipped, orientable, tight, bad_edges)
    _PIECES[mesh] = got
    return got


def _volume(V: np.ndarray, F: np.ndarray, which=None) -> np.ndarray:
    """Signed volume contribution p0 · (p1 × p2) / 6 of each face (of ``which`` faces)."""
    F = F if which is None else F[which]
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return np.einsum("ij,ij->i", p0, cross_rows(p1, p2)) / 6.0


def winding(mesh: Mesh) -> Winding:
    """Measure ``mesh``'s orientation (see :class:`Winding`); cached per mesh."""
    got = _WINDING.get(mesh)
    if got is not None:
        return got
    with step("checks", f"winding of {mesh.name} ({len(mesh.faces)} faces)"):
        top = topology(mesh)
        disagree = 0
        if not top.consistent:
            pieces, flipped, orientable, _, bad_edges = _pieces(mesh)
            size = np.bincount(pieces)
            flip = np.bincount(pieces, weights=flipped, minlength=len(size)).astype(np.int64)
            disagree = int(np.where(orientable, np.minimum(flip, size - flip), bad_edges).sum())
        got = Winding(disagree, top.closed, float(_volume(mesh.vertices, mesh.faces).sum()))
    _WINDING[mesh] = got
    return got


def repeated_faces(mesh: Mesh) -> int:
    """How many faces of ``mesh`` repeat another face's corner positions (welded, in any order):
    a duplicated face, which no orientation makes consistent (its copies share every edge)."""
    if len(mesh.faces) < 2:
        return 0
    corners = np.sort(topology(mesh).welded[mesh.faces], axis=1)
    return int(len(corners) - len(np.unique(corners, axis=0)))


_FLAT: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
#: Faces measured at once by :func:`zero_area_faces` (its temporaries: about 150 bytes a face; 0.18 s
#: for 5.2 M faces here).
FLAT_CHUNK = 1 << 18


def zero_area_count(V: np.ndarray, F: np.ndarray) -> int:
    """How many triangles ``F`` (indices into the positions ``V``) have zero area: collinear or
    repeated corners, a cross product of exactly zero."""
    X, Y, Z = (np.ascontiguousarray(V[:, k]) for k in range(3))
    count = 0
    for start in range(0, len(F), FLAT_CHUNK):  # in chunks: a scan's temporaries stay small
        i0, i1, i2 = F[start:start + FLAT_CHUNK].T
        x0, y0, z0 = X[i0], Y[i0], Z[i0]
        ux, uy, uz = X[i1] - x0, Y[i1] - y0, Z[i1] - z0
        vx, vy, vz = X[i2] - x0, Y[i2] - y0, Z[i2] - z0
        # the cross product's components are zero exactly where their two products are equal
        count += int(np.count_nonzero((uy * vz == uz * vy) & (uz * vx == ux * vz) & (ux * vy == uy * vx)))
    return count


def zero_area_faces(mesh: Mesh) -> int:
    """:func:`zero_area_count` of ``mesh``'s faces (they draw nothing), cached per mesh."""
    got = _FLAT.get(mesh)
    if got is None:
        got = _FLAT[mesh] = zero_area_count(mesh.vertices, mesh.faces)
    return got


def orient_outward(mesh: Mesh) -> Mesh:
    """``mesh`` with consistent, outward winding, measured on the mesh welded by position: each
    piece's faces are turned to its majority winding (ties: the side of its first face), then
    each tight piece (a closed body, at least 4 faces) with a negative signed volume is turned
    inside out. Per-face data (polygons, materials) and vertex normals stay as they are."""
    pieces, flipped, orientable, tight, _ = _pieces(mesh)
    count = len(tight)
    size = np.bincount(pieces, minlength=count)
    flip_count = np.bincount(pieces, weights=flipped, minlength=count)
    first_flipped = flipped[np.unique(pieces, return_index=True)[1]]
    # turn the minority side; on a tie, the side the piece's first face is not on
    turn_side = np.where(2 * flip_count == size, ~first_flipped, 2 * flip_count < size)
    flip = np.where(orientable[pieces], flipped == turn_side[pieces], False)
    F = mesh.faces.copy()
    F[flip] = F[flip][:, [0, 2, 1]]
    volume = np.bincount(pieces, weights=_volume(mesh.vertices, F), minlength=count)
    inverted = tight & orientable & (size >= 4) & (volume < 0)
    flip2 = inverted[pieces]
    F[flip2] = F[flip2][:, [0, 2, 1]]
    if not (flip | flip2).any():
        return mesh
    return replace(mesh, faces=F)
