"""Normals against closed forms: plane, averaged, implicit (∇f) and parametric (∂p/∂u × ∂p/∂v)."""

from __future__ import annotations

import drjit as dr
import numpy as np
import pytest
import trimesh

from phongref.meshes import Mesh, generate
from phongref.normals import (angular_error, corner_normals, edge_angles, face_normals, implicit_normals, object_normals,
                              parametric_normals, polygon_flat, split_by_normals, vertex_normals, weld)
from phongref.surfaces import implicit_mesh, parametric_mesh

RNG = np.random.default_rng(7)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ---- implicit ----------------------------------------------------------------------

def test01_implicit_sphere_plane_torus():
    P = _unit(RNG.normal(size=(500, 3))) * 1.7
    sphere = implicit_normals(lambda p: dr.dot(p, p) - 1.7**2, P)
    assert angular_error(sphere, _unit(P))["max"] < 0.01

    n, p0 = _unit(np.array([0.3, -0.5, 0.8])), np.array([0.2, 0.1, -0.4])
    a, b, c = map(float, n)
    Q = RNG.normal(size=(100, 3))
    plane = implicit_normals(lambda p: a * (p.x - p0[0]) + b * (p.y - p0[1]) + c * (p.z - p0[2]), Q)
    assert angular_error(plane, np.tile(n, (100, 1)))["max"] < 0.01

    R, r = 1.0, 0.35
    th, ph = RNG.uniform(0, 2 * np.pi, 300), RNG.uniform(0, 2 * np.pi, 300)
    exact = np.stack([np.cos(ph) * np.sin(th), np.sin(ph), np.cos(ph) * np.cos(th)], -1)
    T = np.stack([R * np.sin(th), np.zeros_like(th), R * np.cos(th)], -1) + r * exact
    torus = implicit_normals(lambda p: (dr.sqrt(p.x * p.x + p.z * p.z) - R) ** 2 + p.y * p.y - r * r, T)
    assert angular_error(torus, exact)["max"] < 0.01


def test02_singular_gradient_is_zero_not_nan():
    out = implicit_normals(lambda p: dr.dot(p, p), np.zeros((2, 3)))
    assert np.array_equal(out, np.zeros((2, 3)))
    with pytest.raises(TypeError, match="numpy scalars"):
        implicit_normals(lambda p: np.float64(2.0) * p.x, np.zeros((2, 3)))


# ---- parametric ------------------------------------------------------------------------

def _sphere(u, v):
    th, ph = 2 * dr.pi * u, dr.pi * v
    return dr.llvm.ad.Array3f64(dr.sin(ph) * dr.sin(th), -dr.cos(ph), dr.sin(ph) * dr.cos(th))


def _torus(u, v, R=1.0, r=0.35):
    th, ph = 2 * dr.pi * u, 2 * dr.pi * v
    return (dr.sin(th) * (R + r * dr.cos(ph)), r * dr.sin(ph), dr.cos(th) * (R + r * dr.cos(ph)))


def test03_parametric_sphere_and_torus():
    U, V = RNG.uniform(0, 1, 400), RNG.uniform(0.01, 0.99, 400)
    th, ph = 2 * np.pi * U, np.pi * V
    exact = np.stack([np.sin(ph) * np.sin(th), -np.cos(ph), np.sin(ph) * np.cos(th)], -1)
    assert angular_error(parametric_normals(_sphere, U, V), exact)["max"] < 0.01
    th, ph = 2 * np.pi * U, 2 * np.pi * V
    exact = np.stack([np.cos(ph) * np.sin(th), np.sin(ph), np.cos(ph) * np.cos(th)], -1)
    assert angular_error(parametric_normals(_torus, U, V), exact)["max"] < 0.01


