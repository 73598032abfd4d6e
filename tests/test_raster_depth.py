"""Depth test: nearest wins, independent of triangle order, bit-identical across runs."""

from __future__ import annotations

import numpy as np
import pytest

import phongref
from phongref import SceneObject, Transform
from phongref.meshes import Mesh, generate

from conftest import make_scene


def _two_spheres(perm=None):
    m = generate({"generator": "icosphere", "subdivisions": 2})
    F = m.faces if perm is None else m.faces[perm]
    mesh = Mesh(m.vertices, F, None, m.analytic, "s")
    return (SceneObject(mesh=mesh, normals="analytic", transform=Transform(translate=(-0.4, 0, 0))),
            SceneObject(mesh=mesh, normals="analytic", transform=Transform(translate=(0.5, 0.1, -0.6))))


@pytest.mark.parametrize("depth", ["standard", "reversed", "linear"])
@pytest.mark.parametrize("precision", ["single", "double"])
def test01_triangle_order_does_not_matter(precision, depth, device):
    base = phongref.render(make_scene(objects=_two_spheres(), precision=precision, depth=depth), device=device)
    rng = np.random.default_rng(1)
    for _ in range(3):
        perm = rng.permutation(320)
        other = phongref.render(make_scene(objects=_two_spheres(perm)[::-1], precision=precision, depth=depth),
                                device=device)
        assert np.array_equal(base, other)
    assert (base > 0).any(-1).mean() > 0.3
    # every depth mode orders these well-separated surfaces the same way
    standard = phongref.render(make_scene(objects=_two_spheres(), precision=precision), device=device)
    assert np.mean(np.all(base == standard, axis=-1)) > 0.999


def test02_nearest_wins(device):
    """A red sphere in front of a blue one: the overlap is red."""
    from phongref import Material

    red = SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                      material=Material(ambient=(1, 0, 0), diffuse=(0, 0, 0), specular=(0, 0, 0)))
    blue = SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                       transform=Transform(translate=(1.2, 0, -2), scale=1.5),
                       material=Material(ambient=(0, 0, 1), diffuse=(0, 0, 0), specular=(0, 0, 0)))
    from phongref import Light

    lights = (Light(kind="directional", direction=(0, 0, -1), ambient=(1, 1, 1)),)
    for objs in ((red, blue), (blue, red)):
        img = phongref.render(make_scene(objects=objs, lights=lights), device=device)
        assert np.array_equal(img[32, 32], [1, 0, 0])
        assert (img[..., 2] == 1).sum() > 100  # the blue sphere shows around the red one


def test03_bit_identical_across_runs(device):
    scene = make_scene(objects=_two_spheres(), ssaa=2)
    a = phongref.render(scene, device=device)
    b = phongref.render(scene, device=device)
    assert a.tobytes() == b.tobytes()


def test06_compact_equals_the_true_lanes(device):
    """backend.compact (dr.compress up to COMPRESS_MAX lanes, else a prefix sum and a partition)
    gives the true lanes in increasing order, as dr.compress would, for empty, all-false,
    all-true and random masks on both sides of COMPRESS_MAX, as a Bool or as UInt32 flags."""
    from phongref.backend import COMPRESS_MAX, compact, types

    T = types(device)
    rng = np.random.default_rng(6)
    big = COMPRESS_MAX + 1
    for mask in (np.zeros(0, bool), np.zeros(77, bool), np.ones(1000, bool), rng.random(5000) < 0.3,
                 np.zeros(big, bool), np.ones(big, bool), rng.random(big) < 0.5, rng.random(300_001) < 0.9):
        want = np.flatnonzero(mask)
        assert np.array_equal(np.asarray(compact(T, T.Bool(mask))), want)
        assert np.array_equal(np.asarray(compact(T, T.UInt32(mask.astype(np.uint32)))), want)


@pytest.mark.parametrize("precision", ["single", "double"])
def test08_primitives_that_cover_no_sample(precision, device):
    """A sliver that reaches the depth pass but covers no pixel centre is an image of background
    (issue 21: a depth pass gathered from an empty set of winners and crashed)."""
    from phongref import Camera
    from phongref.raster.pipeline import RasterRenderer
    from conftest import triangle_mesh

    P = [(15.6875, 64 - 15.0, 0.0), (23.0625, 64 - 23.25, 0.0), (48.125, 64 - 51.5625, 0.0)]
    cam = Camera(projection="orthographic", eye=(32, 32, 10), target=(32, 32, 0), ortho_height=64, width=64, height=64)
    scene = make_scene(mesh=triangle_mesh(P), camera=cam, shading="flat", cull="none", precision=precision,
                       background=(0.25, 0.5, 0.75))
    backend = phongref.BACKENDS["raster"]
    with RasterRenderer(scene, device=device, backend=backend) as r:
        img = r.render()
        assert r.info["primitives"] == 1 and r.info["fragments"] > 0 and r.info["covered"] == 0
    assert np.array_equal(img, np.broadcast_to(np.float32([0.25, 0.5, 0.75]), (64, 64, 3)))


