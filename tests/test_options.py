"""The conventions other renderers choose differently, as scene options: point-light falloff,
``render.flat_at`` (a corner, or every fragment), ``render.pixel_offset``, ``render.two_sided``,
``render.viewer`` and ``render.specular_normalization``. Closed forms first, then the references agree."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import phongref
from phongref import Camera, Light, Material, SceneError, SceneObject, SceneWarning, Transform
from phongref.metrics import compare

from conftest import make_scene, model, triangle_mesh, unit
from test_shade import hit_triangle, pixel_rays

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


# ---- flat_at = "fragment", two_sided, viewer, specular_normalization (issue 20) ----------------

N_FACE = unit(np.cross(P[1] - P[0], P[2] - P[0]))
POINT = Light(kind="point", position=(0.5, 0.8, 1.5), ambient=(0.2, 0.2, 0.2), diffuse=(0.9, 0.8, 0.7),
              specular=(0.6, 0.6, 0.6))


def _mask(image):
    return image.max(axis=-1) > 0


@pytest.mark.parametrize("per", ["triangle", "polygon"])
def test07_flat_at_fragment_is_the_model_at_each_sample_with_the_face_normal(per):
    obj = SceneObject(mesh=triangle_mesh(P), normals="face", material=MAT, flat_per=per)
    scene = make_scene(objects=(obj,), lights=(POINT,), camera=CAMERA, shading="flat", flat_at="fragment")
    image = phongref.render(scene)
    X, _ = hit_triangle(*pixel_rays(CAMERA))  # each pixel centre's point on the triangle's plane
    covered = _mask(image)
    assert covered.sum() > 100
    # one triangle: its polygon's Newell normal is its face normal
    expected = model(X[covered], N_FACE, eye=EYE, lights=(POINT,), material=MAT)
    np.testing.assert_allclose(image[covered], expected, atol=2e-5)
    centroid = phongref.render(scene.with_render(flat_at="centroid"))[covered]
    assert np.abs(image[covered] - centroid).max() > 0.01  # no longer one colour per triangle


#: Seen from behind (the triangle's front faces +z), lit from the eye's side, orthographic:
#: v, l and n are constant, so every mode's colour is one closed form.
BEHIND = Camera(projection="orthographic", eye=(0.2, 0.1, -3.0), ortho_height=2.5, width=40, height=40)
BACK_LIGHT = Light(kind="directional", direction=(0.3, -0.2, 1.0), ambient=(0.2, 0.2, 0.2), diffuse=(0.9, 0.8, 0.7),
                   specular=(0.6, 0.6, 0.6))


@pytest.mark.parametrize("shading, flat_at", [("flat", "centroid"), ("flat", "fragment"), ("gouraud", "centroid"),
                                              ("phong", "centroid")])
def test08_two_sided_lights_a_back_face_with_minus_n(shading, flat_at):
    obj = SceneObject(mesh=triangle_mesh(P, normals=[N_FACE] * 3), normals="file", material=MAT)
    scene = make_scene(objects=(obj,), lights=(BACK_LIGHT,), camera=BEHIND, shading=shading, flat_at=flat_at,
                       cull="none", two_sided=True)
    view = -np.asarray(BEHIND.eye)
    px = _covered(phongref.render(scene))
    assert len(px) > 100
    lit = model(P[0], -N_FACE, eye=None, viewer_dir=view, lights=(BACK_LIGHT,), material=MAT)[0]
    np.testing.assert_allclose(px, np.broadcast_to(lit, px.shape), atol=2e-6)
    one_sided = _covered(phongref.render(scene.with_render(two_sided=False)))
    away = model(P[0], N_FACE, eye=None, viewer_dir=view, lights=(BACK_LIGHT,), material=MAT)[0]
    np.testing.assert_allclose(one_sided, np.broadcast_to(away, px.shape), atol=2e-6)  # n faces away: ambient only
    assert np.abs(lit - away).max() > 0.3
    # seen from the front, two-sided lighting changes nothing (bit for bit)
    front = make_scene(objects=(obj,), lights=(POINT,), camera=CAMERA, shading=shading, flat_at=flat_at, cull="none")
    seen = phongref.render(front)
    assert len(_covered(seen)) > 100  # (not two blank frames)
    np.testing.assert_array_equal(phongref.render(front.with_render(two_sided=True)), seen)


def test09_two_sided_gouraud_interpolates_the_vertex_colours_for_minus_n():
    """Fixed-function GL's two-sided Gouraud: per-vertex colours for −n, interpolated across the back face."""
    normals = unit(np.array([[0.3, 0.0, 1.0], [-0.2, 0.3, 1.0], [0.0, -0.4, 1.0]]))
    obj = SceneObject(mesh=triangle_mesh(P, normals=normals), normals="file", material=MAT)
    cam = Camera(eye=(0.2, 0.1, -3.0), fov_y=45.0, width=40, height=40)
    light = Light(kind="point", position=(0.5, 0.8, -1.5), ambient=(0.2, 0.2, 0.2), diffuse=(0.9, 0.8, 0.7),
                  specular=(0.6, 0.6, 0.6))
    scene = make_scene(objects=(obj,), lights=(light,), camera=cam, shading="gouraud", cull="none", two_sided=True)
    image = phongref.render(scene)
    _, bary = hit_triangle(*pixel_rays(cam))
    covered = _mask(image)
    assert covered.sum() > 100
    corners = model(P, -normals, eye=np.asarray(cam.eye), lights=(light,), material=MAT)  # [3, 3]
    np.testing.assert_allclose(image[covered], bary[covered] @ corners, atol=2e-5)