def test04_poles_and_apex_are_finite_unit_limits():
    U = np.linspace(0, 1, 9)
    for v, pole in ((0.0, [0, -1, 0]), (1.0, [0, 1, 0])):
        n = parametric_normals(_sphere, U, np.full(9, v))
        assert np.isfinite(n).all() and np.allclose(np.linalg.norm(n, axis=1), 1)
        assert angular_error(n, np.tile(pole, (9, 1)))["max"] < 0.01

    def cone(u, v):  # radius 1 at v = 0 to the apex at v = 1, height 1
        th = 2 * dr.pi * u
        return ((1 - v) * dr.sin(th), v, (1 - v) * dr.cos(th))

    n = parametric_normals(cone, U, np.ones(9))
    th = 2 * np.pi * U
    exact = _unit(np.stack([np.sin(th), np.ones_like(th), np.cos(th)], -1))  # the ruling's normal at the apex
    assert np.isfinite(n).all() and angular_error(n, exact)["max"] < 0.01


def test05_orientation_follows_the_order_of_the_cross_product():
    U, V = RNG.uniform(0, 1, 50), RNG.uniform(0.1, 0.9, 50)
    swapped = parametric_normals(lambda u, v: _sphere(v, u), V, U)
    assert angular_error(-swapped, parametric_normals(_sphere, U, V))["max"] < 1e-6


def test06_ad_agrees_with_central_differences():
    def f(p):
        return dr.sin(p.x) * p.y + dr.exp(0.3 * p.z) * p.x * p.x - dr.cos(p.y * p.z)

    def f_np(P):
        x, y, z = P.T
        return np.sin(x) * y + np.exp(0.3 * z) * x * x - np.cos(y * z)

    P = RNG.normal(size=(200, 3))
    h = 1e-5
    g = np.stack([(f_np(P + h * e) - f_np(P - h * e)) / (2 * h) for e in np.eye(3)], -1)
    assert angular_error(implicit_normals(f, P), _unit(g))["max"] < 1e-4


# ---- averaged vertex normals ------------------------------------------------------------

def _independent(V, F, weighting):
    """A loop over vertices, written separately from phongref.normals."""
    out = np.zeros_like(V)
    for i in range(len(V)):
        s = np.zeros(3)
        for f in F:
            if i not in f:
                continue
            k = list(f).index(i)
            a, b, c = V[f[k]], V[f[(k + 1) % 3]], V[f[(k + 2) % 3]]
            cross = np.cross(V[f[1]] - V[f[0]], V[f[2]] - V[f[0]])
            unit = cross / np.linalg.norm(cross)
            if weighting == "uniform":
                s += unit
            elif weighting == "area":
                s += 0.5 * np.linalg.norm(cross) * unit
            else:
                e1, e2 = b - a, c - a
                s += np.arccos(np.dot(e1, e2) / np.linalg.norm(e1) / np.linalg.norm(e2)) * unit
        out[i] = s / np.linalg.norm(s)
    return out


@pytest.mark.parametrize("weighting", ["uniform", "area", "angle"])
def test07_vertex_normals_match_an_independent_computation(weighting):
    m = trimesh.creation.icosphere(subdivisions=1)
    V = np.array(m.vertices) * [1.0, 0.6, 1.3] + RNG.normal(scale=0.02, size=m.vertices.shape)
    F = np.array(m.faces)
    assert np.allclose(vertex_normals(V, F, weighting=weighting), _independent(V, F, weighting), atol=1e-12)


def test08_weightings_differ_and_fallbacks_are_finite():
    m = trimesh.creation.icosphere(subdivisions=1)
    V = np.array(m.vertices) * [1.0, 0.6, 1.3]
    F = np.array(m.faces)
    u, a = vertex_normals(V, F, weighting="uniform"), vertex_normals(V, F, weighting="area")
    assert angular_error(u, a)["max"] > 0.1
    # a knife edge: two triangles back to back cancel; an unused vertex
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], float)
    F = np.array([[0, 1, 2], [0, 2, 1]])
    for w in ("uniform", "area", "angle"):
        n = vertex_normals(V, F, weighting=w)
        assert np.isfinite(n).all()
        assert np.allclose(np.abs(n[:3, 2]), 1) and np.array_equal(n[3], [0, 0, 0])


def test09_face_normals_match_trimesh():
    m = trimesh.creation.icosphere(subdivisions=2)
    assert np.allclose(face_normals(m.vertices, m.faces), m.face_normals, atol=1e-12)


# ---- surfaces ---------------------------------------------------------------------------

