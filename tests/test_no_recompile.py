"""Warm frames never compile: the second frame of a scene launches only kernels Dr.Jit has
cached (its kernel history has no cache miss), in every shading mode, for one mesh, two objects
with two materials, and real mesh files — through a prepared renderer and the public render()."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import drjit as dr
import numpy as np
import pytest
import trimesh

import phongref
from phongref import Camera, Light, Material, SceneObject, Transform
from phongref.bench import kernel_history
from phongref.meshes import load_mesh_file
from phongref.shade import SHADING_MODES

from conftest import make_scene

MESH_DIR = Path(str(resources.files("phongref") / "validation" / "meshes"))


def _misses(history) -> list[dict]:
    """JIT kernels of the history that were neither in memory nor in the on-disk cache (compiled)."""
    return [k for k in history if k["type"] == dr.KernelType.JIT and not k.get("cache_hit")]


def _written_mesh(tmp: Path) -> Path:
    """An irregular closed mesh in a file (a noisy torus, written as PLY): the stand-in for a scan."""
    tm = trimesh.creation.torus(major_radius=0.8, minor_radius=0.3, major_sections=40, minor_sections=20)
    rng = np.random.default_rng(7)
    tm.vertices += rng.normal(scale=0.01, size=tm.vertices.shape)
    path = tmp / "noisy_torus.ply"
    tm.export(path)
    return path


def _scenes(tmp: Path) -> dict:
    lights = (Light(kind="point", position=(2.0, 2.0, 3.0), ambient=(0.2, 0.2, 0.2)),
              Light(kind="directional", direction=(-1.0, -0.5, -1.0), diffuse=(0.3, 0.3, 0.4)))
    scenes = {
        "one-mesh": make_scene(),
        "two-objects": make_scene(lights=lights, objects=(
            SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                        transform=Transform(translate=(-0.6, 0.0, 0.0), scale=0.5),
                        material=Material(diffuse=(0.8, 0.2, 0.2), shininess=8.0)),
            SceneObject(mesh={"generator": "torus", "rows": 12, "cols": 24}, normals="area",
                        transform=Transform(translate=(0.6, 0.0, 0.0), rotate_deg=(60.0, 0.0, 0.0), scale=0.5),
                        material=Material(diffuse=(0.2, 0.3, 0.9), specular=(0.9, 0.9, 0.9), shininess=64.0)))),
    }
    # the suite's real meshes (the large scan aside: it only takes longer), framed to the unit sphere
    files = sorted(p for p in MESH_DIR.glob("*") if p.suffix in (".ply", ".obj", ".off", ".stl", ".glb")
                   and p.stat().st_size < 1 << 20)
    for path in [*files, _written_mesh(tmp)]:
        V = load_mesh_file(path).vertices
        centre = (V.max(axis=0) + V.min(axis=0)) / 2
        scale = 1.0 / np.linalg.norm(V - centre, axis=1).max()
        frame = Transform(translate=tuple(-scale * centre), scale=scale)
        scenes[f"file-{path.stem}"] = make_scene(
            objects=(SceneObject(mesh=str(path), normals="angle", transform=frame),), lights=lights,
            camera=Camera(eye=(1.6, 1.2, 2.2), width=64, height=64))
    return scenes


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    return _scenes(tmp_path_factory.mktemp("meshes"))


def test01_the_history_sees_a_compile():
    """The check can fail: a kernel Dr.Jit has never seen is a miss in the history."""
    x = dr.llvm.Float(np.arange(17, dtype=np.float32))
    salt = float(np.random.default_rng().integers(1 << 20)) + 0.123  # a literal no cached kernel has
    history = kernel_history(lambda: dr.eval(dr.sin(x * salt) + salt))
    assert len(_misses(history)) == 1


@pytest.mark.parametrize("shading", list(SHADING_MODES))
def test02_second_frames_have_no_cache_miss(scenes, shading):
    assert len(scenes) >= 3
    for name, scene in scenes.items():
        renderer = phongref.prepare(scene)
        first = renderer.render(shading=shading)
        assert first.max() > 0.05, name  # it draws something
        history = kernel_history(lambda: renderer.render(shading=shading))
        assert len(history) > 5, name
        assert not _misses(history), (name, [k["hash"] for k in _misses(history)])
        # the public call: a cached prepared renderer, so its second frame is warm too
        phongref.render(scene, shading=shading)
        assert not _misses(kernel_history(lambda: phongref.render(scene, shading=shading))), name
        renderer.close()


@pytest.mark.parametrize("shading", list(SHADING_MODES))
def test03_a_camera_orbit_with_moving_lights_compiles_nothing_after_its_first_frame(scenes, shading):
    """Per-frame values (camera matrix, eye, light positions and colours) do not enter the kernels'
    code: frames of an orbit are cache hits, though each frame's image differs."""
    scene = scenes["two-objects"]
    renderer = phongref.prepare(scene)
    images = []
    for i in range(4):
        a = 2 * np.pi * i / 4
        cam = Camera(eye=(3 * np.sin(a), 0.5 + 0.2 * i, 3 * np.cos(a)), width=64, height=64)
        lights = (Light(kind="point", position=(2.0 - i, 2.0, 3.0), ambient=(0.1 * (i + 1),) * 3),
                  Light(kind="directional", direction=(-1.0, -0.5 + 0.1 * i, -1.0), diffuse=(0.3, 0.3, 0.1 * i)))
        frame = lambda: images.append(renderer.render(camera=cam, lights=lights, shading=shading))  # noqa: E731
        history = kernel_history(frame)
        if i > 0:
            assert not _misses(history), (i, len(_misses(history)))
        # each frame is the fresh render of its changed scene
        assert np.array_equal(images[-1], phongref.render(scene.changed(camera=cam, lights=lights), shading=shading))
    assert all(not np.array_equal(images[0], im) for im in images[1:])
    renderer.close()


