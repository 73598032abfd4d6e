"""The conventions other renderers choose differently, as scene options: point-light falloff,
``render.flat_at`` and ``render.pixel_offset``. Closed forms first, then the references agree."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import phongref
from phongref import Camera, Light, Material, SceneError, SceneObject, Transform
from phongref.metrics import compare

from conftest import make_scene, model, triangle_mesh, unit

P = np.array([[-0.8, -0.7, 0.0], [0.9, -0.6, 0.1], [-0.1, 0.85, -0.2]])
MAT = Material(ambient=(0.1, 0.05, 0.02), diffuse=(0.5, 0.4, 0.3), specular=(0.3, 0.3, 0.3), shininess=12.0)
EYE = np.array([0.2, 0.1, 3.0])
CAMERA = Camera(eye=tuple(EYE), fov_y=45.0, width=40, height=40)


def _flat_triangle(light, **render):
    obj = SceneObject(mesh=triangle_mesh(P), normals="face", material=MAT)
    return make_scene(objects=(obj,), lights=(light,), camera=CAMERA, shading="flat", **render)


def _covered(image):
    return image[image.max(axis=-1) > 0]


def test01_inverse_square_falloff_scales_diffuse_and_specular():
    light = Light(kind="point", position=(0.5, 0.8, 1.5), ambient=(0.2, 0.2, 0.2), diffuse=(0.9, 0.8, 0.7),
                  specular=(0.6, 0.6, 0.6), falloff="inverse_square")
    image = phongref.render(_flat_triangle(light))
    c = P.mean(axis=0)
    n = unit(np.cross(P[1] - P[0], P[2] - P[0]))
    dark = replace(light, ambient=(0.0, 0.0, 0.0))
    lit = model(c, n, eye=EYE, lights=(dark,), material=MAT)[0]
    d2 = np.sum((np.asarray(light.position) - c) ** 2)
    expected = np.multiply(MAT.ambient, light.ambient) + lit / d2
    px = _covered(image)
    assert len(px) > 100
    np.testing.assert_allclose(px, np.broadcast_to(expected, px.shape), atol=2e-6)
    # and without falloff the same light is brighter by exactly 1/d² on the lit terms
    plain = _covered(phongref.render(_flat_triangle(replace(light, falloff="none"))))
    np.testing.assert_allclose(plain - np.multiply(MAT.ambient, light.ambient), (px - np.multiply(MAT.ambient, light.ambient)) * d2,
                               atol=1e-5)


@pytest.mark.parametrize("at, corner", [("first", 0), ("last", 2)])
def test02_flat_at_a_corner_evaluates_there_with_the_face_normal(at, corner):
    light = Light(kind="point", position=(0.5, 0.8, 1.5), ambient=(0.2, 0.2, 0.2), diffuse=(0.9, 0.8, 0.7),
                  specular=(0.6, 0.6, 0.6))
    n = unit(np.cross(P[1] - P[0], P[2] - P[0]))
    px = _covered(phongref.render(_flat_triangle(light, flat_at=at)))
    expected = model(P[corner], n, eye=EYE, lights=(light,), material=MAT)[0]
    np.testing.assert_allclose(px, np.broadcast_to(expected, px.shape), atol=2e-6)
    centroid = model(P.mean(axis=0), n, eye=EYE, lights=(light,), material=MAT)[0]
    assert np.abs(expected - centroid).max() > 0.01  # the corner is a different answer


def _quad(offset, backend="raster"):
    """A square whose left edge lies at window x = 4.3 (16 px, 0.25 world units a pixel)."""
    obj = SceneObject(mesh={"generator": "plane", "size": 2.0}, normals="analytic",
                      transform=Transform(translate=(0.075, 0.075, 0.0)), material=MAT)
    cam = Camera(projection="orthographic", eye=(0.0, 0.0, 3.0), ortho_height=4.0, width=16, height=16)
    light = Light(kind="directional", direction=(0.0, 0.0, -1.0), ambient=(1.0, 1.0, 1.0))
    scene = make_scene(objects=(obj,), lights=(light,), camera=cam, pixel_offset=offset)
    return phongref.render(scene, backend=backend).max(axis=-1) > 0


def test03_pixel_offset_zero_samples_at_corners():
    # window x of the edges: 4.3 and 12.3; y (down): 16/2 − (1 + 0.075)·4 = 3.7 … 11.7
    cols = np.nonzero(_quad(0.5).any(axis=0))[0]
    assert (cols.min(), cols.max()) == (4, 11)  # centres i + 0.5 in [4.3, 12.3]
    cols = np.nonzero(_quad(0.0).any(axis=0))[0]
    assert (cols.min(), cols.max()) == (5, 12)  # corners i in [4.3, 12.3]
    rows = np.nonzero(_quad(0.0).any(axis=1))[0]
    assert (rows.min(), rows.max()) == (4, 11)  # corners j in [3.7, 11.7]


@pytest.mark.parametrize("backend", ["pyrender", "mitsuba"])
def test04_corner_sampling_is_the_references_too(backend):
    np.testing.assert_array_equal(_quad(0.0, backend), _quad(0.0))


@pytest.mark.parametrize("backend", ["pyrender", "mitsuba"])
@pytest.mark.parametrize("option", ["falloff", "flat_first", "flat_last", "corners"])
def test05_references_render_the_options_alike(backend, option):
    scene = make_scene(mesh={"generator": "icosphere", "subdivisions": 1}, camera=Camera(width=48, height=48))
    if option == "falloff":
        scene = replace(scene, lights=tuple(replace(L, falloff="inverse_square") for L in scene.lights))
    elif option.startswith("flat"):
        scene = scene.with_render(shading="flat", flat_at=option.split("_")[1])
    else:
        scene = scene.with_render(pixel_offset=0.0, ssaa=2)
    base = phongref.render(scene.with_render(flat_at="centroid", pixel_offset=0.5) if option != "falloff"
                           else replace(scene, lights=tuple(replace(L, falloff="none") for L in scene.lights)))
    raster = phongref.render(scene)
    assert np.abs(raster - base).max() > 0.05  # the option changes the image
    m = compare(raster, phongref.render(scene, backend=backend))
    assert m["within_1lsb"] >= 0.998, m


def test06_bad_values_name_the_field():
    with pytest.raises(SceneError, match=r"render\.pixel_offset"):
        make_scene(pixel_offset=0.25)
    with pytest.raises(SceneError, match=r"render\.flat_at"):
        make_scene(flat_at="middle")
    with pytest.raises(SceneError, match="falloff"):
        Light(kind="directional", direction=(0, 0, -1), falloff="inverse_square")
    with pytest.raises(SceneError, match="falloff"):
        Light(kind="point", position=(0, 0, 1), falloff="linear")
    seedless = make_scene(shading="gouraud", lights=(Light(kind="point", position=(1, 1, 2), falloff="inverse_square"),))
    with pytest.raises(SceneError, match="falloff"):
        phongref.render(seedless, backend="pyrender-seed")
