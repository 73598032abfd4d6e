"""The whole pipeline: SSAA, precision, several objects and lights, and computing only what is asked."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import phongref
from phongref import Camera, Light, Material, SceneObject, Transform
from phongref import render_with_info

from conftest import make_scene


def test01_ssaa_is_the_box_filter_of_the_larger_image(device):
    scene = make_scene(ssaa=3)
    small = phongref.render(scene, device=device)
    big_scene = make_scene(camera=Camera(width=64 * 3, height=64 * 3), ssaa=1)
    big = phongref.render(big_scene, device=device)
    expect = big.reshape(64, 3, 64, 3, 3).mean(axis=(1, 3))
    assert np.abs(small - expect).max() < 1e-6
    assert 0.01 < np.mean((small > 0) & (small < 1)) and (small != small.round()).any()


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test02_single_and_double_agree(shading, device):
    a = phongref.render(make_scene(shading=shading, precision="single"), device=device)
    b = phongref.render(make_scene(shading=shading, precision="double"), device=device)
    assert (a > 0).any(-1).mean() > 0.2
    assert np.abs(a - b).max() < 1e-4


def test03_several_objects_and_lights():
    objs = (SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                        material=Material(diffuse=(0.8, 0.1, 0.1)), transform=Transform(translate=(-0.8, 0, 0))),
            SceneObject(mesh={"generator": "cube"}, normals="face", material=Material(diffuse=(0.1, 0.1, 0.8)),
                        transform=Transform(translate=(0.9, 0, 0), rotate_deg=(30, 40, 0), scale=0.8)))
    lights = (Light(kind="point", position=(-2, 2, 2), diffuse=(1, 0.9, 0.8)),
              Light(kind="directional", direction=(1, -0.5, -1), diffuse=(0.3, 0.3, 0.5), ambient=(0.1, 0.1, 0.1)))
    img = phongref.render(make_scene(objects=objs, lights=lights))
    left, right = img[:, :28], img[:, 36:]
    assert left[..., 0].max() > 0.5 and left[..., 2].max() < 0.9   # the red sphere
    assert right[..., 2].max() > 0.3 and right[..., 0].max() < 0.7  # the blue cube


def test04_nothing_visible_gives_the_background():
    cam = Camera(eye=(0, 0, 3), target=(0, 0, 6), width=16, height=16)  # looking away
    img, info = render_with_info(make_scene(camera=cam, background=(0.1, 0.2, 0.3)))
    assert info["covered"] == 0
    assert np.allclose(img, [0.1, 0.2, 0.3])


def test05_flat_does_not_compute_vertex_normals(monkeypatch):
    import phongref.geometry as geometry

    def forbidden(*a, **k):
        raise AssertionError("vertex normals were computed for flat shading")

    monkeypatch.setattr(geometry, "object_normals", forbidden)
    obj = SceneObject(mesh={"generator": "icosphere", "subdivisions": 1}, normals="uniform")
    img, info = render_with_info(make_scene(objects=(obj,), shading="flat"))
    assert (img > 0).any() and not info["needs"]["vertex_normals"]
    with pytest.raises(AssertionError, match="vertex normals"):
        render_with_info(make_scene(objects=(obj,), shading="phong"))


def test06_only_the_needed_terms():
    dark = Material(ambient=(0.3, 0.2, 0.1), diffuse=(0, 0, 0), specular=(0, 0, 0))
    obj = SceneObject(mesh={"generator": "icosphere", "subdivisions": 1}, normals="uniform", material=dark)
    img, info = render_with_info(make_scene(objects=(obj,), shading="phong"))
    assert info["needs"] == {"ambient": True, "lights": [[False, False]], "normals": False,
                             "positions": False, "vertex_normals": False, "two_sided": False}
    covered = (img > 0).any(-1)
    assert np.allclose(img[covered], np.multiply((0.3, 0.2, 0.1), 0.2), atol=1e-7)
    # diffuse only, directional light, orthographic viewer: no positions needed
    lam = Material(ambient=(0, 0, 0), diffuse=(0.5, 0.5, 0.5), specular=(0, 0, 0))
    lights = (Light(kind="directional", direction=(0, 0, -1)),)
    _, info = render_with_info(make_scene(objects=(SceneObject(mesh={"generator": "cube"}, normals="face", material=lam),),
                                       lights=lights, camera=Camera(projection="orthographic")))
    assert info["needs"]["positions"] is False and info["needs"]["lights"] == [[True, False]]
    # specular with a perspective viewer needs positions even for a directional light
    _, info = render_with_info(make_scene(lights=lights))
    assert info["needs"]["positions"] is True


def test07_affine_differs_from_perspective_only_under_perspective():
    obj = SceneObject(mesh={"generator": "plane", "size": 4.0}, normals="analytic",
                      transform=Transform(rotate_deg=(-70, 0, 0)))
    lights = (Light(kind="point", position=(0, 1, 0.5)),)
    a = phongref.render(make_scene(objects=(obj,), lights=lights, shading="phong"))
    b = phongref.render(make_scene(objects=(obj,), lights=lights, shading="phong", interpolation="affine"))
    assert np.abs(a - b).max() > 0.01
    ortho = Camera(projection="orthographic", ortho_height=4.0)
    c = phongref.render(make_scene(objects=(obj,), lights=lights, camera=ortho, shading="phong"))
    d = phongref.render(make_scene(objects=(obj,), lights=lights, camera=ortho, shading="phong", interpolation="affine"))
    assert np.abs(c - d).max() < 1e-6


def test08_background_is_clamped_like_the_samples():
    """With ``clamp`` the background is clamped to [0, 1] as the samples are (a value inside, −0.0
    included, is kept bit for bit); without it, kept as given."""
    cam = Camera(eye=(0, 0, 3), target=(0, 0, 6), width=8, height=8)  # looking away: all background
    img = phongref.render(make_scene(camera=cam, background=(2.0, -0.5, 0.25)))
    assert (img == np.float32([1.0, 0.0, 0.25])).all()
    img = phongref.render(make_scene(camera=cam, background=(2.0, -0.5, 0.25), clamp=False))
    assert (img == np.float32([2.0, -0.5, 0.25])).all()
    img = phongref.render(make_scene(camera=cam, background=(-0.0, -0.0, -0.0)))
    assert np.signbit(img).all() and (img == 0).all()
    assert not np.signbit(phongref.render(make_scene(camera=cam, background=(-1.0, 0.0, 0.0)))).any()


@pytest.mark.parametrize("precision", ["single", "double"])
def test09_carried_corners_change_no_pixel(precision, monkeypatch):
    """Phong shading reads its corners' positions and normals from the primitive's record where
    the frame carries them (``pipeline.CARRY_MIN``) and from the vertices' records otherwise: bit
    for bit the same image, for meshes in front of the camera and crossing its near plane (cut
    pieces), two-sided, at SSAA 2, in both precisions; and it does carry them in the first case."""
    from phongref.raster import clip, pipeline

    seen = []
    primitives = clip.primitives
    monkeypatch.setattr(pipeline, "primitives", lambda *a, **k: seen.append(k.get("corner_records")) or primitives(*a, **k))
    scenes = [make_scene(objects=_spheres(), precision=precision, ssaa=2),
              make_scene(objects=_spheres(), precision=precision, two_sided=True, cull="none",
                         camera=Camera(eye=(0.0, 0.1, 0.9), near=0.5, width=48, height=40))]
    for scene in scenes:
        images = []
        for carry in (0, 10**12):
            monkeypatch.setattr(pipeline, "CARRY_MIN", carry)
            seen.clear()
            images.append(phongref.render(scene, shading="phong"))
            assert (seen[-1] is not None) == (carry == 0)
        assert (images[0] > 0).any(-1).mean() > 0.2
        assert np.array_equal(images[0], images[1])


def _spheres():
    return (SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="angle"),
            SceneObject(mesh={"generator": "uv_sphere", "rows": 9, "cols": 13}, normals="analytic",
                        transform=Transform(translate=(0.6, 0.2, -0.7), scale=0.7)))


@given(st.lists(st.tuples(*[st.integers(0, 40)] * 3), min_size=1, max_size=60))
@settings(max_examples=150, deadline=None)
def test10_first_use_order_keeps_every_face(faces):
    """The rasterizer's vertices in the order its faces first use them (``geometry.first_use_order``):
    each used vertex once, none unused, and every face the same three vertices."""
    from phongref.geometry import first_use_order

    F = np.array(faces, dtype=np.int64)
    order, G = first_use_order(F)
    assert sorted(order.tolist()) == sorted(set(F.ravel().tolist()))
    assert np.array_equal(order[G], F)
    seen = list(dict.fromkeys(F.ravel().tolist()))  # the order of first use
    assert order.tolist() == seen


def test11_vertex_order_changes_no_pixel(monkeypatch):
    """The rasterizer uploads its vertices in first-use order; uploaded as they are, every shading
    (and a mesh with vertices no face uses, several materials, a camera-relative origin re-based
    by a move) gives the same image bit for bit."""
    from phongref.geometry import DeviceGeometry
    from phongref.meshes import Mesh
    from phongref.raster import pipeline

    V = np.random.default_rng(3).normal(size=(60, 3))
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    sphere = {"generator": "icosphere", "subdivisions": 2}
    loose = Mesh(np.vstack([V, [[9, 9, 9]]]), np.array([[0, 1, 2], [3, 4, 5], [2, 1, 6], [7, 8, 9]]), None, None, "loose")
    objects = (SceneObject(mesh=sphere, normals="angle", material=Material(diffuse=(0.8, 0.2, 0.1))),
               SceneObject(mesh=loose, normals="face", transform=Transform(translate=(0.5, 0, 0.5))),
               SceneObject(mesh=sphere, normals="analytic", transform=Transform(translate=(-0.7, 0.3, -0.5), scale=0.5),
                           material=Material(diffuse=(0.1, 0.3, 0.9))))
    scene = make_scene(objects=objects, origin="camera")
    moved = Camera(eye=(0.3, 0.4, 2.8), width=64, height=64)
    upload = DeviceGeometry.upload
    images = {}
    for locality in (True, False):
        monkeypatch.setattr(DeviceGeometry, "upload", classmethod(
            lambda cls, T, geo, origin=(0.0, 0.0, 0.0), locality=False, _keep=locality: upload.__func__(
                cls, T, geo, origin, locality=_keep)))
        pipeline.clear_shared()
        r = phongref.prepare(scene)
        images[locality] = [r.render(shading=s) for s in ("flat", "gouraud", "phong")] + [r.render(camera=moved)]
        r.close()
    monkeypatch.setattr(DeviceGeometry, "upload", upload)
    pipeline.clear_shared()
    for a, b in zip(images[True], images[False]):
        assert (a > 0).any(-1).mean() > 0.2
        assert np.array_equal(a, b)


def test12_a_constant_is_uploaded_once_per_value():
    """``backend.constant``: the same type and value give the same Dr.Jit variable again (a repeated
    frame uploads none of its counts and offsets), −0.0 is not 0.0, and the value is what was given."""
    import drjit as dr

    from phongref.backend import constant, types

    T = types("llvm")
    a, b = constant(T.UInt32, 12345), constant(T.UInt32, 12345)
    assert a.index == b.index and int(a[0]) == 12345
    assert constant(T.UInt32, 12346).index != a.index and constant(T.UInt64, 12345).index != a.index
    neg, pos = constant(T.Float, -0.0), constant(T.Float, 0.0)
    assert neg.index != pos.index
    assert np.signbit(np.asarray(neg)[0]) and not np.signbit(np.asarray(pos)[0])
    assert dr.width(a) == 1