@pytest.mark.parametrize("shading", list(SHADING_MODES))
def test04_a_new_material_colour_compiles_nothing(scenes, shading):
    """One material's colours are uniforms too: frames with new ambient, diffuse and specular
    colours (one shininess: α is code) are cache hits after the first, and each equals a fresh
    render of its scene."""
    scene = scenes["one-mesh"]
    renderer = phongref.prepare(scene)
    images = []
    for i in range(3):
        m = Material(ambient=(0.1 * i, 0.05, 0.02), diffuse=(0.8 - 0.2 * i, 0.3, 0.2 + 0.1 * i),
                     specular=(0.5, 0.4 + 0.1 * i, 0.3), shininess=24.0)
        history = kernel_history(lambda: images.append(renderer.render(materials=(m,), shading=shading)))
        if i > 0:
            assert not _misses(history), (i, len(_misses(history)))
        assert np.array_equal(images[-1], phongref.render(scene.changed(materials=(m,)), shading=shading))
    assert all(not np.array_equal(images[0], im) for im in images[1:])
    renderer.close()


@pytest.mark.parametrize("shading", list(SHADING_MODES))
def test05_new_attenuation_coefficients_compile_nothing(scenes, shading):
    """A light's kc, kl, kq are uniforms as well (only which of them are 0 or 1 is code): frames
    with other coefficients, the ambient term attenuated too, are cache hits after the first."""
    scene = scenes["one-mesh"]
    renderer = phongref.prepare(scene)
    images = []
    for i in range(3):
        lights = (Light(kind="point", position=(2.0, 2.0, 3.0), ambient=(0.4, 0.4, 0.4),
                        attenuation=(0.5 + 0.1 * i, 0.3 - 0.05 * i, 0.1 + 0.2 * i), attenuate_ambient=True),)
        history = kernel_history(lambda: images.append(renderer.render(lights=lights, shading=shading)))
        if i > 0:
            assert not _misses(history), (i, len(_misses(history)))
        assert np.array_equal(images[-1], phongref.render(scene.changed(lights=lights), shading=shading))
    assert all(not np.array_equal(images[0], im) for im in images[1:])
    renderer.close()
