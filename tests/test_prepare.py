"""One renderer interface for every backend: prepare → render(**changes), the registry, the render cache."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner

import phongref
from phongref import BACKENDS, Backend, Camera, Light, Material, SceneError, SceneObject, Transform
from phongref.backends import clear_cache, register
from phongref.cli import main
from phongref.metrics import LSB

from phongref.profiles import PROFILES, apply_profile

from conftest import make_scene

POINT = (Light(kind="point", position=(2.0, 2.0, 3.0), ambient=(0.1, 0.1, 0.1), diffuse=(0.8, 0.7, 0.6)),)
DIRECTIONAL = (Light(kind="directional", direction=(-0.4, -0.5, -1.0), diffuse=(0.9, 0.8, 0.7),
                     specular=(0.9, 0.8, 0.7)),)
SPHERE = SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                     material=Material(diffuse=(0.7, 0.3, 0.3)))
TORUS = SceneObject(mesh={"generator": "torus", "rows": 12, "cols": 24}, normals="analytic",
                    transform=Transform(rotate_deg=(40, 10, 0)), material=Material(diffuse=(0.3, 0.6, 0.3)))


def scene_for(backend: str, **render):
    """A small scene each backend can represent."""
    cam = Camera(width=48, height=40, eye=(0.5, 0.7, 3.0))
    if backend == "mitsuba-bsdf":
        obj = replace(SPHERE, material=Material(ambient=(0, 0, 0), diffuse=(0.7, 0.3, 0.3)))
        return make_scene(objects=(obj,), lights=DIRECTIONAL, camera=cam, **render)
    if backend == "truth":
        return make_scene(objects=(SPHERE,), lights=POINT, camera=cam, **render)
    if backend in PROFILES:  # a peer (issue 28) under its profile: one light colour, Ra = k·Rd (three.js)
        shaded = [replace(o, material=Material(ambient=tuple(0.2 * c for c in o.material.diffuse),
                                               diffuse=o.material.diffuse)) for o in (SPHERE, TORUS)]
        shaded[1] = replace(shaded[1], transform=Transform(translate=(0.9, 0.0, -1.0), rotate_deg=(40, 10, 0)))
        lights = (replace(POINT[0], specular=POINT[0].diffuse),)
        render = {"shading": "gouraud" if backend == "gl-fixed" else "phong", **render}
        return apply_profile(make_scene(objects=tuple(shaded), lights=lights, camera=cam, **render), backend)
    objects = (SPHERE,) if backend == "pyrender-seed" else (SPHERE, replace(TORUS, transform=Transform(
        translate=(0.9, 0.0, -1.0), rotate_deg=(40, 10, 0))))
    return make_scene(objects=objects, lights=POINT, camera=cam, **render)


def orbit(camera: Camera, n: int = 3):
    for k in range(n):
        a = 2 * np.pi * (k + 1) / (n + 1)
        yield replace(camera, eye=(3.0 * float(np.sin(a)), 0.6, 3.0 * float(np.cos(a))))


def assert_same(a, b, backend):
    assert a.max() > 0.05 and b.max() > 0.05, "blank images never agree"
    if backend in ("pyrender", "pyrender-seed"):
        assert np.abs(a - b).max() <= LSB + 1e-6
    else:
        assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("backend", list(BACKENDS))
def test01_prepared_frame_equals_public_render(backend):
    scene = scene_for(backend)
    with phongref.prepare(scene, backend=backend) as r:
        assert r.render().tobytes() == phongref.render(scene, backend=backend).tobytes()
        assert r.info["backend"] == backend and r.info["device"] in BACKENDS[backend].devices


@pytest.mark.parametrize("backend", list(BACKENDS))
def test02_camera_orbit_and_light_change_equal_fresh_renders(backend):
    scene = scene_for(backend)
    lights = ((replace(scene.lights[0], diffuse=(0.3, 0.9, 0.4)),) if backend != "pyrender-seed"
              else (Light(kind="point", position=(-2.0, 1.0, 2.0), diffuse=(0.9, 0.8, 0.7)),))
    if backend in PROFILES:  # a peer's light has one colour
        lights = (replace(lights[0], specular=lights[0].diffuse),)
    with phongref.prepare(scene, backend=backend) as r:
        for camera in orbit(scene.camera):
            changed = replace(scene, camera=camera, lights=lights)
            with phongref.prepare(changed, backend=backend) as fresh:
                assert_same(r.render(camera=camera, lights=lights), fresh.render(), backend)
        # changes apply to that call only
        assert r.render().tobytes() == phongref.prepare(scene, backend=backend).render().tobytes()


def test03_material_change_and_shading_change_that_needs_new_attributes():
    flat = scene_for("raster", shading="flat")
    with phongref.prepare(flat) as r:
        assert r.info["backend"] == "raster"
        first = r.render()
        assert not r.info["needs"]["vertex_normals"]
        # Phong needs vertex normals the flat preparation did not compute
        phong = r.render(shading="phong")
        assert r.info["needs"]["vertex_normals"]
        assert phong.tobytes() == phongref.prepare(replace(flat, render=replace(flat.render, shading="phong"))).render().tobytes()
        assert not np.array_equal(first, phong)
        mats = (Material(diffuse=(0.1, 0.2, 0.9)), Material(diffuse=(0.9, 0.9, 0.1), specular=(0, 0, 0)))
        blue = r.render(materials=mats)
        fresh = phongref.prepare(replace(flat, objects=tuple(replace(o, material=m)
                                                              for o, m in zip(flat.objects, mats)))).render()
        assert blue.tobytes() == fresh.tobytes() and not np.array_equal(blue, first)
        with pytest.raises(SceneError, match="one per object"):
            r.render(materials=mats[:1])


def test04_pyrender_frames_do_not_resend_meshes():
    scene = scene_for("pyrender", origin="world")
    with phongref.prepare(scene, backend="pyrender") as r:
        r.render()
        assert r.info["meshes_sent"]
        for camera in orbit(scene.camera):
            r.render(camera=camera, materials=(Material(diffuse=(0.2, 0.2, 0.8)),) * 2)
            assert not r.info["meshes_sent"]
        r.render(shading="flat")  # flat shading has its own per-corner layout: sent once
        assert r.info["meshes_sent"]
        r.render(shading="flat", lights=POINT * 2)
        assert not r.info["meshes_sent"]
        # camera-relative vertex buffers move with the eye: a camera change sends them again
        r.render(origin="camera")
        assert r.info["meshes_sent"]
        r.render(origin="camera", lights=POINT * 2)
        assert not r.info["meshes_sent"]
        r.render(origin="camera", camera=next(orbit(scene.camera)))
        assert r.info["meshes_sent"]


@pytest.mark.parametrize("backend, scene, field", [
    ("raster", scene_for("raster"), "device"),
    ("pyrender", scene_for("pyrender"), "device"),
    ("pyrender-seed", scene_for("pyrender-seed"), "device"),
    ("mitsuba", scene_for("mitsuba"), "device"),
    ("mitsuba-bsdf", scene_for("mitsuba-bsdf"), "device"),
    ("truth", scene_for("truth"), "device"),
])
def test05_unsupported_device_is_refused_by_the_registry(backend, scene, field):
    with pytest.raises(SceneError) as info:
        phongref.render(scene, backend=backend, device="bogus")
    assert info.value.field == field and repr(backend) in info.value.reason
    assert all(repr(d) in info.value.reason for d in BACKENDS[backend].devices)


@pytest.mark.parametrize("backend, change, field", [
    ("mitsuba", {"interpolation": "affine"}, "render.interpolation"),
    ("truth", {"interpolation": "affine"}, None),  # truth ignores the interpolation: it is refused nothing here
    ("pyrender", {"precision": "double"}, "render.precision"),
    ("pyrender", {"clamp": False}, "render.clamp"),
    ("pyrender-seed", {"shading": "flat"}, "render.shading"),
    ("mitsuba-bsdf", {"shading": "gouraud"}, "render.shading"),
])
def test06_unsupported_options_are_refused_up_front(backend, change, field):
    scene = scene_for(backend)
    if field is None:
        assert phongref.render(scene, backend=backend, **change).max() > 0
        return
    with pytest.raises(SceneError) as info:
        phongref.prepare(scene.with_render(**change), backend=backend)
    assert info.value.field == field and repr(backend) in str(info.value)


def test07_the_seed_shaders_take_one_point_light():
    scene = scene_for("pyrender-seed")
    with pytest.raises(SceneError, match='lights.kind = "point" only'):
        phongref.prepare(replace(scene, lights=DIRECTIONAL), backend="pyrender-seed")
    with pytest.raises(SceneError, match="one point light"):
        phongref.prepare(replace(scene, lights=POINT * 2), backend="pyrender-seed")
    with pytest.raises(SceneError, match="backend"):
        phongref.prepare(scene, backend="povray")


def test08_a_registered_backend_appears_everywhere(tmp_path):
    register(Backend("raster-twin", ".raster.pipeline:RasterRenderer", "the rasterizer under another name",
                     ("llvm",), honours={"render.shading": ("flat",)}))
    try:
        assert "raster-twin" in BACKENDS and "raster-twin" in phongref.BACKENDS
        scene = scene_for("raster", shading="flat")
        assert phongref.render(scene, backend="raster-twin").tobytes() == phongref.render(scene).tobytes()
        with pytest.raises(SceneError, match="raster-twin"):
            phongref.render(scene, backend="raster-twin", shading="phong")
        help_text = CliRunner().invoke(main, ["render", "--help"]).output
        assert "raster-twin" in help_text
        toml = tmp_path / "s.toml"
        toml.write_text('[[lights]]\nposition = [2, 2, 3]\n[[objects]]\nmesh = { generator = "cube" }\nnormals = "face"\n')
        out = tmp_path / "o.png"
        result = CliRunner().invoke(main, ["render", str(toml), "-o", str(out), "--backend", "raster-twin",
                                           "--shading", "flat"])
        assert result.exit_code == 0, result.output
    finally:
        BACKENDS.pop("raster-twin", None)


def test09_render_reuses_prepared_geometry_and_notices_a_changed_file(tmp_path, assemble_calls):
    calls = assemble_calls
    clear_cache()
    mesh = tmp_path / "tri.obj"
    mesh.write_text("v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n")
    toml = tmp_path / "s.toml"
    toml.write_text('[camera]\nwidth = 32\nheight = 32\n[[lights]]\nposition = [0, 0, 3]\n'
                    '[[objects]]\nmesh = "tri.obj"\nnormals = "face"\n')
    a = phongref.render(toml)  # a path is accepted
    b = phongref.render(toml, shading="flat")
    assert calls["n"] == 1 and a.max() > 0 and b.max() > 0 and not np.array_equal(a, b)
    for camera in orbit(phongref.load_scene(toml).camera):
        phongref.render(replace(phongref.load_scene(toml), camera=camera))
    assert calls["n"] == 1
    mesh.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nf 1 2 3\n")
    os.utime(mesh, ns=(mesh.stat().st_atime_ns, mesh.stat().st_mtime_ns + 10**9))
    c = phongref.render(toml)
    assert calls["n"] == 2 and not np.array_equal(a, c)


@pytest.mark.skipif(shutil.which("uv") is None, reason="needs uv to build the wheel")
def test10_installed_wheel_runs_the_default_suite_from_another_folder(tmp_path):
    """The default suite and its scenes are package data: a wheel validates from any folder."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    subprocess.run(["uv", "build", "--wheel", "--out-dir", str(tmp_path / "dist"), root], check=True,
                   capture_output=True, env={**os.environ, "UV_PYTHON_DOWNLOADS": "never"})
    wheel = next((tmp_path / "dist").glob("phongref-*.whl"))
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "zipfile", "-e", str(wheel), str(target)], check=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target)}
    where = subprocess.run([sys.executable, "-c", "import phongref; print(phongref.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout
    assert where.startswith(str(target)), where
    proc = subprocess.run([sys.executable, "-m", "phongref", "validate", "--only", "cube/flat/*", "--no-stress",
                           "--out", str(work / "report")], cwd=work, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 pass, 0 fail, 0 error" in proc.stdout and (work / "report" / "index.html").is_file()


def test11_an_edited_material_library_is_picked_up(tmp_path):
    """An OBJ's materials live in its MTL: editing only the MTL changes the next render."""
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 0.9 0.1 0.1\nKa 0 0 0\nKs 0 0 0\n")
    (tmp_path / "t.obj").write_text("mtllib m.mtl\nv -1 -1 0\nv 1 -1 0\nv 0 1 0\nusemtl red\nf 1 2 3\n")
    toml = tmp_path / "s.toml"
    toml.write_text('[camera]\nwidth = 24\nheight = 24\n[[lights]]\nkind = "directional"\n'
                    'direction = [0, 0, -1]\n[[objects]]\nmesh = "t.obj"\nnormals = "face"\n')
    red = phongref.render(toml)
    mtl = tmp_path / "m.mtl"
    mtl.write_text("newmtl red\nKd 0.1 0.1 0.9\nKa 0 0 0\nKs 0 0 0\n")
    os.utime(mtl, ns=(mtl.stat().st_atime_ns, mtl.stat().st_mtime_ns + 10**9))
    blue = phongref.render(toml)
    assert red[12, 12, 0] > 0.5 and blue[12, 12, 2] > 0.5 and blue[12, 12, 0] < 0.2


def test12_the_gl_worker_evicting_meshes_costs_a_resend_not_an_error():
    from phongref.references import gl_worker

    renderers = [phongref.prepare(replace(scene_for("pyrender"), camera=Camera(width=24, height=24, eye=(0, k, 3))),
                                  backend="pyrender") for k in range(3)]
    layouts = ({"shading": "flat"}, {"shading": "flat", "flat_at": "first"}, {"shading": "phong"})
    for _ in range(2):
        for r in renderers:
            for change in layouts:
                r.render(origin="world", **change)
    assert len(renderers) * len(layouts) > gl_worker.KEEP_SCENES
    first = renderers[0].render(origin="world", shading="flat")  # evicted long ago: sent again
    assert renderers[0].info["meshes_sent"] and first.max() > 0.05
    for r in renderers:
        r.close()


def test13_a_frame_change_warns_as_a_fresh_render_would():
    import warnings

    from phongref import SceneWarning

    scene = scene_for("raster")
    with phongref.prepare(scene) as r, warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always", SceneWarning)
        r.render(lights=())
    assert any("no lights" in str(w.message) for w in seen), [str(w.message) for w in seen]


def test14_a_prepared_renderer_sees_an_edited_material_library(tmp_path):
    """What a frame needs is looked at every frame: an MTL edited from black to lit changes the next
    frame of the *same* prepared renderer and scene object, as a fresh renderer would draw it."""
    mtl, obj = tmp_path / "m.mtl", tmp_path / "t.obj"
    mtl.write_text("newmtl m\nKd 0 0 0\nKa 0 0 0\nKs 0 0 0\n")
    obj.write_text("mtllib m.mtl\nv -1 -1 0\nv 1 -1 0\nv 0 1 0\nusemtl m\nf 1 2 3\n")
    toml = tmp_path / "s.toml"
    toml.write_text('[camera]\nwidth = 24\nheight = 24\n[[lights]]\nkind = "directional"\n'
                    'direction = [0, 0, -1]\n[[objects]]\nmesh = "t.obj"\nnormals = "face"\n')
    scene = phongref.load_scene(toml)
    r = phongref.prepare(scene)
    assert r.render().max() == 0.0
    mtl.write_text("newmtl m\nKd 0.8 0.4 0.2\nKa 0 0 0\nKs 0.5 0.5 0.5\n")
    os.utime(mtl, ns=(mtl.stat().st_atime_ns, mtl.stat().st_mtime_ns + 10**9))
    lit = r.render()
    assert lit.max() > 0.5
    assert np.array_equal(lit, phongref.prepare(scene).render())


def test15_an_image_stays_what_it_was_when_later_frames_are_drawn():
    """A frame is handed out as a view of its own buffer: later frames (other cameras, shading
    modes, sizes) never write into an image the caller still holds."""
    scene = make_scene(mesh={"generator": "icosphere", "subdivisions": 2})
    r = phongref.prepare(scene)
    first = r.render()
    kept = first.copy()
    for i in range(6):
        cam = Camera(eye=(0.3 * i, 0.2, 3.0), width=48 + 8 * (i % 2), height=48)
        r.render(camera=cam, shading=("flat", "gouraud", "phong")[i % 3])
    phongref.render(scene)
    assert np.array_equal(first, kept) and kept.max() > 0.1


def test16_phong_records_follow_their_geometry_under_a_moving_origin():
    """Phong shading reads its corners from vertex records kept with the device geometry they were
    made from (``pipeline.Prepared``): under ``origin = "camera"`` each camera re-bases the positions,
    and each frame must use the records of its own positions (stale ones would shade from the old eye),
    while a renderer holds no more geometries than it keeps."""
    from phongref.raster.pipeline import RasterRenderer, clear_shared

    scene = scene_for("raster", origin="camera", shading="phong")
    with phongref.prepare(scene) as r:
        for camera in (*orbit(scene.camera), scene.camera, *orbit(scene.camera)):
            frame = r.render(camera=camera)
            clear_shared()  # the fresh frame uploads its own geometry (none shared with r's)
            fresh = phongref.render(replace(scene, camera=camera))
            assert_same(frame, fresh, "raster")
        kept = list(r._geometry.values())
        assert 0 < len(kept) <= RasterRenderer.KEEP
        assert all(p.records is None or dr_width(p.records) == 8 * dr_width(p.device.vertices.x) for p in kept)


def dr_width(a) -> int:
    import drjit as dr

    return dr.width(a)
