"""Closed-form checks first: a single triangle's pixels equal the model evaluated by hand."""

from __future__ import annotations

import numpy as np
import pytest

import phongref
from phongref import Camera, Light, Material, SceneObject

from conftest import make_scene, model, triangle_mesh, unit

P = np.array([[-0.8, -0.7, 0.0], [0.9, -0.6, 0.1], [-0.1, 0.85, -0.2]])
N = unit(np.array([[0.3, 0.0, 1.0], [-0.2, 0.3, 1.0], [0.0, -0.4, 1.0]]))
MAT = Material(ambient=(0.1, 0.05, 0.02), diffuse=(0.5, 0.4, 0.3), specular=(0.3, 0.3, 0.3), shininess=12.0)
LIGHTS = (Light(kind="point", position=(0.5, 0.8, 1.5), ambient=(0.2, 0.2, 0.2), diffuse=(0.9, 0.8, 0.7),
                specular=(0.6, 0.6, 0.6)),
          Light(kind="directional", direction=(0.3, -0.2, -1.0), ambient=(0.0, 0.1, 0.0), diffuse=(0.2, 0.2, 0.3),
                specular=(0.4, 0.4, 0.4)))
W = H = 40


def pixel_rays(camera):
    """World-space ray origin and direction through every pixel centre (numpy, from the camera's definition)."""
    eye, target, up = (np.asarray(getattr(camera, k), float) for k in ("eye", "target", "up"))
    f = unit(target - eye)
    s = unit(np.cross(f, up))
    u = np.cross(s, f)
    i, j = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    x = (2 * i / W - 1)  # NDC, row 0 at the top
    y = (1 - 2 * j / H)
    if camera.projection == "orthographic":
        h = camera.ortho_height / 2
        org = eye + (x[..., None] * h * camera.aspect) * s + (y[..., None] * h) * u
        return org, np.broadcast_to(f, org.shape)
    t = np.tan(np.radians(camera.fov_y) / 2)
    d = unit(f + (x[..., None] * t * camera.aspect) * s + (y[..., None] * t) * u)
    return np.broadcast_to(eye, d.shape), d


def hit_triangle(org, d):
    """Ray/triangle intersection: world point and barycentrics (b0, b1, b2)."""
    e1, e2 = P[1] - P[0], P[2] - P[0]
    n = np.cross(e1, e2)
    t = np.sum((P[0] - org) * n, -1) / np.sum(d * n, -1)
    X = org + t[..., None] * d
    # barycentrics by sub-areas
    area2 = np.sum(n * n)
    b1 = np.sum(np.cross(X - P[0], e2) * n, -1) / area2
    b2 = np.sum(np.cross(e1, X - P[0]) * n, -1) / area2
    return X, np.stack([1 - b1 - b2, b1, b2], -1)


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("specular", ["phong", "blinn"])
def test01_single_triangle_equals_model(projection, shading, specular, device):
    camera = Camera(projection=projection, eye=(0.2, 0.1, 3.0), target=(0, 0, 0), fov_y=45.0,
                    ortho_height=2.2, width=W, height=H)
    obj = SceneObject(mesh=triangle_mesh(P, N), normals="file", material=MAT)
    scene = make_scene(objects=(obj,), lights=LIGHTS, camera=camera, shading=shading, specular=specular,
                       clamp=False, precision="double")
    image = phongref.render(scene, device=device).astype(np.float64)

    org, d = pixel_rays(camera)
    X, b = hit_triangle(org, d)
    inside = (b > 1e-3).all(-1)
    outside = (b < -1e-3).any(-1)
    kw = dict(eye=np.array(camera.eye), lights=LIGHTS, material=MAT, specular=specular,
              viewer_dir=None if projection == "perspective" else np.subtract(camera.target, camera.eye))
    if shading == "flat":
        fn = unit(np.cross(P[1] - P[0], P[2] - P[0]))
        expect = np.broadcast_to(model(P.mean(0), fn, **kw), X.shape)
    elif shading == "gouraud":
        expect = np.einsum("hwk,kc->hwc", b, model(P, N, **kw))
    else:
        pts, nrm = b @ P, b @ N
        expect = model(pts.reshape(-1, 3), nrm.reshape(-1, 3), **kw).reshape(X.shape)
    assert inside.sum() > 200 and outside.sum() > 200  # both sides of the coverage test are exercised
    err = np.abs(image - expect)[inside].max()
    assert err < 2e-6, err
    assert np.all(image[outside] == 0.0)


