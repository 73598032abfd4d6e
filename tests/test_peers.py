"""The established renderers as peers (issue 28): each peer's image against a numpy model of that
peer's own equations (tests/peer_models.py), its refusals, and agreement with phongref.

Every model check prints the share of interior pixels within one 8-bit code and the worst code
(``pytest -s`` shows them); a deliberately wrong model (one convention changed) must fail the
same check, so a wrong mapping cannot pass.
"""

from __future__ import annotations

import importlib.util
import re
import time
from dataclasses import replace

import numpy as np
import pytest

import phongref
from phongref import Camera, Light, Material, RenderSettings, Scene, SceneError, SceneObject, Transform
from phongref.references import peers

import peer_models
from conftest import backend_missing

#: The model check: interior pixels within one code, worst code, and pixels compared at least.
WITHIN, WORST, PIXELS = 0.999, 1, 150
#: A wrong model (one convention changed) must miss by this much on the same case.
WRONG_WITHIN, WRONG_WORST = 0.95, 3

SPHERE = SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                     material=Material(ambient=(0.2, 0.1, 0.1), diffuse=(0.7, 0.3, 0.3), specular=0.6, shininess=20.0))
TORUS = SceneObject(mesh={"generator": "torus", "rows": 12, "cols": 24}, normals="analytic",
                    transform=Transform(rotate_deg=(50, 20, 0)),
                    material=Material(ambient=(0.1, 0.2, 0.1), diffuse=(0.3, 0.6, 0.3), specular=0.5, shininess=40.0))
PLANE = SceneObject(mesh={"generator": "plane", "size": 2.2}, normals="analytic",
                    transform=Transform(rotate_deg=(-120, 25, 0)),
                    material=Material(ambient=0.15, diffuse=(0.5, 0.5, 0.8), specular=0.4, shininess=10.0))
PERSPECTIVE = Camera(width=80, height=64, eye=(0.6, 0.8, 3.2))
ORTHO = Camera(projection="orthographic", width=80, height=64, eye=(0.6, 0.8, 3.2), ortho_height=2.8)
POINT = Light(kind="point", position=(2, 2, 3), ambient=0.15, diffuse=(0.8, 0.7, 0.6), specular=0.9)
BRIGHT = Light(kind="point", position=(2, 2, 3), ambient=0.15, diffuse=(1.4, 1.2, 1.0), specular=1.0)
SUN = Light(kind="directional", direction=(1, -0.3, -0.6), ambient=(0.05, 0.05, 0.1), diffuse=(0.3, 0.3, 0.5),
            specular=0.5)
NEAR = Light(kind="point", position=(0.9, 0.9, 1.6), ambient=0.4, diffuse=(2.0, 1.8, 1.6), specular=1.5,
             falloff="inverse_square", attenuate_ambient=True)


def scene(obj, camera, lights, **render):
    return Scene(camera=camera, render=RenderSettings(**render), lights=tuple(lights), objects=(obj,))


def peer_session(backend, missing):
    """A peer fixture's body: skipped where ``missing`` names what is not installed, else the
    peer's name, its child processes stopped after the module."""
    if missing:
        pytest.skip(missing)
    yield backend
    peers.close()


# ---- gl-fixed ------------------------------------------------------------------------------

