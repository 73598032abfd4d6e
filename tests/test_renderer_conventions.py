"""The conventions of OpenGL's fixed function and of physically based engines' Phong, as scene
options (issue 27): ``render.gouraud_clamp``, a light's ``attenuation`` and ``attenuate_ambient``,
``render.flat_normal``, ``render.specular_nl``, ``render.specular_normalization = "brdf"``,
``render.fresnel`` and ``render.snap_bits``. Closed forms on the rasterizer first, then the
references render them alike."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import phongref
from phongref import Camera, Light, Material, SceneObject
from phongref.geometry import requirements
from phongref.metrics import compare

from conftest import make_scene, model, triangle_mesh, unit
from test_shade import hit_triangle, pixel_rays

P = np.array([[-0.8, -0.7, 0.0], [0.9, -0.6, 0.1], [-0.1, 0.85, -0.2]])
N = unit(np.array([[0.3, 0.0, 1.0], [-0.2, 0.3, 1.0], [0.0, -0.4, 1.0]]))
MAT = Material(ambient=(0.1, 0.05, 0.02), diffuse=(0.5, 0.4, 0.3), specular=(0.3, 0.2, 0.6), shininess=12.0)
EYE = np.array([0.2, 0.1, 3.0])
CAMERA = Camera(eye=tuple(EYE), fov_y=45.0, width=40, height=40)  # test_shade's W × H
POINT = Light(kind="point", position=(0.5, 0.8, 1.5), ambient=(0.2, 0.2, 0.2), diffuse=(0.9, 0.8, 0.7),
              specular=(0.6, 0.6, 0.6))
N_FACE = unit(np.cross(P[1] - P[0], P[2] - P[0]))


def _triangle(light, *, normals=None, material=MAT, camera=CAMERA, **render):
    obj = SceneObject(mesh=triangle_mesh(P, normals), normals="face" if normals is None else "file", material=material)
    return make_scene(objects=(obj,), lights=(light,), camera=camera, precision="double", **render)


def _covered(image):
    return image[image.max(axis=-1) > 0]


def _flat_colour(scene):
    """The one colour of a flat-shaded triangle's pixels (asserting there is one)."""
    px = _covered(phongref.render(scene)).astype(np.float64)
    assert len(px) > 100
    np.testing.assert_allclose(px, np.broadcast_to(px[0], px.shape), atol=1e-7)
    return px[0]


# ---- Gouraud clamped per vertex -----------------------------------------------------------

def test01_vertex_clamp_clamps_each_vertex_colour_then_interpolates():
    bright = replace(POINT, diffuse=(2.5, 1.2, 0.5), specular=(0.2, 0.2, 0.2))
    colours = model(P, N, eye=EYE, lights=(bright,), material=MAT)
    assert colours.max() > 1.1 and colours[:, 0].min() < 1.0  # one vertex saturates, another does not
    org, d = pixel_rays(CAMERA)
    _, b = hit_triangle(org, d)
    inside = (b > 1e-3).all(-1)
    vertex = np.einsum("hwk,kc->hwc", b, np.clip(colours, 0.0, 1.0))
    pixel = np.clip(np.einsum("hwk,kc->hwc", b, colours), 0.0, 1.0)
    got = phongref.render(_triangle(bright, normals=N, shading="gouraud", gouraud_clamp="vertex")).astype(np.float64)
    default = phongref.render(_triangle(bright, normals=N, shading="gouraud")).astype(np.float64)
    assert inside.sum() > 200
    assert np.abs(got - vertex)[inside].max() < 2e-6
    assert np.abs(default - pixel)[inside].max() < 2e-6
    assert np.abs(vertex - pixel)[inside].max() > 0.03  # the two clamps are different answers here
    # within [0, 1] everywhere, the two clamps agree bit for bit
    dim = replace(POINT, diffuse=(0.5, 0.5, 0.5))
    assert model(P, N, eye=EYE, lights=(dim,), material=MAT).max() < 1.0
    np.testing.assert_array_equal(
        phongref.render(_triangle(dim, normals=N, shading="gouraud", gouraud_clamp="vertex")),
        phongref.render(_triangle(dim, normals=N, shading="gouraud")))


# ---- attenuation 1/(kc + kl·d + kq·d²), and of the ambient term -----------------------------