def test09_frames_do_not_depend_on_recycled_buffers(monkeypatch, device):
    """Records and compactions fill the buffers Dr.Jit's allocator hands them (the depth pass fills
    its own): every ``dr.empty`` buffer of a frame handed over full of zeros — the smallest keys
    there are — or of ones changes no pixel, in either precision and with back faces drawn too (a first write that compared with what
    the buffer held would lose to the zeros)."""
    import drjit as dr

    empty = dr.empty
    for precision in ("single", "double"):
        for cull in ("back", "none"):
            scene = make_scene(objects=_two_spheres(), precision=precision, cull=cull)
            want = phongref.render(scene, device=device)
            assert (want > 0).any(-1).mean() > 0.2
            for fill in (0, 1):
                def poisoned(kind, n, _fill=fill):
                    out = dr.full(kind, _fill, n) + 0
                    dr.eval(out)
                    return out

                monkeypatch.setattr(dr, "empty", poisoned)
                got = phongref.render(scene, device=device)
                monkeypatch.setattr(dr, "empty", empty)
                assert np.array_equal(got, want)


def _spans_of(T, scene):
    """The spans of ``scene``'s frame, as the rasterizer sets them up (``T``: its precision)."""
    from phongref.camera import projection_matrix, view_matrix
    from phongref.geometry import DeviceGeometry, assemble, frame_origin, relative_to, requirements
    from phongref.raster.clip import primitives
    from phongref.raster.coverage import spans
    from phongref.raster.vertex import to_clip, to_window

    origin = frame_origin(scene)
    dg = DeviceGeometry.upload(T, assemble(scene, requirements(scene)), origin)
    scene = relative_to(scene, origin)
    cam = scene.camera
    clip = to_clip(T, dg.vertices, projection_matrix(cam) @ view_matrix(cam))
    win = to_window(T, clip, cam.width, cam.height)
    return spans(T, primitives(T, clip, win, dg.faces, cull=scene.render.cull))


def _numpy_nearest(depth, prim, pix, active, mode):
    """The nearest candidate per sample from :func:`fragments`' per-candidate output, in numpy, by
    the rasterizer's order: the mode's depth as unsigned bits whose order is the depth order
    (float32 or float64, as the candidates carry it), then the lower primitive id."""
    d = depth[active]
    uint = np.uint32 if d.dtype == np.float32 else np.uint64
    if mode == "standard":
        half = d.dtype.type(0.5)
        d = np.maximum(d * half + half, d.dtype.type(0.0)) + d.dtype.type(0.0)
    bits = d.view(uint).astype(np.uint64)
    if mode == "reversed":
        bits = (~d.view(uint)).astype(np.uint64)
    p, q = pix[active], prim[active].astype(np.uint64)
    order = np.lexsort((q, bits, p))  # by sample, then depth, then primitive
    first = np.r_[True, p[order][1:] != p[order][:-1]]
    return p[order][first], q[order][first].astype(np.uint32)