@pytest.mark.parametrize("precision, tol", [("double", 1e-6), ("single", 1e-5)])
def test02_flat_equals_per_fragment_face_normals_at_infinity(precision, tol, device):
    """Light at ∞ and viewer at ∞: flat shading equals per-fragment shading with face normals.

    Equal to round-off: float64 work leaves only the float32 output rounding; in
    float32 the interpolated normal's rounding is amplified by α in the highlight.
    """
    camera = Camera(projection="orthographic", eye=(1.0, 2.0, 3.0), width=64, height=64, ortho_height=3.0)
    lights = (Light(kind="directional", direction=(-0.3, -0.5, -1.0), ambient=(0.1, 0.1, 0.1)),)
    obj = SceneObject(mesh={"generator": "icosphere", "subdivisions": 1}, normals="face",
                      material=Material(shininess=20.0))
    flat = phongref.render(make_scene(objects=(obj,), lights=lights, camera=camera, shading="flat",
                                      precision=precision), device=device)
    phong = phongref.render(make_scene(objects=(obj,), lights=lights, camera=camera, shading="phong",
                                       precision=precision), device=device)
    covered = (flat > 0).any(-1)
    assert covered.mean() > 0.2
    assert np.abs(flat - phong).max() < tol


def test03_shininess_zero_is_one_where_lit(device):
    """x^0 = 1: with α = 0 the specular term is Rs·Ls wherever n·l > 0."""
    mat = Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), specular=(0.25, 0.5, 0.75), shininess=0.0)
    obj = SceneObject(mesh=triangle_mesh(P, N), normals="file", material=mat)
    lights = (Light(kind="directional", direction=(0, 0, -1)),)
    scene = make_scene(objects=(obj,), lights=lights, camera=Camera(width=W, height=H, projection="orthographic"))
    image = phongref.render(scene, device=device)
    covered = (image > 0).any(-1)
    assert covered.sum() > 200
    assert np.allclose(image[covered], [0.25, 0.5, 0.75], atol=1e-7)


def test04_unrenormalized_normals_differ(device):
    """Skipping the renormalization changes the Phong image (the seed's 'must renormalize')."""
    scene = make_scene(mesh={"generator": "icosphere", "subdivisions": 1}, shading="phong")
    a = phongref.render(scene, device=device)
    b = phongref.render(scene, device=device, renormalize=False)
    assert np.abs(a - b).max() > 0.02


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("shininess", [1.0, 2.0, 7.0, 12.5, 64.0, 1024.0, 1500.0])
def test05_integer_and_fractional_shininess_equal_the_model(shininess, precision):
    """Integer α ≤ 1024 is raised by repeated squaring, other α by exp2(α·log2 x): both equal
    the closed form on a single triangle with a highlight on it, to round-off (float32: the
    interpolated normal's rounding amplified by α: 2.9e-4 at α = 1024, 3.5e-4 at 1500)."""
    tol = 2e-6 if precision == "double" else 1e-5 + 3e-7 * shininess
    camera = Camera(projection="perspective", eye=(0.2, 0.1, 3.0), target=(0, 0, 0), fov_y=45.0, width=W, height=H)
    mat = Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), specular=(1, 1, 1), shininess=shininess)
    lights = (Light(kind="point", position=(0.2, 0.1, 3.0)),)  # a light at the eye: the highlight is in view
    obj = SceneObject(mesh=triangle_mesh(P, N), normals="file", material=mat)
    scene = make_scene(objects=(obj,), lights=lights, camera=camera, shading="phong", clamp=False,
                       precision=precision)
    image = phongref.render(scene).astype(np.float64)
    org, d = pixel_rays(camera)
    X, b = hit_triangle(org, d)
    inside = (b > 1e-3).all(-1)
    expect = model((b @ P).reshape(-1, 3), (b @ N).reshape(-1, 3), eye=np.array(camera.eye), lights=lights,
                   material=mat, specular="phong", viewer_dir=None).reshape(X.shape)
    assert expect[inside].max() > 0.5  # the highlight is on the triangle
    assert np.abs(image - expect)[inside].max() < tol
