"""The references agree with the rasterizer: pyrender (OpenGL), Mitsuba ray casting, Mitsuba's own BSDFs."""

from __future__ import annotations

import pytest

import phongref
from phongref import BackendError, Camera, Light, Material, SceneError, SceneObject, Transform
from phongref.metrics import compare
from phongref.references import coverage_mask, opengl

from conftest import make_scene

TWO_LIGHTS = (Light(kind="point", position=(2, 2, 3), ambient=(0.1, 0.1, 0.1), diffuse=(0.8, 0.7, 0.6)),
              Light(kind="directional", direction=(1, -0.3, -0.6), ambient=(0.05, 0.05, 0.1), diffuse=(0.3, 0.3, 0.5),
                    specular=(0.5, 0.5, 0.5)))
OBJECTS = {
    "sphere": SceneObject(mesh={"generator": "icosphere", "subdivisions": 3}, normals="analytic",
                          material=Material(diffuse=(0.7, 0.3, 0.3))),
    "torus": SceneObject(mesh={"generator": "torus", "rows": 16, "cols": 32}, normals="analytic",
                         transform=Transform(rotate_deg=(50, 20, 0)), material=Material(diffuse=(0.3, 0.6, 0.3))),
    "cube": SceneObject(mesh={"generator": "cube", "size": 1.4}, normals="face",
                        transform=Transform(rotate_deg=(25, 35, 0)), material=Material(diffuse=(0.3, 0.3, 0.7))),
}
CAMERAS = {"perspective": Camera(width=96, height=80, eye=(0.6, 0.8, 3.2)),
           "orthographic": Camera(projection="orthographic", width=96, height=80, eye=(0.6, 0.8, 3.2), ortho_height=2.6)}
CASES = [(o, c, s) for o in OBJECTS for c in CAMERAS for s in ("flat", "gouraud", "phong")]


def agree(test, reference, mask_test, mask_reference, *, within=0.999, iou=0.999):
    """The acceptance rule of this file; both sides must cover something (blank never agrees)."""
    m = compare(test, reference, mask_test=mask_test, mask_reference=mask_reference)
    ok = (m["coverage"] > 0.01 and mask_test.any() and m["within_1lsb"] >= within and m["iou"] >= iou)
    return ok, m


@pytest.mark.parametrize("obj, cam, shading", CASES, ids=["-".join(c) for c in CASES])
@pytest.mark.parametrize("backend", ["pyrender", "mitsuba"])
def test01_raster_agrees_with_references(obj, cam, shading, backend):
    scene = make_scene(objects=(OBJECTS[obj],), lights=TWO_LIGHTS, camera=CAMERAS[cam], shading=shading)
    ours = phongref.render(scene)
    ref = phongref.render(scene, backend=backend)
    ok, m = agree(ours, ref, coverage_mask(scene, "raster"), coverage_mask(scene, backend))
    assert ok, m


@pytest.mark.parametrize("specular", ["phong", "blinn"])
@pytest.mark.parametrize("interpolation", ["perspective", "affine"])
def test02_pyrender_specular_forms_and_affine(specular, interpolation):
    obj = SceneObject(mesh={"generator": "plane", "size": 3.0}, normals="analytic",
                      transform=Transform(rotate_deg=(-65, 0, 0)), material=Material(shininess=40.0))
    scene = make_scene(objects=(obj,), lights=(Light(kind="point", position=(0, 1, 0.6)),),
                       camera=Camera(width=96, height=96), shading="phong", specular=specular,
                       interpolation=interpolation, cull="none")
    ok, m = agree(phongref.render(scene), phongref.render(scene, backend="pyrender"),
                  coverage_mask(scene, "raster"), coverage_mask(scene, "pyrender"))
    assert ok, m


def test03_ssaa_uses_the_same_filter():
    scene = make_scene(objects=(OBJECTS["sphere"],), lights=TWO_LIGHTS, camera=CAMERAS["perspective"], ssaa=3)
    m = compare(phongref.render(scene), phongref.render(scene, backend="pyrender"))
    assert m["within_1lsb"] >= 0.999, m