@pytest.mark.parametrize("ambient_too", [False, True])
def test02_attenuation_divides_by_the_polynomial_at_the_point(ambient_too):
    k = (0.5, 0.3, 0.2)
    light = replace(POINT, attenuation=k, attenuate_ambient=ambient_too)
    c = P.mean(axis=0)
    d = np.linalg.norm(np.subtract(light.position, c))
    f = 1.0 / (k[0] + k[1] * d + k[2] * d * d)
    dark = replace(POINT, ambient=(0.0, 0.0, 0.0))
    lit = model(c, N_FACE, eye=EYE, lights=(dark,), material=MAT)[0]
    ambient = np.multiply(MAT.ambient, POINT.ambient)
    expected = ambient * (f if ambient_too else 1.0) + lit * f
    got = _flat_colour(_triangle(light, shading="flat"))
    np.testing.assert_allclose(got, expected, atol=1e-7)
    np.testing.assert_allclose(got, model(c, N_FACE, eye=EYE, lights=(light,), material=MAT, attenuate=True)[0],
                               atol=1e-7)
    assert abs(f - 1.0) > 0.1 and np.abs(got - _flat_colour(_triangle(POINT, shading="flat"))).min() > 0.001


def test03_inverse_square_is_attenuation_0_0_1_and_ambient_needs_positions():
    for shading in ("flat", "gouraud", "phong"):
        spelled = phongref.render(_triangle(replace(POINT, attenuation=(0.0, 0.0, 1.0)), normals=N, shading=shading))
        falloff = phongref.render(_triangle(replace(POINT, falloff="inverse_square"), normals=N, shading=shading))
        np.testing.assert_array_equal(spelled, falloff)
    # an ambient-only scene needs no positions, unless the ambient term is attenuated
    dark = Material(ambient=0.3, diffuse=0.0, specular=0.0)
    assert not requirements(_triangle(replace(POINT, attenuation=(0.1, 1.0, 0.0)), material=dark)).positions
    dimmed = _triangle(replace(POINT, attenuation=(0.1, 1.0, 0.0), attenuate_ambient=True), material=dark,
                       shading="phong", normals=N)
    assert requirements(dimmed).positions and not requirements(dimmed).normals
    org, d = pixel_rays(CAMERA)
    X, b = hit_triangle(org, d)
    inside = (b > 1e-3).all(-1)
    dist = np.linalg.norm(np.subtract(POINT.position, X), axis=-1, keepdims=True)
    expected = 0.3 * np.asarray(POINT.ambient) / (0.1 + dist)
    got = phongref.render(dimmed).astype(np.float64)
    assert np.abs(got - expected)[inside].max() < 2e-6 and np.ptp(expected[inside]) > 0.01


# ---- flat shading with the provoking vertex's own normal ------------------------------------

@pytest.mark.parametrize("at, corner", [("first", 0), ("last", 2)])
def test04_flat_normal_vertex_is_the_provoking_vertex_gouraud_colour(at, corner):
    gouraud = model(P, N, eye=EYE, lights=(POINT,), material=MAT)  # the Gouraud colour of each vertex
    got = _flat_colour(_triangle(POINT, normals=N, shading="flat", flat_at=at, flat_normal="vertex"))
    np.testing.assert_allclose(got, gouraud[corner], atol=1e-7)
    face = _flat_colour(_triangle(POINT, normals=N, shading="flat", flat_at=at))
    np.testing.assert_allclose(face, model(P[corner], N_FACE, eye=EYE, lights=(POINT,), material=MAT)[0], atol=1e-7)
    assert np.abs(got - face).max() > 0.01  # the face normal is another answer
    assert requirements(_triangle(POINT, normals=N, shading="flat", flat_at=at, flat_normal="vertex")).vertex_normals
    assert not requirements(_triangle(POINT, normals=N, shading="flat", flat_at=at)).vertex_normals


# ---- physically based engines' Phong: n·l, the (α + 2)/8 lobe, Schlick's Fresnel ------------