GL = {"shading": "gouraud", "specular": "blinn", "gouraud_clamp": "vertex"}
#: name → (scene, the wrong models that must fail on it)
GL_CASES = {
    "gouraud-point-perspective": (scene(SPHERE, PERSPECTIVE, [POINT], **GL), [{"global_ambient": 0.2}]),
    "gouraud-bright-clamped-per-vertex": (scene(SPHERE, PERSPECTIVE, [BRIGHT], **GL),
                                          [{"clamp_vertex": False}]),
    "gouraud-two-lights-orthographic": (scene(TORUS, ORTHO, [POINT, SUN], **GL), [{"local_viewer": True}]),
    "gouraud-local-viewer-orthographic": (scene(TORUS, ORTHO, [POINT, SUN], viewer="local", **GL),
                                          [{"local_viewer": False}]),
    "gouraud-inverse-square": (scene(SPHERE, PERSPECTIVE, [NEAR], **GL), [{"ambient_attenuated": False}]),
    "gouraud-linear-attenuation": (scene(SPHERE, PERSPECTIVE, [replace(NEAR, falloff="none", attenuation=(0.5, 0.3, 0.0))],
                                         **GL), [{"global_ambient": 0.2}]),
    "flat-last": (scene(SPHERE, PERSPECTIVE, [POINT], shading="flat", specular="blinn", flat_at="last"),
                  [{"flat_at": "first"}]),
    "flat-first-torus": (scene(TORUS, PERSPECTIVE, [POINT, SUN], shading="flat", specular="blinn", flat_at="first"),
                         [{"flat_at": "last"}]),
    "flat-last-vertex-normal": (scene(TORUS, PERSPECTIVE, [POINT, SUN], shading="flat", specular="blinn",
                                      flat_at="last", flat_normal="vertex"), [{"flat_normal": "face"}]),
    "gouraud-two-sided": (scene(PLANE, PERSPECTIVE, [POINT], cull="none", two_sided=True, **GL),
                          [{"two_sided": False}]),
    "gouraud-one-sided-back": (scene(PLANE, PERSPECTIVE, [POINT], cull="none", **GL), [{"two_sided": True}]),
}


@pytest.fixture(scope="module")
def gl_fixed():
    yield from peer_session("gl-fixed", backend_missing("gl-fixed"))


def check_model(name, image, model, ras, wrong_models, clip=True):
    got = peer_models.against_model(image, model, ras, clip=clip)
    print(f"\n{name}: {got['within_one_code']:.4f} within one code, worst code {got['worst_code']}, "
          f"{got['pixels']} px")
    assert got["pixels"] >= PIXELS, got
    assert got["within_one_code"] >= WITHIN and got["worst_code"] <= WORST, got
    for wrong, (codes, wras) in wrong_models:
        miss = peer_models.against_model(image, codes, wras, clip=clip)
        print(f"  wrong model {wrong}: {miss['within_one_code']:.4f} within one code, worst {miss['worst_code']}")
        assert miss["within_one_code"] < WRONG_WITHIN or miss["worst_code"] > WRONG_WORST, (wrong, miss)


def check_case(backend, cases, case, model, clip=True, **fixed):
    """The peer's image of ``cases[case]`` against ``model`` (a :mod:`peer_models` function called
    with ``fixed``) and against each of the case's wrong models (:func:`check_model`); the image."""
    sc, wrongs = cases[case]
    t0 = time.perf_counter()
    image = phongref.render(sc, backend=backend)
    seconds = time.perf_counter() - t0
    check_model(f"{backend} {case} ({seconds:.2f} s)", image, *model(sc, **fixed),
                [(w, model(sc, **{**fixed, **w})) for w in wrongs], clip=clip)
    return image


def assert_refused_scene(sc, backend, field, match=None):
    """The peer refuses ``sc`` with one SceneError naming ``field`` (and matching ``match``)."""
    with pytest.raises(SceneError, match=match) as err:
        phongref.render(sc, backend=backend)
    assert err.value.field == field, err.value


def assert_refused(base, backend, changes, match=None):
    """Each ``(render change, field)``: the peer refuses ``base`` so changed with one SceneError
    naming the field (and matching ``match``)."""
    for change, field in changes:
        assert_refused_scene(base.with_render(**change), backend, field, match)


def hide_module(monkeypatch, name):
    """``importlib.util.find_spec(name)`` finds nothing (the peer's runtime seems not installed)."""
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda n, *a: None if n == name else real(n, *a))


def assert_agrees_with_phongref(cases, backend, least):
    """phongref with the peer's conventions stated renders each case's peer image: within 1/255 and
    IoU ≥ 0.99 over more than ``least`` covered pixels."""
    from phongref.metrics import compare

    for case, (sc, _) in cases.items():
        ref = phongref.render(sc, backend=backend)
        ours = phongref.render(sc)
        mask = (ours != np.asarray(sc.render.background, dtype=np.float32)).any(axis=-1)
        m = compare(ours, ref, mask_test=mask, mask_reference=(ref > 0).any(axis=-1))
        print(f"\n{case}: within 1/255 {m['within_1lsb']:.4f}, iou {m['iou']:.4f}")
        assert mask.sum() > least and m["within_1lsb"] >= 0.99 and m["iou"] >= 0.99, (case, m)