def test10_parametric_and_implicit_meshes():
    torus = parametric_mesh(_torus, 24, 12, wrap_u=True, wrap_v=True)
    assert len(torus.faces) == 2 * 24 * 12
    assert np.all(np.einsum("ij,ij->i", face_normals(torus.vertices, torus.faces),
                            torus.analytic[torus.faces].mean(1)) > 0.9)
    sphere = implicit_mesh(lambda p: dr.dot(p, p) - 1.0, ((-1.2,) * 3, (1.2,) * 3), resolution=24)
    assert np.allclose(np.linalg.norm(sphere.vertices, axis=1), 1, atol=0.02)
    assert angular_error(sphere.analytic, _unit(sphere.vertices))["max"] < 0.01
    fn = face_normals(sphere.vertices, sphere.faces)
    assert np.all(np.einsum("ij,ij->i", fn, sphere.vertices[sphere.faces].mean(1)) > 0)
    gen = generate({"generator": "implicit", "surface": "torus", "resolution": 32})
    assert len(gen.faces) > 500 and gen.analytic is not None


# ---- welding, creases, polygons --------------------------------------------------------

def _seamed_sphere():
    """An icosphere cut along a seam: faces with centroid x > 0 get their own copies of their vertices."""
    tm = trimesh.creation.icosphere(subdivisions=3)
    V, F = np.array(tm.vertices), np.array(tm.faces)
    east = V[F].mean(axis=1)[:, 0] > 0
    used = np.unique(F[east])
    copy = np.full(len(V), -1)
    copy[used] = len(V) + np.arange(len(used))
    F2 = F.copy()
    F2[east] = copy[F[east]]
    V2 = np.vstack([V, V[used]])
    return V, F, V2, F2, np.concatenate([np.arange(len(V)), used])


@pytest.mark.parametrize("weighting", ["uniform", "area", "angle"])
def test11_averaging_across_a_uv_seam_equals_the_welded_mesh(weighting):
    V, F, V2, F2, source = _seamed_sphere()
    # trimesh sees the seam (open as stored) and welds it shut (merge_vertices on process)
    assert not trimesh.Trimesh(V2, F2, process=False).is_watertight and trimesh.Trimesh(V2, F2).is_watertight
    welded = vertex_normals(V, F, weighting=weighting)[source]
    assert np.array_equal(vertex_normals(V2, F2, weighting=weighting, weld_positions=True), welded)
    seam = angular_error(vertex_normals(V2, F2, weighting=weighting), welded)
    assert seam["max"] > 1.0  # without welding the seam copies see only their side's faces


def test12_weld_is_exact_position_equality():
    V = np.array([[0, 0, 0], [-0.0, 0, 0], [1e-300, 0, 0], [0, 0, 0]], float)
    assert weld(V).tolist() == [0, 0, 1, 0]


def test13_edge_angles_and_crease_groups_on_a_cube():
    m = generate({"generator": "cube"})
    pairs, angle = edge_angles(m.vertices, m.faces, weld(m.vertices)[m.faces])
    assert len(angle) == 18  # 12 cube edges + 6 face diagonals
    assert np.isclose(np.sort(angle), [0] * 6 + [90] * 12).all()
    fn = face_normals(m.vertices, m.faces)
    for crease in (30.0, 90.0):  # 90° edges are not below 90: creased
        Nc = corner_normals(m.vertices, m.faces, weighting="area", crease_deg=crease)
        assert np.array_equal(Nc, np.repeat(fn[:, None], 3, axis=1))
    smooth = corner_normals(m.vertices, m.faces, weighting="area", crease_deg=91.0)
    welded = vertex_normals(m.vertices, m.faces, weighting="area", weld_positions=True)
    assert np.allclose(smooth, welded[m.faces], atol=1e-15) and not np.allclose(smooth, Nc)
    source, F, N = split_by_normals(m.vertices, m.faces, Nc)
    assert len(source) == 24 and np.array_equal(N[F], Nc)