def test05_specular_nl_and_the_brdf_normalization_scale_the_specular_term():
    c = P.mean(axis=0)
    dull = replace(MAT, specular=(0.0, 0.0, 0.0))
    rest = model(c, N_FACE, eye=EYE, lights=(POINT,), material=dull)[0]
    plain = model(c, N_FACE, eye=EYE, lights=(POINT,), material=MAT)[0]
    ndl = float(np.dot(N_FACE, unit(np.subtract(POINT.position, c))))
    assert 0.1 < ndl < 0.95
    got = _flat_colour(_triangle(POINT, shading="flat", specular_nl=True))
    np.testing.assert_allclose(got - rest, (plain - rest) * ndl, atol=1e-7)
    for specular in ("phong", "blinn"):
        plain = model(c, N_FACE, eye=EYE, lights=(POINT,), material=MAT, specular=specular)[0]
        got = _flat_colour(_triangle(POINT, shading="flat", specular=specular, specular_normalization="brdf"))
        np.testing.assert_allclose(got - rest, (plain - rest) * (MAT.shininess + 2.0) / 8.0, atol=1e-7)
        assert np.abs(got - plain).max() > 0.01


def test06_schlick_fresnel_is_rs_where_v_dot_h_is_1_and_its_formula_elsewhere():
    # a viewer and a light both at infinity along the view axis: l = v, so h = v and v·h = 1: F = Rs
    ortho = Camera(projection="orthographic", eye=(0.0, 0.0, 3.0), ortho_height=2.2, width=40, height=40)
    head_on = Light(kind="directional", direction=(0.0, 0.0, -1.0), ambient=0.1, diffuse=0.6, specular=0.7)
    obj = SceneObject(mesh=triangle_mesh(P), normals="face", material=MAT)
    scene = make_scene(objects=(obj,), lights=(head_on,), camera=ortho, shading="flat", precision="double")
    np.testing.assert_allclose(phongref.render(scene.with_render(fresnel="schlick")), phongref.render(scene),
                               atol=1e-7)
    assert _covered(phongref.render(scene)).max() > 0.3
    # elsewhere: F = Rs + (1 − Rs)(1 − v·h)^5 per channel, here seen and lit obliquely (v·h ≈ 0.4)
    c = P.mean(axis=0)
    eye = np.array([-2.0, 1.5, 1.6])
    oblique = Camera(eye=tuple(eye), fov_y=45.0, width=40, height=40)
    grazing = Light(kind="point", position=(3.0, -2.5, 1.0), diffuse=0.0, specular=1.0)
    v, l = unit(eye - c), unit(np.subtract(grazing.position, c))
    assert 0.3 < np.dot(v, unit(l + v)) < 0.5 and np.dot(N_FACE, l) > 0.1  # lit, in front of the face
    for rs in (MAT.specular, (0.0, 0.0, 0.0)):  # a black Rs still reflects (1 − v·h)^5 of the light
        m = replace(MAT, specular=rs, shininess=1.0)
        got = _flat_colour(_triangle(grazing, material=m, camera=oblique, shading="flat", specular="blinn",
                                     fresnel="schlick"))
        expected = model(c, N_FACE, eye=eye, lights=(grazing,), material=m, specular="blinn", fresnel=True)[0]
        np.testing.assert_allclose(got, expected, atol=1e-7)
        plain = model(c, N_FACE, eye=eye, lights=(grazing,), material=m, specular="blinn")[0]
        assert np.abs(got - plain).min() > 0.01
    # so the specular term is traced for a black Rs under Fresnel only
    black = replace(MAT, specular=(0.0, 0.0, 0.0))
    assert requirements(_triangle(POINT, material=black, fresnel="schlick")).lights[0][1]
    assert not requirements(_triangle(POINT, material=black)).lights[0][1]


# ---- sub-pixel snapping of window coordinates ------------------------------------------------

#: 32 × 32 pixels of 1 world unit: window x = X + 16, y = 16 − Y, exactly.
GRID = Camera(projection="orthographic", eye=(0.0, 0.0, 5.0), ortho_height=32.0, width=32, height=32)
OFF_GRID = np.array([[-9.37, -7.81, 0.0], [11.13, -3.41, 0.0], [-1.93, 10.55, 0.0]])
AMBIENT = Light(kind="directional", direction=(0.0, 0.0, -1.0), ambient=1.0, diffuse=0.0, specular=0.0)


def _grid_triangle(P, **render):
    obj = SceneObject(mesh=triangle_mesh(P), normals="face", material=Material(ambient=0.5))
    return make_scene(objects=(obj,), lights=(AMBIENT,), camera=GRID, shading="flat", **render)