@pytest.mark.parametrize("case", list(GL_CASES))
def test01_gl_fixed_matches_the_fixed_function_model(gl_fixed, case):
    flat_normal = GL_CASES[case][0].render.flat_normal
    check_case("gl-fixed", GL_CASES, case, peer_models.gl_fixed_image, flat_normal=flat_normal)


def test02_gl_fixed_refuses_other_conventions(gl_fixed):
    base = GL_CASES["gouraud-point-perspective"][0]
    assert_refused(base, "gl-fixed", ((dict(specular="phong"), "render.specular"),
                                      (dict(shading="flat", flat_at="centroid"), "render.flat_at"),
                                      (dict(highlight_guard=False), "render.highlight_guard"),
                                      (dict(specular_normalization="energy"), "render.specular_normalization"),
                                      (dict(pixel_offset=0.0), "render.pixel_offset"),
                                      (dict(shading="phong"), "render.shading")))
    assert_refused(base, "gl-fixed", ((dict(gouraud_clamp="pixel"), "render.gouraud_clamp"),
                                      (dict(shading="flat", flat_at="centroid"), "render.flat_at")),
                   match="--profile gl-fixed")
    unattenuated = replace(base, lights=(replace(NEAR, attenuate_ambient=False),))
    assert_refused_scene(unattenuated, "gl-fixed", "lights[0].attenuate_ambient", match="--profile gl-fixed")
    shiny = replace(base, objects=(replace(SPHERE, material=replace(SPHERE.material, shininess=200.0)),))
    assert_refused_scene(shiny, "gl-fixed", "objects[0].material.shininess")
    nine = replace(base, lights=(POINT,) * 9)
    with pytest.raises(SceneError, match="GL_MAX_LIGHTS"):
        phongref.render(nine, backend="gl-fixed")


def test03_gl_fixed_missing_runtime_is_a_scene_error(gl_fixed, monkeypatch):
    hide_module(monkeypatch, "OpenGL")
    assert_refused_scene(GL_CASES["flat-last"][0], "gl-fixed", "backend", match="PyOpenGL is not installed")


def test04_gl_fixed_agrees_with_phongref_under_its_conventions(gl_fixed):
    """phongref with the fixed function's conventions stated renders the fixed function's image."""
    assert_agrees_with_phongref(GL_CASES, "gl-fixed", 300)


# ---- vtk -----------------------------------------------------------------------------------

WHITE_POINT = Light(kind="point", position=(2, 2, 3), ambient=0.15, diffuse=(0.8, 0.7, 0.6), specular=(0.8, 0.7, 0.6))
WHITE_BRIGHT = Light(kind="point", position=(2, 2, 3), ambient=0.15, diffuse=(1.4, 1.2, 1.0), specular=(1.4, 1.2, 1.0))
WHITE_SUN = Light(kind="directional", direction=(1, -0.3, -0.6), ambient=(0.05, 0.05, 0.1), diffuse=(0.3, 0.3, 0.5),
                  specular=(0.3, 0.3, 0.5))
WHITE_NEAR = Light(kind="point", position=(0.9, 0.9, 1.6), ambient=0.3, diffuse=(2.0, 1.8, 1.6),
                   specular=(2.0, 1.8, 1.6), falloff="inverse_square")
VTK_CASES = {
    "phong-point-perspective": (scene(SPHERE, PERSPECTIVE, [WHITE_POINT]), [{"specular": "blinn"}]),
    "phong-bright": (scene(SPHERE, PERSPECTIVE, [WHITE_BRIGHT]), [{"specular": "blinn"}]),
    "phong-two-lights-orthographic-local": (scene(TORUS, ORTHO, [WHITE_POINT, WHITE_SUN], viewer="local"),
                                            [{"local_viewer": False}]),
    "phong-inverse-square": (scene(SPHERE, PERSPECTIVE, [WHITE_NEAR]), [{"attenuate_ambient": True}]),
    "flat-per-fragment": (scene(SPHERE, PERSPECTIVE, [WHITE_POINT], shading="flat", flat_at="fragment"),
                          [{"flat_at_centroid": True}]),
    "flat-torus-orthographic": (scene(TORUS, ORTHO, [WHITE_POINT, WHITE_SUN], shading="flat", flat_at="fragment",
                                      viewer="local"), [{"specular": "blinn"}, {"local_viewer": False}]),
    "phong-two-sided": (scene(PLANE, PERSPECTIVE, [WHITE_POINT], cull="none", two_sided=True),
                        [{"two_sided": False}]),
}