@pytest.mark.parametrize("shading, material", [
    ("phong", Material(ambient=(0.1, 0.05, 0.05), diffuse=(0.6, 0.3, 0.3), specular=(0, 0, 0))),
    ("flat", Material(ambient=(0.1, 0.05, 0.05), diffuse=(0.6, 0.3, 0.3), specular=(0, 0, 0))),
    ("phong", Material(ambient=(0, 0, 0), diffuse=(0.6, 0.3, 0.3), specular=(0.4, 0.4, 0.4), shininess=24.0)),
])
@pytest.mark.parametrize("cam", ["perspective", "orthographic"])
def test04_mitsuba_bsdf_agrees_with_both(shading, material, cam):
    lights = (Light(kind="directional", direction=(-0.4, -0.5, -1), ambient=(0.2, 0.2, 0.2),
                    diffuse=(0.9, 0.8, 0.7), specular=(0.9, 0.8, 0.7)),)
    scene = make_scene(objects=(SceneObject(mesh={"generator": "icosphere", "subdivisions": 3}, normals="analytic",
                                            material=material),), lights=lights, camera=CAMERAS[cam], shading=shading)
    physics = phongref.render(scene, backend="mitsuba-bsdf")
    mask = coverage_mask(scene, "mitsuba-bsdf")
    for other in ("raster", "pyrender"):
        img = phongref.render(scene, backend=other)
        m = compare(physics, img, mask_test=mask, mask_reference=coverage_mask(scene, other))
        assert m["coverage"] > 0.1 and m["ssim"] >= 0.99 and m["iou"] >= 0.999, (other, m)


def test05_mitsuba_bsdf_refuses_what_it_cannot_represent():
    with pytest.raises(SceneError, match="directional"):
        phongref.render(make_scene(), backend="mitsuba-bsdf")
    d = (Light(kind="directional", direction=(0, 0, -1), ambient=(0.2, 0.2, 0.2)),)
    with pytest.raises(SceneError, match="ambient and specular"):
        phongref.render(make_scene(lights=d), backend="mitsuba-bsdf")
    lam = Material(ambient=(0, 0, 0), specular=(0, 0, 0))
    with pytest.raises(SceneError, match="convex"):
        phongref.render(make_scene(objects=(SceneObject(mesh={"generator": "torus"}, normals="analytic", material=lam),),
                                   lights=d), backend="mitsuba-bsdf")
    with pytest.raises(SceneError, match="affine"):
        phongref.render(make_scene(interpolation="affine"), backend="mitsuba")


def test06_blank_versus_blank_does_not_agree():
    away = Camera(eye=(0, 0, 3), target=(0, 0, 6), width=32, height=32)
    scene = make_scene(camera=away)
    ok, m = agree(phongref.render(scene), phongref.render(scene, backend="pyrender"),
                  coverage_mask(scene, "raster"), coverage_mask(scene, "pyrender"))
    assert m["within_1lsb"] == 1.0 and not ok


@pytest.mark.parametrize("command, message", [
    (("-c", "import os; os._exit(3)"), "died"),
    (("-c", "import time; time.sleep(30)"), "timed out"),
])
def test07_worker_crash_or_hang_is_an_error_for_that_case(monkeypatch, command, message):
    opengl.close()
    monkeypatch.setattr(opengl._Worker, "COMMAND", command)
    renderer = phongref.prepare(make_scene(camera=Camera(width=16, height=16)), backend="pyrender")
    renderer.timeout = 2.0
    with pytest.raises(BackendError, match=message):
        renderer.render()
    monkeypatch.undo()
    img = phongref.render(make_scene(camera=Camera(width=16, height=16)), backend="pyrender")  # a fresh worker
    assert img.max() > 0


def test08_seed_shaders_match_the_equivalent_setting():
    lights = (Light(kind="point", position=(2.0, 2.5, 3.0), diffuse=(0.9, 0.85, 0.8)),)
    for shading in ("gouraud", "phong"):
        scene = make_scene(objects=(OBJECTS["sphere"],), lights=lights, camera=CAMERAS["perspective"], shading=shading)
        seed = phongref.render(scene, backend="pyrender-seed")
        ours = phongref.render(opengl.seed_equivalent(scene))
        ok, m = agree(ours, seed, coverage_mask(scene, "raster"), coverage_mask(scene, "pyrender"))
        assert ok, (shading, m)


@pytest.mark.parametrize("mesh", [{"generator": "icosphere", "subdivisions": 6},
                                  {"generator": "torus", "major": 1.0, "minor": 0.4, "rows": 128, "cols": 256}])
def test09_truth_is_the_limit_of_fine_tessellations(mesh):
    """The exact surfaces (Mitsuba's sphere; the ray–torus quartic) agree with a very fine mesh shaded per pixel."""
    obj = SceneObject(mesh=mesh, normals="analytic", transform=Transform(rotate_deg=(30, 10, 0)),
                      material=Material(diffuse=(0.6, 0.5, 0.4)))
    scene = make_scene(objects=(obj,), lights=TWO_LIGHTS, camera=CAMERAS["perspective"], shading="phong")
    m = compare(phongref.render(scene), phongref.render(scene, backend="truth"))
    assert m["within_1lsb"] >= 0.99 and m["ssim"] >= 0.999, m