def _snapped(P, bits):
    g = 2.0 ** bits
    x, y = np.round((P[:, 0] + 16.0) * g) / g - 16.0, 16.0 - np.round((16.0 - P[:, 1]) * g) / g
    return np.stack([x, y, P[:, 2]], axis=1)


@pytest.mark.parametrize("bits", [1, 2, 4])
def test07_snapping_draws_the_snapped_triangle(bits):
    snapped = phongref.render(_grid_triangle(OFF_GRID, snap_bits=bits))
    moved = phongref.render(_grid_triangle(_snapped(OFF_GRID, bits)))
    plain = phongref.render(_grid_triangle(OFF_GRID))
    np.testing.assert_array_equal(snapped, moved)
    assert (snapped.max(-1) > 0).sum() > 100
    if bits <= 2:  # a coarse grid moves some pixel centre across an edge
        assert ((snapped.max(-1) > 0) != (plain.max(-1) > 0)).any()
    # a triangle already on the grid is drawn bit-identically, and snap_bits = 0 is no snapping
    on_grid = _snapped(OFF_GRID, bits)
    np.testing.assert_array_equal(phongref.render(_grid_triangle(on_grid, snap_bits=bits)), moved)
    np.testing.assert_array_equal(phongref.render(_grid_triangle(OFF_GRID, snap_bits=0)), plain)


@pytest.mark.parametrize("bits", [1, 4, 8])
def test08_a_snapped_closed_mesh_stays_watertight(bits):
    from phongref.raster.pipeline import coverage_counts

    sphere = SceneObject(mesh={"generator": "icosphere", "subdivisions": 3}, normals="analytic")
    scene = make_scene(objects=(sphere,), camera=Camera(width=96, height=96, fov_y=40.0), snap_bits=bits)
    front, back = coverage_counts(scene)
    covered = front > 0
    assert covered.sum() > 2000
    assert front.max() == 1 and back.max() == 1  # no pixel centre covered twice by either side
    np.testing.assert_array_equal(front > 0, back > 0)  # and no crack: the back side shows through none


# ---- the references render them alike ---------------------------------------------------------

_BRIGHT = Light(kind="point", position=(2.0, 2.0, 3.0), ambient=0.2, diffuse=2.0)
_NEAR = Light(kind="point", position=(2.0, 2.0, 3.0), ambient=0.6, attenuation=(0.5, 0.3, 0.1))
_LIT = Light(kind="point", position=(2.0, 2.0, 3.0), ambient=0.2)
_BEHIND = Light(kind="point", position=(2.5, 0.5, -2.5), ambient=0.2)  # v·h small: Fresnel acts
#: (render settings, light) per case; the option's default is what the case is measured against.
REFERENCE_CASES = {
    "vertex_clamp-gouraud": ({"shading": "gouraud", "gouraud_clamp": "vertex"}, _BRIGHT),
    **{f"attenuation-{m}": ({"shading": m}, _NEAR) for m in ("flat", "gouraud", "phong")},
    **{f"attenuated_ambient-{m}": ({"shading": m}, replace(_NEAR, attenuate_ambient=True))
       for m in ("flat", "gouraud", "phong")},
    "flat_vertex_normal-first": ({"shading": "flat", "flat_at": "first", "flat_normal": "vertex"}, _LIT),
    "flat_vertex_normal-last": ({"shading": "flat", "flat_at": "last", "flat_normal": "vertex"}, _LIT),
    **{f"specular_nl-{m}": ({"shading": m, "specular_nl": True}, _LIT) for m in ("flat", "gouraud", "phong")},
    **{f"fresnel-{m}": ({"shading": m, "fresnel": "schlick", "specular": "blinn"}, _BEHIND)
       for m in ("flat", "gouraud", "phong")},
    **{f"brdf-{m}": ({"shading": m, "specular_normalization": "brdf"}, _LIT) for m in ("flat", "gouraud", "phong")},
}
_PLAIN = {"gouraud_clamp": "pixel", "flat_normal": "face", "specular_nl": False, "fresnel": "none",
          "specular_normalization": "none"}


def _reference_scene(case):
    render, light = REFERENCE_CASES[case]
    obj = SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                      material=Material(shininess=8.0))
    return make_scene(objects=(obj,), lights=(light,), camera=Camera(width=48, height=48), **render)