@pytest.fixture(scope="module")
def vtk_peer():
    yield from peer_session("vtk", backend_missing("vtk"))


@pytest.mark.parametrize("case", list(VTK_CASES))
def test05_vtk_matches_its_shader_model(vtk_peer, case):
    check_case("vtk", VTK_CASES, case, peer_models.vtk_image)


def test06_vtk_gouraud_lights_per_fragment(vtk_peer):
    """Measured: VTK's SetInterpolationToGouraud draws the same pixels as SetInterpolationToPhong
    (its OpenGL2 shaders light every fragment), unlike per-vertex Gouraud — why the peer refuses
    ``render.shading = "gouraud"``."""
    from phongref.references import vtk_peer as vp

    sc = VTK_CASES["phong-point-perspective"][0]
    message = vp.payload(sc)
    phong, _ = peers.call("phongref.references.vtk_draw", "vtk", message)
    for o in message["objects"]:
        o["interpolation"] = "gouraud"
    gouraud, _ = peers.call("phongref.references.vtk_draw", "vtk", message)
    assert (phong > 0).any() and np.array_equal(phong, gouraud)
    per_vertex = np.rint(phongref.render(sc.with_render(shading="gouraud")) * 255)
    lit = (phong > 0).any(axis=-1)
    assert np.abs(per_vertex - gouraud)[lit].max() > 10  # per-vertex lighting is visibly another image
    with pytest.raises(SceneError, match=re.escape('honours render.shading = "flat" | "phong"')):
        phongref.render(sc.with_render(shading="gouraud"), backend="vtk")


def test07_vtk_refuses_other_conventions(vtk_peer):
    base = VTK_CASES["phong-point-perspective"][0]
    assert_refused(base, "vtk", ((dict(specular="blinn"), "render.specular"),
                                 (dict(highlight_guard=False), "render.highlight_guard")),
                   match="backend 'vtk' honours")
    assert_refused(base, "vtk", ((dict(shading="flat"), "render.flat_at"),
                                 (dict(cull="none"), "render.two_sided"),
                                 (dict(viewer="infinite"), "render.viewer")), match="--profile vtk")
    ortho = replace(base, camera=ORTHO)  # "auto" is a viewer at infinity under an orthographic camera
    assert_refused_scene(ortho, "vtk", "render.viewer")
    two_colours = replace(base, lights=(POINT,))  # Ls ≠ Ld: a vtkLight has one colour
    assert_refused_scene(two_colours, "vtk", "lights[0].specular")


def test08_vtk_missing_runtime_is_a_scene_error(vtk_peer, monkeypatch):
    hide_module(monkeypatch, "vtkmodules")
    assert_refused_scene(VTK_CASES["phong-point-perspective"][0], "vtk", "backend", match="VTK is not installed")


def test09_vtk_agrees_with_phongref_under_its_conventions(vtk_peer):
    assert_agrees_with_phongref(VTK_CASES, "vtk", 300)


# ---- three ---------------------------------------------------------------------------------

RIM = Light(kind="directional", direction=(-0.35, -0.3, 1.0), diffuse=2.5, specular=2.5)
RED = Material(ambient=(0.14, 0.06, 0.06), diffuse=(0.7, 0.3, 0.3), specular=(0.6, 0.6, 0.6), shininess=20.0)
GREEN = Material(ambient=(0.06, 0.12, 0.06), diffuse=(0.3, 0.6, 0.3), specular=(0.5, 0.5, 0.5), shininess=40.0)
BLUE = Material(ambient=(0.1, 0.1, 0.16), diffuse=(0.5, 0.5, 0.8), specular=(0.4, 0.4, 0.4), shininess=10.0)
THREE = {"specular": "blinn", "clamp": False, "specular_nl": True, "fresnel": "schlick",
         "specular_normalization": "brdf", "snap_bits": 4}