@pytest.mark.parametrize("viewer, projection", [("local", "orthographic"), ("infinite", "perspective")])
def test10_viewer_local_or_at_infinity_under_either_projection(viewer, projection):
    # the triangle off the view axis, so that the eye's direction and the view direction differ
    obj = SceneObject(mesh=triangle_mesh(P * 0.5 + [0.9, 0.0, 0.0]), normals="face", material=MAT)
    cam = Camera(projection=projection, eye=(0.0, 0.0, 3.0), fov_y=60.0, ortho_height=4.0, width=40, height=40)
    scene = make_scene(objects=(obj,), lights=(POINT,), camera=cam, shading="flat", viewer=viewer)
    c = (P * 0.5 + [0.9, 0.0, 0.0]).mean(axis=0)
    at_eye = model(c, N_FACE, eye=np.asarray(cam.eye), lights=(POINT,), material=MAT)[0]
    at_infinity = model(c, N_FACE, eye=None, viewer_dir=-np.asarray(cam.eye), lights=(POINT,), material=MAT)[0]
    expected = at_eye if viewer == "local" else at_infinity
    px = _covered(phongref.render(scene))
    assert len(px) > 20
    np.testing.assert_allclose(px, np.broadcast_to(expected, px.shape), atol=2e-6)
    assert np.abs(at_eye - at_infinity).max() > 0.01  # "auto" would have given the other one
    auto = _covered(phongref.render(scene.with_render(viewer="auto")))
    np.testing.assert_allclose(auto, np.broadcast_to(at_infinity if viewer == "local" else at_eye, px.shape),
                               atol=2e-6)


@pytest.mark.parametrize("specular, k", [("phong", 2.0), ("blinn", 8.0)])
def test11_energy_normalization_scales_the_specular_term(specular, k):
    scene = _flat_triangle(POINT, specular=specular, specular_normalization="energy")
    c = P.mean(axis=0)
    expected = model(c, N_FACE, eye=EYE, lights=(POINT,), material=MAT, specular=specular, normalization="energy")[0]
    px = _covered(phongref.render(scene))
    assert len(px) > 100
    np.testing.assert_allclose(px, np.broadcast_to(expected, px.shape), atol=2e-6)
    dull = replace(MAT, specular=(0.0, 0.0, 0.0))
    rest = model(c, N_FACE, eye=EYE, lights=(POINT,), material=dull)[0]
    plain = model(c, N_FACE, eye=EYE, lights=(POINT,), material=MAT, specular=specular)[0]
    np.testing.assert_allclose(expected - rest, (plain - rest) * (MAT.shininess + k) / (k * np.pi), atol=1e-12)
    assert np.abs(expected - plain).max() > 0.01


def test12_only_what_the_options_need_is_computed():
    from phongref.geometry import requirements

    lam = Light(kind="directional", direction=(0.0, 0.0, -1.0))
    ortho = Camera(projection="orthographic")
    assert not requirements(make_scene(lights=(lam,), camera=ortho)).positions
    assert requirements(make_scene(lights=(lam,), camera=ortho, viewer="local")).positions  # v = eye − p
    assert requirements(make_scene(lights=(lam,))).positions
    assert not requirements(make_scene(lights=(lam,), viewer="infinite")).positions
    assert not requirements(make_scene()).two_sided
    assert requirements(make_scene(cull="none", two_sided=True)).two_sided
    dark = SceneObject(mesh={"generator": "cube"}, material=Material(diffuse=0.0, specular=0.0))
    assert not requirements(make_scene(objects=(dark,), cull="none", two_sided=True)).two_sided  # no normals