@pytest.mark.parametrize("spares", [True, False])
@pytest.mark.parametrize("precision", ["single", "double"])
@pytest.mark.parametrize("rounds", [0, 1, 4])
@pytest.mark.parametrize("kind", ["rows", "boxes"])
@pytest.mark.parametrize("depth", ["standard", "reversed", "linear"])
def test10_the_sweeps_find_the_nearest_candidate_of_every_sample(depth, kind, rounds, precision, spares, monkeypatch,
                                                                device):
    """The visibility (one loop per span, :func:`~phongref.raster.coverage.sweep`)
    equals the nearest of the candidates :func:`~phongref.raster.coverage.fragments` lists one by
    one, found by numpy — in row spans and in boxes, in every depth mode, on a frame where no
    sample is written twice (one sphere, back faces culled), one where many are (two spheres, back
    faces drawn), a stack of 24 triangles over one another, and that stack with its first 12
    triangles twice (samples at exactly one depth from two primitives: the lower id wins); with
    ``rounds`` plain rounds before the atomic minimum (0: at once); in single precision (one
    minimum of packed keys) and double (the depth's 64 bits, then the primitive among the
    candidates at that depth); idle lanes writing to spare entries (the CPU's way) or masked (a GPU's)."""
    import warnings

    from phongref import Camera, SceneWarning
    from phongref.backend import types
    from phongref.raster import coverage, depth as depth_stage
    from phongref.raster.coverage import fragments

    monkeypatch.setattr(coverage, "ROW_SPANS_MIN", 0 if kind == "rows" else 10**9)
    monkeypatch.setattr(coverage, "BOX_SWEEP_MAX", 10**12)
    monkeypatch.setattr(depth_stage, "PLAIN_ROUNDS", rounds)
    T = types(device, precision)
    rng = np.random.default_rng(10)
    P = np.zeros((24, 3, 3))
    P[:, :, :2] = rng.uniform(-1, 1, (24, 3, 2)) * 1.5
    P[:, :, 2] = rng.uniform(-0.5, 0.5, (24, 1))
    stack = SceneObject(mesh=Mesh(P.reshape(-1, 3), np.arange(72).reshape(24, 3), None, None, "stack"), normals="face")
    Q = np.concatenate([P, P[:12]])  # the first 12 again, after the rest: ties the lower id must win
    dupes = SceneObject(mesh=Mesh(Q.reshape(-1, 3), np.arange(108).reshape(36, 3), None, None, "dupes"), normals="face")
    one = SceneObject(mesh={"generator": "icosphere", "subdivisions": 3}, normals="analytic")
    cam = Camera(eye=(0.1, 0.2, 3.0), width=61, height=47)
    frames = {"one sphere": make_scene(objects=(one,), camera=cam, depth=depth, precision=precision),
              "two spheres": make_scene(objects=_two_spheres(), camera=cam, depth=depth, cull="none",
                                        precision=precision),
              "stack": make_scene(objects=(stack,), camera=cam, depth=depth, cull="none", precision=precision),
              "dupes": make_scene(objects=(dupes,), camera=cam, depth=depth, cull="none", precision=precision)}
    twice, ties = {}, {}
    for name, scene in frames.items():
        with warnings.catch_warnings():  # the repeated faces disagree with the others' winding: the point here
            warnings.simplefilter("ignore", SceneWarning)
            sp = _spans_of(T, scene)
        assert sp.rows == (kind == "rows") and sp.total > 0
        pix, prim, d, active, _ = (np.asarray(a) for a in fragments(T, sp, 61, depth_mode=depth))
        want_pixel, want_prim = _numpy_nearest(d, prim, pix, active.astype(bool), depth)
        got_pixel, got_prim = (np.asarray(a) for a in depth_stage.visibility(T, sp, 61, depth_mode=depth,
                                                                              spares=spares))
        order = np.argsort(got_pixel)
        np.testing.assert_array_equal(got_pixel[order], want_pixel)
        np.testing.assert_array_equal(got_prim[order], want_prim)
        twice[name] = int(active.sum()) - len(want_pixel)
        on = active.astype(bool)
        _, per_depth = np.unique(np.stack([pix[on], d[on].view(np.uint64 if T.double else np.uint32)]), axis=1,
                                 return_counts=True)
        ties[name] = int((per_depth > 1).sum())  # samples where two candidates share the nearest's depth (or any)
        assert len(want_pixel) > 300, name
    assert twice["one sphere"] == 0 and twice["two spheres"] > 100 and twice["stack"] > 1000
    assert ties["dupes"] > 300 and ties["one sphere"] == 0


def test11_the_depth_pass_works_on_the_rows_the_frame_reaches(device):
    """A small sphere near the bottom of a 1024² frame: the visibility buffer and its compaction cover
    the rows its spans reach, so no kernel of the frame but the image's own (its background fill,
    3 × 1024² values) works on anything near the whole image's samples."""
    import drjit as dr

    from phongref import Camera
    from phongref.bench import kernel_history

    small = SceneObject(mesh={"generator": "icosphere", "subdivisions": 3}, normals="analytic",
                        transform=Transform(translate=(0.0, -1.0, 0.0), scale=0.12))
    scene = make_scene(objects=(small,), camera=Camera(eye=(0, 0, 3), width=1024, height=1024))
    renderer = phongref.prepare(scene, device=device)
    image = renderer.render()
    covered = int((image > 0).any(-1).sum())
    assert 2000 < covered < 20000
    rows = np.flatnonzero((image > 0).any(-1).any(-1))
    assert rows.min() > 770  # near the bottom
    sizes = [int(k["size"]) for k in kernel_history(renderer.render) if k["type"] == dr.KernelType.JIT]
    assert max(sizes) == 3 * 1024 * 1024
    assert max(s for s in sizes if s != 3 * 1024 * 1024) < 1024 * 1024 // 4, sorted(sizes)