@pytest.mark.parametrize("backend", ["pyrender", "mitsuba"])
@pytest.mark.parametrize("case", list(REFERENCE_CASES))
def test09_references_render_the_conventions_alike(backend, case):
    scene = _reference_scene(case)
    raster = phongref.render(scene)
    plain = replace(scene, render=replace(scene.render, **{k: v for k, v in _PLAIN.items()
                                                           if k != "flat_normal" or "flat_at" in REFERENCE_CASES[case][0]}),
                    lights=tuple(replace(L, attenuation=None, attenuate_ambient=False) for L in scene.lights))
    assert np.abs(raster - phongref.render(plain)).max() > 0.02  # the option changes the image
    m = compare(raster, phongref.render(scene, backend=backend))
    assert m["within_1lsb"] >= 0.998 and (raster.max(-1) > 0).mean() > 0.2, m


def test10_mitsubas_own_bsdf_and_the_exact_surface_render_them_too():
    from phongref.references import coverage_mask

    light = Light(kind="directional", direction=(-0.4, -0.5, -1), diffuse=(0.9, 0.8, 0.7), specular=(0.9, 0.8, 0.7))
    shiny = Material(ambient=(0, 0, 0), diffuse=(0.6, 0.3, 0.3), specular=(0.4, 0.4, 0.4), shininess=24.0)
    obj = SceneObject(mesh={"generator": "icosphere", "subdivisions": 3}, normals="analytic", material=shiny)
    for render in ({"specular_nl": True}, {"fresnel": "schlick", "specular": "blinn"},
                   {"specular_normalization": "brdf"}):
        scene = make_scene(objects=(obj,), lights=(light,), **render)
        physics, ours = phongref.render(scene, backend="mitsuba-bsdf"), phongref.render(scene)
        assert np.abs(ours - phongref.render(make_scene(objects=(obj,), lights=(light,)))).max() > 0.02
        m = compare(physics, ours, mask_test=coverage_mask(scene, "mitsuba-bsdf"),
                    mask_reference=coverage_mask(scene, "raster"))
        assert m["ssim"] >= 0.99 and m["iou"] >= 0.999, (render, m)
    # the smooth surface: the model's new options go through the same model
    fine = SceneObject(mesh={"generator": "icosphere", "subdivisions": 6}, normals="analytic", material=shiny)
    near = Light(kind="point", position=(1.5, 1.5, 2.5), ambient=0.3, attenuation=(0.2, 0.3, 0.1),
                 attenuate_ambient=True)
    for lights, render in (((near,), {}), ((light,), {"specular_nl": True, "fresnel": "schlick",
                                                       "specular_normalization": "brdf"})):
        scene = make_scene(objects=(fine,), lights=lights, **render)
        ours, truth = phongref.render(scene), phongref.render(scene, backend="truth")
        m = compare(ours, truth, mask_test=ours.max(-1) > 0, mask_reference=truth.max(-1) > 0)
        assert m["within_1lsb"] >= 0.99 and m["ssim"] >= 0.999 and (ours.max(-1) > 0).mean() > 0.1, (render, m)


def test11_what_cannot_be_stated_is_refused_by_name():
    scene = make_scene()
    for backend in ("pyrender", "mitsuba", "mitsuba-bsdf", "truth", "pyrender-seed"):
        with pytest.raises(phongref.SceneError, match=rf"render\.snap_bits = 4: backend '{backend}' honours"):
            phongref.BACKENDS[backend].check(scene.with_render(snap_bits=4))
    seedless = make_scene(shading="gouraud")
    for name, value in (("gouraud_clamp", "vertex"), ("specular_nl", True), ("fresnel", "schlick"),
                        ("specular_normalization", "brdf")):
        with pytest.raises(phongref.SceneError, match=rf"render\.{name}"):
            phongref.render(seedless.with_render(**{name: value}), backend="pyrender-seed")
    with pytest.raises(phongref.SceneError, match=r"lights\[0\]\.attenuation"):
        phongref.render(replace(seedless, lights=(_NEAR,)), backend="pyrender-seed")
    flat = make_scene(shading="flat", flat_at="last", flat_normal="vertex",
                      lights=(Light(kind="directional", direction=(0, 0, -1)),))
    with pytest.raises(phongref.SceneError, match=r"render\.flat_normal"):
        phongref.render(flat, backend="mitsuba-bsdf")
