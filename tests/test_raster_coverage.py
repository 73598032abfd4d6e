"""Coverage: watertight, no double hits, exact ties owned once."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from phongref import Camera, SceneObject, Transform
from phongref.meshes import Mesh
from phongref.raster.pipeline import coverage_counts

from conftest import make_scene


def _convex_mesh(seed: int, n: int) -> Mesh:
    """A random convex hull inside radius 1.5: the cameras below (distance ≥ 3) stay outside it and
    in front of its near plane, so it is a closed mesh on screen (a mesh cut by the near plane is not)."""
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3))
    hull = trimesh.convex.convex_hull(1.5 * pts / np.linalg.norm(pts, axis=1).max())
    return Mesh(np.array(hull.vertices), np.array(hull.faces), None, None, "hull")


views = st.tuples(
    st.floats(-np.pi, np.pi), st.floats(-1.2, 1.2),  # azimuth, elevation
    st.floats(3.0, 8.0),                            # distance
    st.sampled_from(["perspective", "orthographic"]),
    st.integers(17, 61), st.integers(17, 61),       # width, height
)


def _camera(view) -> Camera:
    az, el, dist, projection, w, h = view
    eye = dist * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    return Camera(projection=projection, eye=tuple(eye), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                  fov_y=50.0, ortho_height=5.0, width=w, height=h, near=0.05)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(5, 60), view=views)
def test01_random_convex_meshes_are_covered_exactly_once(seed, n, view):
    """Inside the silhouette of a closed convex mesh every pixel centre has exactly one front hit and one back hit."""
    scene = make_scene(objects=(SceneObject(mesh=_convex_mesh(seed, n), normals="face"),), camera=_camera(view))
    front, back = coverage_counts(scene)
    silhouette = (front + back) > 0
    cracks = int(np.sum(silhouette & ((front == 0) | (back == 0))))
    doubles = int(np.sum((front > 1) | (back > 1)))
    # a hull that covers no pixel centre (seed 1 319 816 857, 5 points, 17² far off) says nothing:
    # such examples do not count (Hypothesis draws others), so no pass rests on an empty silhouette
    assume(silhouette.sum() > 0)
    assert cracks == 0 and doubles == 0, (cracks, doubles)


@settings(max_examples=15, deadline=None)
@given(view=views, rows=st.integers(3, 12))
def test02_closed_torus_enters_as_often_as_it_leaves(view, rows):
    """A closed non-convex mesh: every pixel centre crosses as many front faces as back faces."""
    obj = SceneObject(mesh={"generator": "torus", "rows": rows, "cols": 2 * rows + 1}, normals="face",
                      transform=Transform(rotate_deg=(30.0, 10.0, 0.0)))
    front, back = coverage_counts(make_scene(objects=(obj,), camera=_camera(view)))
    assert (front + back).sum() > 0
    assert np.array_equal(front, back)


@pytest.mark.parametrize("seed", range(4))
def test03_vertices_on_pixel_centres_tie_break(seed):
    """A grid whose vertices and edges pass exactly through pixel centres: interior pixels covered once."""
    rng = np.random.default_rng(seed)
    W = H = 48
    n = 8  # quads per side; vertex k sits on the pixel centre 8.5 + 4k (window space)
    xs = (4 * np.arange(n + 1) + 0.5 + 8) / W * 2 - 1  # NDC x of pixel centres 8.5, 12.5, ...
    X, Y = np.meshgrid(xs, xs)
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], -1)
    F = []
    for r in range(n):
        for c in range(n):
            a, b, d, e = r * (n + 1) + c, r * (n + 1) + c + 1, (r + 1) * (n + 1) + c + 1, (r + 1) * (n + 1) + c
            F += [(a, b, d), (a, d, e)] if rng.random() < 0.5 else [(a, b, e), (b, d, e)]
    mesh = Mesh(V, np.array(F), None, None, "grid")
    camera = Camera(projection="orthographic", eye=(0, 0, 1), ortho_height=2.0, width=W, height=H)
    front, back = coverage_counts(make_scene(objects=(SceneObject(mesh=mesh, normals="face"),), camera=camera))
    assert back.sum() == 0
    # window x of the vertices: 8.5 + 4k; window y (row 0 at the top): 39.5 − 4k — all on pixel centres
    interior = front[8:39, 9:40]
    assert interior.size == 31 * 31
    assert front.max() == 1  # boundary ties are owned at most once too
    assert np.all(interior == 1)


@pytest.mark.slow
@settings(max_examples=400, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(5, 200), view=views)
def test04_exhaustive_convex(seed, n, view):
    test01_random_convex_meshes_are_covered_exactly_once.hypothesis.inner_test(seed, n, view)


def _sliver_views(segments: int, n_views: int, seed: int = 0):
    """A closed 'segments'-sided cylinder (screen-space slivers far thinner than a pixel), random views."""
    th = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(th), np.zeros_like(th), np.sin(th)], -1)
    hull = trimesh.convex.convex_hull(np.concatenate([ring + [0, -0.7, 0], ring + [0, 0.7, 0]]))
    mesh = Mesh(np.array(hull.vertices), np.array(hull.faces), None, None, "cylinder")
    rng = np.random.default_rng(seed)
    for _ in range(n_views):
        view = (rng.uniform(-np.pi, np.pi), rng.uniform(-1.4, 1.4), rng.uniform(3, 6),
                str(rng.choice(["perspective", "orthographic"])), int(rng.integers(31, 97)), int(rng.integers(31, 97)))
        for precision in ("single", "double"):
            yield make_scene(objects=(SceneObject(mesh=mesh, normals="face"),), camera=_camera(view),
                             precision=precision)


def _faults(scene):
    front, back = coverage_counts(scene)
    silhouette = (front + back) > 0
    return int(np.sum(silhouette & ((front == 0) | (back == 0)))), int(np.sum((front > 1) | (back > 1)))


def test05_sub_pixel_slivers_stay_watertight():
    """4 096 segments: triangles ~0.02 px wide; every pixel still covered once front, once back."""
    assert all(_faults(s) == (0, 0) for s in _sliver_views(4096, 4))


@pytest.mark.slow
@pytest.mark.parametrize("segments", [512, 4096, 16384])
def test06_exhaustive_slivers(segments):
    assert all(_faults(s) == (0, 0) for s in _sliver_views(segments, 12, seed=segments))


@pytest.mark.parametrize("mesh", [{"generator": "icosphere", "subdivisions": 1},
                                  {"generator": "cylinder", "cols": 256, "rows": 1},
                                  {"generator": "torus", "rows": 6, "cols": 12}])
def test07_row_spans_cover_what_boxes_cover_with_fewer_candidates(monkeypatch, mesh):
    """Tighter spans (one per row, cut to the triangle) leave out only candidates the edge test
    rejects: the same coverage counts and the same image, bit for bit, from fewer fragments."""
    import phongref
    import phongref.raster.coverage as cov

    scene = make_scene(mesh=mesh, camera=Camera(eye=(1.4, 1.1, 2.4), width=96, height=80))
    out = {}
    monkeypatch.setattr(cov, "BOX_SWEEP_MAX", 10 ** 12)  # boxes however large
    for name, threshold in (("boxes", 10 ** 9), ("rows", 0)):
        monkeypatch.setattr(cov, "ROW_SPANS_MIN", threshold)
        r = phongref.prepare(scene)
        out[name] = (coverage_counts(scene), r.render(shading="phong"), r.info["fragments"])
    (fb, bb), img_b, n_b = out["boxes"]
    (fr, br), img_r, n_r = out["rows"]
    assert np.array_equal(fb, fr) and np.array_equal(bb, br) and fb.sum() > 100
    assert np.array_equal(img_b, img_r) and img_b.max() > 0.1
    assert n_r < 0.8 * n_b


@pytest.mark.parametrize("far", [1e6, 1e7])
def test08_row_spans_of_slivers_reaching_far_off_screen_lose_no_pixel(monkeypatch, far):
    """Slivers with one vertex 10⁶–10⁷ units (about 5·10⁷–5·10⁸ px) off-screen: the rounding of a
    row's crossing there is far more than a pixel, and the row spans are widened by a bound on it
    (``coverage.ROW_SLACK``), so they cover exactly what the boxes cover (3 501 and 10 171 of the
    samples were lost before)."""
    from phongref.raster import coverage

    rng = np.random.default_rng(5)
    n = 400
    P = np.zeros((n, 3, 3))
    P[:, 0, :2] = rng.uniform(-far, far, (n, 2))
    P[:, 1, :2] = rng.uniform(-1, 1, (n, 2))
    P[:, 2, :2] = P[:, 1, :2] + rng.normal(0, 0.05, (n, 2))
    mesh = Mesh(P.reshape(-1, 3), np.arange(3 * n).reshape(n, 3), None, None, "soup")
    scene = make_scene(mesh=mesh, camera=Camera(projection="orthographic", ortho_height=2.6, width=128, height=128,
                                                far=1e9), shading="flat", cull="none")
    out = {}
    monkeypatch.setattr(coverage, "BOX_SWEEP_MAX", 10 ** 12)  # boxes however large
    for name, v in (("boxes", 10**9), ("rows", 0)):
        monkeypatch.setattr(coverage, "ROW_SPANS_MIN", v)
        out[name] = coverage_counts(scene)
    assert sum(int(a.sum()) for a in out["boxes"]) > 30000  # the slivers cover much of the frame
    for a, b in zip(out["boxes"], out["rows"]):
        np.testing.assert_array_equal(a, b)


def test09_one_large_box_among_tiny_ones_makes_row_spans(monkeypatch):
    """A dense sphere over a ground quad at a low resolution: its boxes hold few candidates per row
    (boxes would do), but the quad's box holds thousands, which would keep the other lanes of its
    sweep's vector idle: the frame uses row spans (coverage.BOX_SWEEP_MAX), and boxes — allowed
    however large — give the same coverage and image, bit for bit."""
    import phongref
    import phongref.raster.coverage as cov
    from phongref import SceneObject, Transform
    from phongref.backend import types
    from phongref.raster.pipeline import RasterRenderer

    quad = Mesh(np.array([[-3, -1, -3], [3, -1, -3], [3, -1, 3], [-3, -1, 3]], float),
                np.array([[0, 2, 1], [0, 3, 2]]), None, None, "ground")
    objects = (SceneObject(mesh={"generator": "icosphere", "subdivisions": 7}, normals="analytic"),
               SceneObject(mesh=quad, normals="face", transform=Transform(translate=(0, 0.2, 0))))
    scene = make_scene(objects=objects, camera=Camera(eye=(0, 1.5, 3), width=160, height=120))
    seen = []
    spans = cov.spans
    monkeypatch.setattr("phongref.raster.pipeline.spans", lambda *a: seen.append(spans(*a)) or seen[-1])
    out = {}
    for name, widest in (("default", cov.BOX_SWEEP_MAX), ("boxes", 10 ** 12)):
        monkeypatch.setattr(cov, "BOX_SWEEP_MAX", widest)
        seen.clear()
        with RasterRenderer(scene, device="llvm", backend=phongref.BACKENDS["raster"]) as r:
            out[name] = r.render(shading="phong")
        out[name + " rows"] = seen[-1].rows
    assert out["default rows"] and not out["boxes rows"]
    assert np.array_equal(out["default"], out["boxes"]) and (out["default"] > 0).any(-1).mean() > 0.5