#: The references on each option, in each mode it affects: (render settings, camera, mesh).
_OPEN = {"generator": "cylinder", "radius": 0.7, "height": 1.2, "cols": 16}
_ABOVE = Camera(eye=(0.0, 2.2, 2.4), fov_y=45.0, width=48, height=48)
_ORTHO = Camera(projection="orthographic", eye=(0.0, 0.4, 3.2), ortho_height=2.6, width=48, height=48)
OPTION_CASES = {
    "flat_fragment": ({"shading": "flat", "flat_at": "fragment"}, None, None),
    **{f"two_sided-{m}": ({"shading": m, "cull": "none", "two_sided": True}, _ABOVE, _OPEN)
       for m in ("flat", "gouraud", "phong")},
    "two_sided-flat_fragment": ({"shading": "flat", "flat_at": "fragment", "cull": "none", "two_sided": True},
                                _ABOVE, _OPEN),
    **{f"viewer_local-{m}": ({"shading": m, "viewer": "local"}, _ORTHO, None) for m in ("flat", "gouraud", "phong")},
    **{f"viewer_infinite-{m}": ({"shading": m, "viewer": "infinite"}, None, None) for m in ("flat", "gouraud", "phong")},
    **{f"energy-{m}": ({"shading": m, "specular_normalization": "energy"}, None, None)
       for m in ("flat", "gouraud", "phong")},
    "energy-blinn": ({"shading": "phong", "specular": "blinn", "specular_normalization": "energy"}, None, None),
}
_DEFAULTS = {"flat_at": "centroid", "two_sided": False, "viewer": "auto", "specular_normalization": "none"}