def test14_crease_keeps_a_smooth_sphere_smooth_and_a_welded_cube_creased():
    s = generate({"generator": "icosphere", "subdivisions": 3})
    for weighting in ("uniform", "angle"):
        Nc = corner_normals(s.vertices, s.faces, weighting=weighting, crease_deg=30.0)
        assert np.array_equal(Nc, vertex_normals(s.vertices, s.faces, weighting=weighting)[s.faces])
    box = trimesh.creation.box()  # 8 shared corners: creases must split them
    source, F, N = object_normals(Mesh(np.array(box.vertices), np.array(box.faces)), "angle", crease_deg=30.0)
    assert len(source) == 24
    assert np.allclose(N[F], face_normals(box.vertices, box.faces)[:, None], atol=1e-12)


def test15_polygon_centroid_and_newell_normal():
    # an L-shaped (non-convex) hexagon in the plane z = 1 − x·0 rotated: area 3, centroid (5/6, 5/6)
    P = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    V = np.column_stack([P, np.ones(6)])
    from phongref.meshes import triangulate
    F, poly = triangulate(np.array([1, 2, 3, 4, 5, 0]), np.array([6]))  # fan from a convex corner
    points, normals = polygon_flat(V, F, poly)
    assert np.allclose(points, [5 / 6, 5 / 6, 1]) and np.allclose(normals, [0, 0, 1])
    # a non-planar quad: the Newell normal is the normalized vector area
    Q = np.array([[0, 0, 0], [1, 0, 0.2], [1, 1, 0], [0, 1, 0.2]], float)
    F, poly = triangulate(np.arange(4), np.array([4]))
    _, n = polygon_flat(Q, F, poly)
    newell = sum(np.cross(Q[i], Q[(i + 1) % 4]) for i in range(4))
    assert np.allclose(n, newell / np.linalg.norm(newell))


def test16_auto_normals_with_and_without_file_normals():
    s = generate({"generator": "icosphere", "subdivisions": 2})
    with_file = Mesh(s.vertices, s.faces, s.analytic)
    assert object_normals(with_file, "auto")[2] is with_file.normals
    bare = Mesh(s.vertices, s.faces)
    assert np.array_equal(object_normals(bare, "auto")[2], vertex_normals(s.vertices, s.faces, weighting="angle"))
    # a crease angle asks for averages even where the file has normals
    assert object_normals(with_file, "auto", crease_deg=30.0)[0] is not None


def test17_auto_normals_on_a_generator_with_edges_warn_once():
    """A cube's exact normals differ at its corners (each face its own vertices): ``normals = "auto"``
    averages them over the shared position, a rounded cube, so it says so once (a teacher's trial found
    the blob unexplained); the smooth generators, ``analytic``, ``face`` and a crease angle say nothing."""
    import warnings

    import phongref
    from phongref import SceneWarning
    from phongref.meshes import sharp_edges

    assert sharp_edges(generate({"generator": "cube"}))
    assert not any(sharp_edges(generate({"generator": g})) for g in ("icosphere", "uv_sphere", "torus", "plane", "cylinder"))
    assert not sharp_edges(Mesh(np.eye(3), np.array([[0, 1, 2]])))  # no exact normals: nothing to compare

    def said(**obj):
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            phongref.render(phongref.scene_from_dict({"camera": {"width": 8, "height": 8}, "lights": [{"position": [2, 2, 3]}],
                                                      "objects": [{"mesh": {"generator": "cube"}, **obj}]}))
        return [str(x.message) for x in w if issubclass(x.category, SceneWarning)]

    got = said()
    assert len(got) == 1 and "objects[0].normals = 'auto' averages the normals of the mesh 'cube'" in got[0]
    assert said(normals="analytic") == said(normals="face") == said(crease_deg=30.0) == said(weld=False) == []
    with warnings.catch_warnings(record=True) as w:  # flat shading lights the face normals: nothing rounds
        warnings.simplefilter("always")
        phongref.render(phongref.scene_from_dict({"camera": {"width": 8, "height": 8}, "render": {"shading": "flat"},
                                                  "lights": [{"position": [2, 2, 3]}],
                                                  "objects": [{"mesh": {"generator": "cube"}}]}))
    assert not [x for x in w if issubclass(x.category, SceneWarning)]
