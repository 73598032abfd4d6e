"""Numerical stability at the extremes, and bad input: one clear error, never a NaN or a traceback."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import phongref
from phongref.backends import clear_cache
from phongref.metrics import compare, coverage_iou
from phongref.references import coverage_mask
from phongref.stress import OFFSET_SETTINGS, offset_scene, run_stress, study_depth, study_offset

from test_scene import TOML


@pytest.fixture(scope="module")
def stress():
    return run_stress(quick=True)


def test01_no_nan_or_inf_anywhere(stress):
    print(f"\nstress: {stress['nan_total']} NaN/Inf pixels in {stress['images']} images")
    assert stress["images"] > 80
    assert stress["nan_total"] == 0
    assert {r["precision"] for r in stress["rows"]} == {"single", "double"}


def test02_watertight_far_from_the_origin(stress):
    """No coverage crack at any offset up to 1e8, in any setting (even where float32 world geometry degrades)."""
    rows = [r for r in stress["rows"] if r["study"] == "offset"]
    assert max(r["value"] for r in rows) >= 1e8
    assert {(r["precision"], r["origin"]) for r in rows} == set(OFFSET_SETTINGS)
    assert all(r["cracks"] == 0 for r in rows)
    # the table's answer: single precision in world coordinates degrades in the range; camera-relative and
    # double precision never do
    breaks = {(b["precision"], b["origin"]): b["first_degraded"] for b in stress["breaks"] if b["study"] == "offset"}
    assert breaks[("single", "world")] is not None
    assert breaks[("single", "camera")] is None and breaks[("double", "world")] is None
    # and up to the first degraded offset single world still agrees within 1/255 almost everywhere
    ok = [r for r in rows if (r["precision"], r["origin"]) == ("single", "world")
          and r["value"] < breaks[("single", "world")]]
    assert ok and all(r["within_1lsb"] >= 0.99 and r["doubles"] == 0 for r in ok)


def test03_depth_modes_against_z_fighting():
    rows = study_depth(values=(1e3, 1e7), modes=("standard", "reversed", "linear"))
    get = {(r.value, r.precision, r.depth): r.zfight for r in rows}
    assert get[(1e3, "single", "standard")] == 0.0
    assert get[(1e7, "single", "standard")] > 0.1       # standard window z fights in float32
    assert get[(1e7, "single", "reversed")] == 0.0      # reversed and linear depth do not
    assert get[(1e7, "single", "linear")] == 0.0
    assert get[(1e7, "double", "standard")] == 0.0


def test04_shading_extremes_agree_across_precisions(stress):
    rows = [r for r in stress["rows"] if r["study"] in ("shading", "geometry", "scale")]
    assert len(rows) > 20
    assert all(r["within_1lsb"] >= 0.99 for r in rows), [r for r in rows if r["within_1lsb"] < 0.99]


@pytest.mark.slow
def test05_exhaustive_offsets():
    rows = study_offset(values=tuple(10.0 ** k for k in np.arange(0, 7.5, 0.5)))
    assert all(r.cracks == 0 and r.nan == 0 for r in rows)


# ---- bad input through the CLI: exit 2, one line naming the field -----------------------

def _ply(path, V, F):
    lines = ["ply", "format ascii 1.0", f"element vertex {len(V)}", "property float x", "property float y",
             "property float z", f"element face {len(F)}", "property list uchar int vertex_indices", "end_header"]
    lines += [" ".join(map(str, v)) for v in V] + [f"{len(f)} " + " ".join(map(str, f)) for f in F]
    path.write_text("\n".join(lines) + "\n")


BAD_SCENES = {
    "nan material": (TOML.replace("diffuse = [0.7, 0.3, 0.3]", "diffuse = [nan, 0.3, 0.3]"), "objects[0].material.diffuse[0]"),
    "inf camera": (TOML.replace("eye = [0.0, 0.0, 3.0]", "eye = [0.0, inf, 3.0]"), "camera.eye[1]"),
    "negative shininess": (TOML + "shininess = -2.0\n", "objects[0].material.shininess"),
    "eye == target": (TOML.replace("eye = [0.0, 0.0, 3.0]", "eye = [0.0, 0.0, 0.0]"), "camera.eye"),
    "up parallel": (TOML.replace("eye = [0.0, 0.0, 3.0]", "eye = [0.0, 0.0, 3.0]\nup = [0.0, 0.0, 1.0]"), "camera.up"),
    "negative width": (TOML.replace("width = 20", "width = -20"), "camera.width"),
    "memory bound": (TOML.replace("width = 20", "width = 8000").replace("height = 10", "height = 8000")
                     .replace('shading = "gouraud"', 'shading = "gouraud"\nssaa = 4'), "camera.width"),
    "unknown key": (TOML.replace('shading = "gouraud"', 'shading = "gouraud"\nshadows = true'), "render.shadows"),
    "wrong type": (TOML.replace("width = 20", 'width = "wide"'), "camera.width"),
    "missing mesh": (TOML.replace('{ generator = "torus", rows = 8, cols = 12 }', '"nope.ply"'), "objects[0].mesh"),
    "index out of range": (TOML.replace('{ generator = "torus", rows = 8, cols = 12 }', '"oob.ply"'), "objects[0].mesh"),
    "negative index": (TOML.replace('{ generator = "torus", rows = 8, cols = 12 }', '"neg.ply"'), "objects[0].mesh"),
    "nan vertex": (TOML.replace('{ generator = "torus", rows = 8, cols = 12 }', '"nan.ply"'), "objects[0].mesh"),
    "empty mesh": (TOML.replace('{ generator = "torus", rows = 8, cols = 12 }', '"empty.ply"'), "objects[0].mesh"),
    "degenerate face": (TOML.replace('{ generator = "torus", rows = 8, cols = 12 }', '"line.ply"'), "objects[0].mesh"),
}


@pytest.mark.parametrize("name", BAD_SCENES)
def test06_bad_input_exits_2_with_one_line(tmp_path, name):
    text, field = BAD_SCENES[name]
    V = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    _ply(tmp_path / "oob.ply", V, [[0, 1, 7]])
    _ply(tmp_path / "neg.ply", V, [[0, -1, 2]])
    _ply(tmp_path / "nan.ply", [[0, 0, 0], ["nan", 0, 0], [0, 1, 0]], [[0, 1, 2]])
    _ply(tmp_path / "empty.ply", [], [])
    _ply(tmp_path / "line.ply", V, [[0, 1]])
    scene = tmp_path / "s.toml"
    scene.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "phongref", "render", str(scene), "-o", str(tmp_path / "o.png")],
                          capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("phongref: error: ") and field in lines[0], lines
    assert "Traceback" not in proc.stderr


# ---- camera-relative rendering (render.origin) -------------------------------------------

@pytest.fixture(scope="module")
def at_origin():
    """The reference of the offset study: the scene at the origin in double precision, with its coverage."""
    scene = offset_scene(0.0, size=128)
    return {s: (phongref.render(scene, shading=s, precision="double"),
                coverage_mask(scene.with_render(shading=s, precision="double"), "raster"))
            for s in ("flat", "gouraud", "phong")}


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test06_camera_relative_single_precision_holds_far_from_the_origin(shading, at_origin):
    ref, ref_mask = at_origin[shading]
    for d in (1e5, 1e7):
        scene = offset_scene(d, size=128).with_render(shading=shading, precision="single", origin="camera")
        img = phongref.render(scene)
        assert ref_mask.mean() > 0.1 and img.max() > 0.1
        assert np.abs(img - ref).max() <= 2 / 255, (d, float(np.abs(img - ref).max()))
        assert coverage_iou(coverage_mask(scene, "raster"), ref_mask) >= 0.999
    world = offset_scene(1e7, size=128).with_render(shading=shading, precision="single", origin="world")
    assert np.abs(phongref.render(world) - ref).max() > 2 / 255  # the problem the remedy removes


@pytest.mark.parametrize("backend", ["pyrender", "mitsuba"])
def test07_references_agree_far_from_the_origin_camera_relative(backend):
    scene = offset_scene(1e6, size=96).with_render(origin="camera")
    for shading in ("flat", "gouraud", "phong"):
        s = scene.with_render(shading=shading)
        m = compare(phongref.render(s), phongref.render(s, backend=backend),
                    mask_test=coverage_mask(s, "raster"), mask_reference=coverage_mask(s, backend))
        assert m["coverage"] > 0.1 and m["within_1lsb"] >= 0.999 and m["iou"] >= 0.999, (shading, m)


def test08_a_camera_change_rebases_positions_only(assemble_calls):
    """A prepared renderer re-bases its positions for a new eye without assembling the geometry again."""
    calls = assemble_calls
    clear_cache()  # geometry an earlier test assembled is shared: start without it
    scene = offset_scene(1e6, size=64)
    with phongref.prepare(scene) as r:
        assert calls["n"] == 1
        for k in range(3):
            eye = tuple(np.add(scene.camera.eye, (0.3 * k, 0.1 * k, 0.0)))
            cam = replace(scene.camera, eye=eye)
            frame = r.render(camera=cam)
            assert frame.tobytes() == phongref.prepare(replace(scene, camera=cam)).render().tobytes()
        assert calls["n"] == 1  # neither the prepared renderer nor the fresh ones (sharing its geometry) assemble again