THREE_CASES = {
    "phong-point-perspective": (scene(replace(SPHERE, material=RED), PERSPECTIVE, [WHITE_POINT], **THREE),
                                [{"specular_nl": False}, {"normalization": False}]),
    "phong-bright-unclamped": (scene(replace(SPHERE, material=RED), PERSPECTIVE, [WHITE_BRIGHT], **THREE),
                               [{"normalization": False}]),
    "phong-two-lights-orthographic": (scene(replace(TORUS, material=GREEN), ORTHO, [WHITE_POINT, WHITE_SUN], **THREE),
                                      [{"local_viewer": True}]),
    "phong-inverse-square": (scene(replace(SPHERE, material=RED), PERSPECTIVE, [WHITE_NEAR], **THREE),
                             [{"specular_nl": False}]),
    "flat-per-fragment": (scene(replace(SPHERE, material=RED), PERSPECTIVE, [WHITE_POINT], shading="flat",
                                flat_at="fragment", **THREE), [{"specular_nl": False}]),
    "phong-grazing-fresnel": (scene(replace(SPHERE, material=replace(RED, specular=0.05, shininess=8.0)), PERSPECTIVE,
                                    [RIM], **THREE), [{"fresnel": "none"}]),
    "phong-two-sided": (scene(replace(PLANE, material=BLUE), PERSPECTIVE, [WHITE_POINT], cull="none", two_sided=True,
                              **THREE), [{"two_sided": False}]),
}


@pytest.fixture(scope="module")
def three_peer():
    yield from peer_session("three", backend_missing("three"))


@pytest.mark.parametrize("case", list(THREE_CASES))
def test10_three_matches_its_shader_chunks(three_peer, case):
    image = check_case("three", THREE_CASES, case, peer_models.three_image, clip=False)
    sc = THREE_CASES[case][0]
    schlick = peer_models.against_model(image, *peer_models.three_image(sc, fresnel="schlick"), clip=False)
    print(f"  exact Schlick (1 - v.h)^5 instead of three's exp2 form: {schlick['within_one_code']:.4f} within one "
          f"code, worst {schlick['worst_code']}")


def test11_three_refuses_other_conventions(three_peer):
    base = THREE_CASES["phong-point-perspective"][0]
    assert_refused(base, "three", ((dict(specular="phong"), "render.specular"),
                                   (dict(clamp=True), "render.clamp"),
                                   (dict(fresnel="none"), "render.fresnel"),
                                   (dict(specular_nl=False), "render.specular_nl")), match="backend 'three' honours")
    assert_refused(base, "three", ((dict(shading="flat"), "render.flat_at"),
                                   (dict(cull="none"), "render.two_sided"),
                                   (dict(viewer="infinite"), "render.viewer")), match="--profile three")
    odd = replace(base, objects=(replace(SPHERE, material=replace(RED, ambient=0.1, diffuse=(0.7, 0.0, 0.3))),))
    # three lights the ambient with Rd
    assert_refused_scene(odd, "three", "objects[0].material.ambient", match="diffuse colour")
    with pytest.raises(SceneError, match=re.escape('honours render.shading = "flat" | "phong"')):
        phongref.render(base.with_render(shading="gouraud"), backend="three")


def test12_three_missing_runtime_is_a_scene_error(three_peer, monkeypatch, tmp_path):
    from phongref.environment import three_dir, versions

    installed = versions()["three"]
    monkeypatch.setenv("PHONGREF_THREE_DIR", str(tmp_path / "nowhere"))
    assert_refused_scene(THREE_CASES["phong-point-perspective"][0], "three", "backend", match="not installed")
    # the version on record (phongref env, reports, a pack's made_by) is that of the three.js the peer runs
    assert versions()["three"] == "not installed" and installed != "not installed"
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "package.json").write_text('{"version": "0.0.1"}')
    monkeypatch.setenv("PHONGREF_THREE_DIR", str(tmp_path / "other"))
    assert three_dir() == tmp_path / "other" and versions()["three"] == "0.0.1"


def test13_three_agrees_with_phongref_under_its_conventions(three_peer):
    """phongref with three's conventions stated (n·l on the highlight, Schlick's Fresnel — three
    evaluates Epic's exp2 form of it —, the (α + 2)/8 normalization) renders three's float image."""
    assert_agrees_with_phongref(THREE_CASES, "three", 40)