@pytest.mark.parametrize("backend", ["pyrender", "mitsuba"])
@pytest.mark.parametrize("case", list(OPTION_CASES))
def test13_references_render_the_new_options_alike(backend, case):
    render, camera, mesh = OPTION_CASES[case]
    obj = SceneObject(mesh=mesh or {"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                      material=Material(shininess=8.0))
    scene = make_scene(objects=(obj,), camera=camera or Camera(width=48, height=48), **render)
    raster = phongref.render(scene)
    base = phongref.render(scene.with_render(**{k: v for k, v in _DEFAULTS.items() if k in render}))
    assert np.abs(raster - base).max() > 0.02  # the option changes the image
    m = compare(raster, phongref.render(scene, backend=backend))
    assert m["within_1lsb"] >= 0.998, m


def test14_mitsuba_bsdf_and_truth_take_what_they_can_represent():
    from phongref.references import coverage_mask

    light = Light(kind="directional", direction=(-0.4, -0.5, -1), diffuse=(0.9, 0.8, 0.7), specular=(0.9, 0.8, 0.7))
    shiny = Material(ambient=(0, 0, 0), diffuse=(0.6, 0.3, 0.3), specular=(0.4, 0.4, 0.4), shininess=24.0)
    obj = SceneObject(mesh={"generator": "icosphere", "subdivisions": 3}, normals="analytic", material=shiny)
    for render in ({"specular_normalization": "energy"}, {"shading": "flat", "flat_at": "fragment"}):
        scene = make_scene(objects=(obj,), lights=(light,), **render)
        physics = phongref.render(scene, backend="mitsuba-bsdf")
        m = compare(physics, phongref.render(scene), mask_test=coverage_mask(scene, "mitsuba-bsdf"),
                    mask_reference=coverage_mask(scene, "raster"))
        assert m["ssim"] >= 0.99 and m["iou"] >= 0.999, (render, m)
    scene = make_scene(objects=(obj,), lights=(light,))
    with pytest.raises(SceneError, match=r"render\.two_sided"):
        phongref.render(scene.with_render(cull="none", two_sided=True), backend="mitsuba-bsdf")
    with pytest.raises(SceneError, match=r"render\.viewer"):
        phongref.render(scene.with_render(viewer="infinite"), backend="mitsuba-bsdf")
    with pytest.raises(SceneError, match=r"render\.shading"):
        phongref.render(scene.with_render(shading="flat"), backend="mitsuba-bsdf")
    # the smooth surface: the viewer and the normalization go through the same model
    fine = SceneObject(mesh={"generator": "icosphere", "subdivisions": 6}, normals="analytic", material=shiny)
    for render in ({"specular_normalization": "energy"}, {"viewer": "infinite"}):
        scene = make_scene(objects=(fine,), lights=(light,), **render)
        ours, truth = phongref.render(scene), phongref.render(scene, backend="truth")
        m = compare(ours, truth, mask_test=ours.max(-1) > 0, mask_reference=truth.max(-1) > 0)
        assert m["within_1lsb"] >= 0.99 and m["ssim"] >= 0.999 and m["iou"] >= 0.99, (render, m)
        assert m["coverage"] > 0.1, (render, m)  # (not two blank frames)


def test15_bad_values_of_the_new_options_name_the_field():
    with pytest.raises(SceneError, match=r"render\.two_sided"):
        make_scene(two_sided="yes")
    with pytest.raises(SceneError, match=r"render\.viewer"):
        make_scene(viewer="near")
    with pytest.raises(SceneError, match=r"render\.specular_normalization"):
        make_scene(specular_normalization="physical")
    with pytest.raises(SceneError, match=r"render\.flat_at"):
        make_scene(flat_at="fragments")
    seedless = make_scene(shading="gouraud")
    for name, value in (("two_sided", True), ("viewer", "infinite"), ("viewer", "local"),
                        ("specular_normalization", "energy")):
        with pytest.raises(SceneError, match=rf"render\.{name}"):
            phongref.render(seedless.with_render(cull="none", **{name: value}), backend="pyrender-seed")


def test16_two_sided_with_back_culling_warns_once():
    from phongref import scene_from_dict

    data = {"render": {"two_sided": True}, "lights": [{"kind": "point", "position": [2, 2, 3]}],
            "objects": [{"mesh": {"generator": "icosphere", "subdivisions": 1}}]}
    with pytest.warns(SceneWarning, match="two_sided") as record:
        scene = scene_from_dict(data)
        phongref.render(scene)
    assert sum("two_sided" in str(w.message) for w in record) == 1
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene_from_dict({**data, "render": {"two_sided": True, "cull": "none"}})


def test17_inspect_reports_the_normal_view_and_specular_as_shaded():
    obj = SceneObject(mesh=triangle_mesh(P, normals=[N_FACE] * 3), normals="file", material=MAT)
    scene = make_scene(objects=(obj,), lights=(BACK_LIGHT,), camera=BEHIND, shading="gouraud", cull="none",
                       two_sided=True, specular_normalization="energy")
    got = phongref.inspect(scene, 20, 20)
    assert got["back_face"] is True and got["viewer"] == "infinite"
    for n in got["normal"]:
        np.testing.assert_allclose(n, -N_FACE, atol=1e-6)
    view = unit(-np.asarray(BEHIND.eye))
    for v in got["view"]:
        np.testing.assert_allclose(v, -view, atol=1e-6)
    plain = phongref.inspect(scene.with_render(specular_normalization="none"), 20, 20)
    k = (MAT.shininess + 2.0) / (2.0 * np.pi)
    np.testing.assert_allclose(got["lights"][0]["specular"], np.multiply(plain["lights"][0]["specular"], k), atol=1e-6)
    assert max(plain["lights"][0]["specular"]) > 0.01
    np.testing.assert_allclose(got["colour"], phongref.render(scene)[20, 20], atol=1e-6)
    # flat at fragments: the terms are the sample's own
    frag = phongref.inspect(_flat_triangle(POINT, flat_at="fragment"), 20, 20)
    assert frag["evaluated_at"] == "fragment" and frag["back_face"] is None
    np.testing.assert_allclose(frag["normal"], N_FACE, atol=1e-6)


def test18_the_reference_pack_carries_the_options(tmp_path):
    import json

    from phongref.export import export_case
    from phongref import load_scene

    scene = replace(make_scene(mesh={"generator": "icosphere", "subdivisions": 1}, shading="flat"), name="opts")
    scene = scene.with_render(flat_at="fragment", cull="none", two_sided=True, viewer="infinite",
                              specular_normalization="energy")
    export_case(scene, tmp_path)
    info = json.loads((tmp_path / "scene.json").read_text())
    assert info["render"]["two_sided"] is True and info["render"]["viewer"] == "infinite"
    assert "every pixel's own" in info["conventions"]["flat_at"] and "-n" in info["conventions"]["two_sided"]
    assert "at infinity" in info["conventions"]["viewer"] and "8 pi" in info["conventions"]["model"]
    again = load_scene(tmp_path / "scene.toml")
    assert again.render == scene.render
