"""Meshes: generators' winding, files (normals kept), and mesh validation."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import phongref
from phongref import SceneError, SceneObject
from phongref.meshes import GENERATORS, Mesh, generate, load_mesh_file, validate_mesh
from phongref.normals import face_normals

from conftest import make_scene


@pytest.mark.parametrize("name", [*GENERATORS, "cone"])
def test01_generators_wind_ccw_outward(name):
    m = generate({"generator": name})
    fn = face_normals(m.vertices, m.faces)
    corner = m.analytic[m.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", fn, corner) > 0.5)
    assert np.allclose(np.linalg.norm(m.analytic, axis=1), 1.0)


def test02_face_orientation_agrees_with_trimesh():
    m = generate({"generator": "torus", "rows": 6, "cols": 9})
    tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
    assert np.allclose(face_normals(m.vertices, m.faces), tm.face_normals, atol=1e-12)


@pytest.mark.parametrize("ext", ["ply", "obj", "off", "stl", "glb"])
def test03_files_round_trip(tmp_path, ext):
    tm = trimesh.creation.icosphere(subdivisions=1)
    normals = np.array(tm.vertex_normals)
    path = tmp_path / f"m.{ext}"
    kwargs = {"ply": {"vertex_normal": True}, "obj": {"include_normals": True}}.get(ext, {})
    tm.export(path, **kwargs)
    mesh = load_mesh_file(path)
    assert len(mesh.faces) == 80
    if ext in ("ply", "obj"):
        assert mesh.normals is not None and np.allclose(np.linalg.norm(mesh.normals, axis=1), 1, atol=1e-5)
    if ext == "ply":
        assert np.allclose(mesh.normals, normals, atol=1e-6)
    scene = make_scene(objects=(SceneObject(mesh=str(path), normals="file" if ext in ("ply", "obj") else "uniform"),))
    assert (phongref.render(scene) > 0).any()


def test04_file_normals_missing_warn_and_fall_back_to_angle_weights(tmp_path):
    path = tmp_path / "m.stl"
    trimesh.creation.icosphere(subdivisions=1).export(path)
    with pytest.warns(phongref.SceneWarning, match="stores no vertex normals; angle-weighted averages"):
        img = phongref.render(make_scene(objects=(SceneObject(mesh=str(path), normals="file"),)))
    assert np.array_equal(img, phongref.render(make_scene(objects=(SceneObject(mesh=str(path), normals="angle"),))))
    with pytest.raises(SceneError, match="has no analytic normals") as info:
        phongref.render(make_scene(objects=(SceneObject(mesh=str(path), normals="analytic"),)))
    assert info.value.field == "objects[0].normals"


def test05_unreadable_file(tmp_path):
    path = tmp_path / "junk.ply"
    path.write_bytes(b"ply\nthis is not a mesh\n")
    with pytest.raises(SceneError, match="cannot be read|no triangles"):
        load_mesh_file(path)
    with pytest.raises(SceneError, match="unsupported mesh format"):
        (tmp_path / "x.abc").write_text("x")
        load_mesh_file(tmp_path / "x.abc")


V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)


@pytest.mark.parametrize("mesh, field", [
    (Mesh(np.array([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]])), "mesh.vertices[1]"),
    (Mesh(V, np.array([[0, 1, 3]])), "mesh.faces[0]"),
    (Mesh(V, np.array([[0, -1, 2]])), "mesh.faces[0]"),
    (Mesh(V, np.array([[0, 1, 2, 0]])), "mesh.faces"),
    (Mesh(V, np.zeros((0, 3), int)), "mesh.faces"),
    (Mesh(V, np.array([[0, 1, 2]]), np.array([[0, 0, 1], [0, 0, np.inf], [0, 0, 1]])), "mesh.normals[1]"),
    (Mesh(V, np.array([[0, 1, 2]]), np.zeros((2, 3))), "mesh.normals"),
])
def test06_validation(mesh, field):
    with pytest.raises(SceneError) as info:
        validate_mesh(mesh)
    assert info.value.field == field


@pytest.mark.parametrize("subdivisions", [0, 1, 3])
def test07_icosphere_is_closed_and_samples_trimeshs_surface(subdivisions):
    """phongref's own icosphere (no trimesh needed): 20·4^s faces, every edge shared by exactly two
    faces in opposite directions (closed, consistently wound), CCW outward, and the same vertices
    and triangles as trimesh's icosphere."""
    m = generate({"generator": "icosphere", "subdivisions": subdivisions, "radius": 2.0})
    V, F = m.vertices, m.faces
    assert len(F) == 20 * 4 ** subdivisions and len(V) == 10 * 4 ** subdivisions + 2
    assert np.allclose(np.linalg.norm(V, axis=1), 2.0)
    directed = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    assert len({tuple(e) for e in directed}) == len(directed)  # no directed edge twice
    assert {tuple(e) for e in directed} == {tuple(e) for e in directed[:, ::-1]}  # each one's reverse is there
    assert np.all(np.einsum("ij,ij->i", face_normals(V, F), V[F].mean(axis=1)) > 0)
    tm = trimesh.creation.icosphere(subdivisions=subdivisions, radius=2.0)
    key = lambda P: {tuple(p) for p in np.round(P, 9)}  # noqa: E731
    assert key(V) == key(tm.vertices)
    tris = lambda P, T: {frozenset(map(tuple, np.round(P[t], 9))) for t in T}  # noqa: E731
    assert tris(V, F) == tris(tm.vertices, tm.faces)


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.integers(0, 2 ** 31 - 1), st.integers(1, 40), st.integers(0, 10))
def test08_zero_area_faces_counts_what_the_cross_product_says(seed, faces, flat):
    """:func:`~phongref.meshes.zero_area_faces` (products compared, in chunks) counts exactly the faces
    whose cross product is zero: random faces, ``flat`` of them made collinear or given a repeated corner,
    a chunk smaller than the mesh."""
    from phongref.meshes import Mesh, zero_area_faces
    from phongref.meshes import orientation

    rng = np.random.default_rng(seed)
    V = rng.integers(-4, 5, size=(3 * faces + 3 * flat, 3)).astype(np.float64) * 0.25
    F = rng.integers(0, len(V), size=(faces + flat, 3))
    for k in range(flat):  # collinear (c = a + 2(b − a)) or a repeated corner
        a, b, c = F[faces + k]
        if k % 2:
            V[c] = V[a] + 2.0 * (V[b] - V[a])
        else:
            F[faces + k, 2] = a
    want = int(np.count_nonzero(~np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]).any(axis=1)))
    old = orientation.FLAT_CHUNK
    try:
        orientation.FLAT_CHUNK = 7
        assert zero_area_faces(Mesh(V, F)) == want >= 0
    finally:
        orientation.FLAT_CHUNK = old