# ---- profiles ------------------------------------------------------------------------------

PEER_FIXTURES = {"gl-fixed": "gl_fixed", "vtk": "vtk_peer", "three": "three_peer"}
#: per peer: a case of its own (its scene states no convention the profile does not) and the plain scene
PROFILE_CASES = {
    "gl-fixed": scene(SPHERE, PERSPECTIVE, [BRIGHT], shading="gouraud"),
    "vtk": scene(SPHERE, ORTHO, [WHITE_POINT, WHITE_SUN]),
    "three": scene(replace(SPHERE, material=RED), PERSPECTIVE, [WHITE_POINT]),
}


def test13b_a_fixed_function_image_of_a_phong_scene_is_the_profile_with_gouraud(gl_fixed, tmp_path):
    """OpenGL's fixed function has no per-pixel shading: its image of a scene asking for Phong is
    Gouraud under its conventions. The diagnosis tries each profile on the shading rows' variants
    where it does not explain alone: ``("profile gl-fixed", "gouraud_for_phong")`` first, its flags the
    profile and the shading, and ``phongref compare`` under them passes (a new user's trial found it unnamed)."""
    from phongref.comparison import compare_image
    from phongref.profiles import PROFILES, apply_profile

    asked = PROFILE_CASES["gl-fixed"].with_render(shading="phong")
    image = phongref.render(apply_profile(asked.with_render(shading="gouraud"), "gl-fixed"), backend="gl-fixed")
    failed = compare_image(asked, image, diagnose=True)
    first = failed.diagnosis[0]
    assert failed.failures and first.explains and first.causes == ("profile gl-fixed", "gouraud_for_phong")
    assert first.reproduce == ("--profile", "gl-fixed", "--set", "render.shading=gouraud") and first.profile == "gl-fixed"
    assert failed.verdict.startswith(f"FAIL: differs by the conventions of {PROFILES['gl-fixed'].renderer} + "
                                     "gouraud_for_phong (--profile gl-fixed --set render.shading=gouraud)"), failed.verdict
    assert not compare_image(apply_profile(asked.with_render(shading="gouraud"), "gl-fixed"), image).failures


def test14_profile_show_lists_every_value():
    from click.testing import CliRunner

    from phongref.cli import main
    from phongref.profiles import PROFILES

    for name, p in PROFILES.items():
        out = CliRunner().invoke(main, ["profile-show", name])
        assert out.exit_code == 0, out.output
        for key in (*p.render, *p.point_lights):
            assert key in out.output, (name, key)
    bad = CliRunner().invoke(main, ["profile-show", "opengl"])
    assert bad.exit_code == 2 and "expected one of 'gl-fixed', 'vtk', 'three'" in bad.output


def test15_a_scene_file_profile_fills_in_under_its_own_keys(tmp_path):
    from phongref import load_scene
    from phongref.profiles import PROFILES

    path = tmp_path / "s.toml"
    path.write_text('[render]\nprofile = "three"\nsnap_bits = 0\n[[lights]]\nposition = [1, 2, 3]\n'
                    'falloff = "inverse_square"\n[[objects]]\nmesh = { generator = "icosphere" }\n')
    sc = load_scene(path)
    for key, value in PROFILES["three"].render.items():
        if key == "snap_bits":
            assert sc.render.snap_bits == 0  # the table's own key wins
        elif key != "two_sided":  # two_sided acts only with cull = "none": left at its default
            assert getattr(sc.render, key) == value, key
    assert sc.render.two_sided is False
    gl = load_scene(path.write_text(path.read_text().replace('"three"', '"gl-fixed"')) and path)
    assert gl.lights[0].attenuate_ambient is True and gl.render.gouraud_clamp == "vertex"
    with pytest.raises(SceneError, match="render.profile"):
        load_scene(path.write_text(path.read_text().replace('"gl-fixed"', '"opengl"')) and path)


@pytest.mark.parametrize("peer", list(PROFILE_CASES))
def test16_each_peer_agrees_with_phongref_under_its_profile_only(peer, request):
    """The plain scene is refused by the peer (it states other conventions) and phongref's plain
    image is another image; under ``--profile`` the peer renders and agrees by the candidate verdict."""
    from phongref.metrics import compare
    from phongref.profiles import apply_profile
    from phongref.verdict import judge

    request.getfixturevalue(PEER_FIXTURES[peer])
    plain = PROFILE_CASES[peer]
    with pytest.raises(SceneError, match=f"backend '{peer}'"):
        phongref.render(plain, backend=peer)
    profiled = apply_profile(plain, peer)
    ref = phongref.render(profiled, backend=peer)
    bg = np.zeros(3, dtype=np.float32)
    cover = (ref != bg).any(axis=-1)
    candidate = {"ssim": 0.99, "iou": 0.99, "within_1lsb_interior": 0.99}  # the default candidate verdict
    ours = phongref.render(profiled)
    m = compare(ours, ref, mask_test=(ours != bg).any(axis=-1), mask_reference=cover)
    print(f"\n{peer} under --profile {peer}: ssim {m['ssim']:.5f}, within 1/255 interior "
          f"{m['within_1lsb_interior']:.4f}, iou {m['iou']:.4f}")
    assert cover.sum() > 500 and judge(m, candidate) == [], m
    plain_ours = phongref.render(plain)
    m0 = compare(plain_ours, ref, mask_test=(plain_ours != bg).any(axis=-1), mask_reference=cover)
    print(f"  phongref without the profile: within 1/255 interior {m0['within_1lsb_interior']:.4f}")
    assert judge(m0, candidate) != [], m0


def test17_cli_renders_a_peer_under_its_profile(tmp_path, gl_fixed):
    from click.testing import CliRunner

    from phongref.cli import main

    path = tmp_path / "s.toml"
    path.write_text('[camera]\nwidth = 32\nheight = 32\n[render]\nshading = "gouraud"\n[[lights]]\n'
                    'position = [2, 2, 3]\n[[objects]]\nmesh = { generator = "icosphere" }\n')
    refused = CliRunner().invoke(main, ["render", str(path), "--backend", "gl-fixed", "-o", str(tmp_path / "a.png")])
    assert refused.exit_code == 2 and "backend 'gl-fixed' honours" in refused.output
    ok = CliRunner().invoke(main, ["render", str(path), "--backend", "gl-fixed", "--profile", "gl-fixed",
                                   "-o", str(tmp_path / "b.png")])
    assert ok.exit_code == 0, ok.output
    assert (tmp_path / "b.png").stat().st_size > 100
    sets = CliRunner().invoke(main, ["render", str(path), "--backend", "gl-fixed", "--profile", "gl-fixed",
                                     "--set", "render.specular=phong", "-o", str(tmp_path / "c.png")])
    assert sets.exit_code == 2 and "render.specular" in sets.output  # --set wins over the profile
    assert "`--profile gl-fixed` states all of its conventions" in refused.output  # the registry's refusal says so
    # a reference that cannot draw a value the profile set says the profile set it (the user did not)
    other = CliRunner().invoke(main, ["compare", str(path), str(tmp_path / "b.png"), "--profile", "gl-fixed",
                                      "--reference", "mitsuba"])
    assert other.exit_code == 2 and "(--profile gl-fixed sets it" in other.output and "Traceback" not in other.output, other.output


@pytest.mark.parametrize("profile", ["gl-fixed", "vtk", "three"])
def test17b_profile_wins_over_a_file_that_spells_out_every_value(tmp_path, profile):
    """``--profile`` puts all of the profile's values over a scene file's, also those a file spells
    out (an exported pack's scene.toml writes every field): the conditional ones too (``two_sided``
    under ``cull = "none"``, ``flat_normal`` under ``flat_at = "last"``, an attenuated point light's
    ``attenuate_ambient``): the scene is the file's scene with ``apply_profile``; ``--set`` wins over both."""

    from phongref import load_scene
    from phongref.cli import _load
    from phongref.profiles import PROFILES, apply_profile
    import click

    path = tmp_path / "s.toml"
    p = PROFILES[profile]
    opposite = {"two_sided": not p.render["two_sided"], "flat_normal": "face" if p.render["flat_normal"] == "vertex" else "vertex"}
    path.write_text('[camera]\nwidth = 16\nheight = 16\n'
                    f'[render]\nshading = "flat"\ncull = "none"\nflat_at = "last"\n'
                    f'two_sided = {str(opposite["two_sided"]).lower()}\nflat_normal = "{opposite["flat_normal"]}"\n'
                    '[[lights]]\nposition = [2, 2, 3]\nattenuation = [1.0, 0.1, 0.0]\n'
                    f'attenuate_ambient = {str(not p.point_lights["attenuate_ambient"]).lower()}\n'
                    '[[objects]]\nmesh = { generator = "icosphere" }\n')
    with click.Context(click.Command("x")) as ctx:
        ctx.meta["phongref.profile"] = profile
        got = _load(path, ())
        later = _load(path, ("render.two_sided=" + str(opposite["two_sided"]).lower(),))
    want = apply_profile(load_scene(path), profile)
    assert got.render.two_sided == p.render["two_sided"] and got.lights[0].attenuate_ambient == p.point_lights["attenuate_ambient"]
    assert got.render == want.render and got.lights == want.lights
    assert later.render.two_sided == opposite["two_sided"]  # --set wins over the profile
    bad = tmp_path / "bad.toml"  # a malformed table is the parser's error, as without --profile
    bad.write_text('render = 5\n[camera]\nwidth = 8\nheight = 8\n[[objects]]\nmesh = { generator = "icosphere" }\n')
    with click.Context(click.Command("x")) as ctx, pytest.raises(SceneError, match="render = 5: expected a table"):
        ctx.meta["phongref.profile"] = profile
        _load(bad, ())
    if profile == "gl-fixed":  # flat_normal = "vertex" acts under flat_at = "last"
        assert got.render.flat_normal == "vertex"


@pytest.mark.parametrize("peer", list(PROFILE_CASES))
def test18_a_peers_image_fails_the_plain_scene_and_passes_under_its_profile(peer, request):
    """What `phongref compare` says of a peer's image: FAIL against the plain scene, naming the peer's
    profile first ("differs by the conventions of …"), PASS under ``--profile`` (the conventions the
    profile changes are listed by ``profile_changes`` and in the entry's detail)."""
    from phongref.comparison import compare_image
    from phongref.profiles import apply_profile, profile_changes

    request.getfixturevalue(PEER_FIXTURES[peer])
    plain = PROFILE_CASES[peer]
    profiled = apply_profile(plain, peer)
    image = phongref.render(profiled, backend=peer)
    changes = profile_changes(plain, peer)
    assert changes and all(before != after for _, before, after in changes)
    assert profile_changes(profiled, peer) == []
    failed = compare_image(plain, image, diagnose=True)
    passed = compare_image(profiled, image)
    first = failed.diagnosis[0] if failed.diagnosis else None
    print(f"\n{peer}: plain scene {'FAIL' if failed.failures else 'PASS'}, under --profile "
          f"{'FAIL' if passed.failures else 'PASS'}; the profile changes {[c[0] for c in changes]}; "
          f"today's diagnosis names first: {first}")
    assert failed.failures and not passed.failures, (failed.metrics, passed.metrics)
    # the diagnosis tries the profiles first and names this peer's: the verdict says so, it explains,
    # and its reproduce flags are the profile; no other profile passes
    from phongref.profiles import PROFILES

    single = [d for d in failed.diagnosis if d.explains and len(d.causes) == 1 and not d.profile]
    entry = next(d for d in failed.diagnosis if d.profile == peer)
    assert entry.explains and entry.reproduce == ("--profile", peer) and entry.causes == (f"profile {peer}",)
    assert all(path in entry.detail for path, _, _ in changes)
    assert [d.profile for d in failed.diagnosis if d.profile] == [peer]  # no other renderer's conventions pass
    if single:  # one convention explains alone: it is named first, the renderer after it
        assert first is single[0] and failed.verdict.startswith(f"FAIL: differs by known conventions: {first.causes[0]}")
    else:
        assert first is entry and failed.verdict.startswith(
            f"FAIL: differs by the conventions of {PROFILES[peer].renderer} (--profile {peer})"), failed.verdict
        assert any(not d.profile for d in failed.diagnosis[1:])  # followed by the individual conventions
    print(f"  diagnosis: {failed.verdict}; then {[d.causes for d in failed.diagnosis[1:4]]}")
    assert peer in failed.tried.profiles and "the profiles" in failed.tried.sentence()
