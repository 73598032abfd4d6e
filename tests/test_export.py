"""`phongref export-suite` (the reference pack) and `phongref validate --candidates` (the way back)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from phongref import load_scene, render
from phongref.camera import projection_matrix, view_matrix
from phongref.cli import main
from phongref.comparison import DEFAULT_THRESHOLDS
from phongref.export import agreement_cases, export_case, export_suite, is_agreement
from phongref.imageio import load_image, png_tags, save_png
from phongref.validate import DEFAULT_SUITE, case_scene, load_suite

ONLY = "cube"  # one scene, three shadings, two references: a pack small enough for every run


@pytest.fixture(scope="module")
def pack(tmp_path_factory):
    out = tmp_path_factory.mktemp("pack")
    result = CliRunner().invoke(main, ["export-suite", str(out), "--only", ONLY])
    assert result.exit_code == 0, result.output
    return out


def test01_agreement_cases_are_those_that_must_match():
    cases = load_suite((DEFAULT_SUITE,))
    agree = agreement_cases(cases)
    names = {c.name for c in agree}
    assert {"sphere-1", "cube", "two-lights", "ssaa", "cube-physics"} <= names
    # demonstrations of an expected difference, accuracy floors and the seed's shaders are not
    assert not names & {"perspective-distortion", "unrepresentative-normals", "orientation-dependence",
                        "mach-bands", "sphere-accuracy-1", "polygonal-silhouette-0", "seed-shaders"}
    assert all(c.reference not in ("truth", "pyrender-seed") and not c.reference_overrides for c in agree)
    assert all(is_agreement(c) == (c in agree) for c in cases)


def test02_pack_holds_every_file(pack):
    index = json.loads((pack / "index.json").read_text())
    assert {(e["case"], e["shading"]) for e in index["cases"]} == {("cube", s) for s in ("flat", "gouraud", "phong")}
    for e in index["cases"]:
        folder = pack / e["folder"]
        for name in ("scene.toml", "scene.json", "object-0.obj", "materials.mtl", "reference.exr", "reference.png"):
            assert (folder / name).is_file(), (folder, name)
        assert e["thresholds"] == DEFAULT_THRESHOLDS and e["references"] == ["pyrender", "mitsuba"]
        assert e["candidate"] == f"cube/{e['shading']}.png"
    assert "validate --candidates" in (pack / "README.md").read_text()


def test03_scene_json_has_the_numbers(pack):
    case = [c for c in load_suite(only=ONLY) if c.shading == "phong"][0]
    scene = case_scene(case)
    info = json.loads((pack / "cube" / "phong" / "scene.json").read_text())
    np.testing.assert_array_equal(info["view"], view_matrix(scene.camera))
    np.testing.assert_array_equal(info["projection"], projection_matrix(scene.camera))
    assert info["viewport"] == {"x": 0, "y": 0, "width": scene.camera.width, "height": scene.camera.height}
    assert info["conventions"]["pixel_offset"] == 0.5 and "row 0 is the top" in info["conventions"]["row_order"]
    assert info["lights"][0]["direction"] == list(scene.lights[0].direction)
    assert info["materials"][0]["shininess"] == scene.objects[0].material.shininess
    assert info["render"]["shading"] == "phong" and info["render"]["highlight_guard"] is True


def test04_obj_normals_and_the_conventions_place_the_object(pack):
    """Project the OBJ with scene.json's matrices and conventions: the bounding box of the
    reference image's covered pixels is where the numbers say (row 0 at the top)."""
    folder = pack / "cube" / "gouraud"
    info = json.loads((folder / "scene.json").read_text())
    lines = (folder / "object-0.obj").read_text().splitlines()
    V = np.array([[float(x) for x in ln.split()[1:]] for ln in lines if ln.startswith("v ")])
    N = np.array([[float(x) for x in ln.split()[1:]] for ln in lines if ln.startswith("vn ")])
    assert len(N) == len(V) and np.allclose(np.linalg.norm(N, axis=1), 1.0)
    clip = (np.array(info["projection"]) @ np.array(info["view"]) @ np.c_[V, np.ones(len(V))].T).T
    ndc = clip[:, :2] / clip[:, 3:]
    W, H = info["viewport"]["width"], info["viewport"]["height"]
    x, y = (ndc[:, 0] + 1) / 2 * W, (1 - ndc[:, 1]) / 2 * H  # window coordinates, y down from row 0
    img = load_image(folder / "reference.exr")
    rows, cols = np.nonzero(img.max(axis=-1) > 0)
    # pixel (i, j) is covered only if its centre (i + 0.5, j + 0.5) is inside the projected hull
    assert cols.min() + 0.5 >= x.min() and cols.max() + 0.5 <= x.max()
    assert rows.min() + 0.5 >= y.min() and rows.max() + 0.5 <= y.max()
    assert cols.min() - 0.5 <= x.min() and rows.min() - 0.5 <= y.min()


def test05_scene_toml_renders_the_case_exactly(pack):
    for case in load_suite(only=ONLY):
        folder = pack / "cube" / case.shading
        image = render(load_scene(folder / "scene.toml"))
        np.testing.assert_array_equal(image, render(case_scene(case)))
        np.testing.assert_array_equal(load_image(folder / "reference.exr"), image)
        tags = png_tags((folder / "reference.png").read_bytes())
        assert tags["srgb"] and tags["bits"] == 8
        assert np.abs(load_image(folder / "reference.png") - image).max() < 2.5 / 255


def test06_export_keeps_the_new_options(tmp_path):
    """A scene with falloff, flat_at and pixel_offset round-trips through scene.toml."""
    from dataclasses import replace

    case = [c for c in load_suite(only="sphere-1") if c.shading == "flat"][0]
    scene = case_scene(case)
    scene = replace(scene.with_render(flat_at="first", pixel_offset=0.0),
                    lights=tuple(replace(L, falloff="inverse_square") for L in scene.lights))
    export_case(scene, tmp_path / "x")
    again = load_scene(tmp_path / "x" / "scene.toml")
    assert again.render.flat_at == "first" and again.render.pixel_offset == 0.0
    assert again.lights[0].falloff == "inverse_square"
    np.testing.assert_array_equal(render(again), render(scene))


def _candidates(pack, out):
    for entry in json.loads((pack / "index.json").read_text())["cases"]:
        (out / entry["case"]).mkdir(parents=True, exist_ok=True)
        shutil.copy(pack / entry["folder"] / "reference.png", out / entry["candidate"])
    return out


def test07_exported_references_pass_validate_candidates_and_a_flip_fails_exactly_that_case(pack, tmp_path):
    cands = _candidates(pack, tmp_path / "cands")
    res = CliRunner().invoke(main, ["validate", "--only", ONLY, "--candidates", str(cands), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "r" / "results.json").read_text())
    assert len(data["cases"]) == 6 and all(c["passed"] for c in data["cases"])
    assert all(c["label"].startswith("cube/") and c["threshold"] == DEFAULT_THRESHOLDS for c in data["cases"])
    assert "cube/gouraud.png" in (tmp_path / "r" / "index.html").read_text()
    # one candidate upside down and one missing: exactly those cases fail, against every reference
    img = load_image(cands / "cube" / "gouraud.png")
    save_png(img[::-1], cands / "cube" / "gouraud.png")
    (cands / "cube" / "flat.png").unlink()
    res = CliRunner().invoke(main, ["validate", "--only", ONLY, "--candidates", str(cands), "--json",
                                    str(tmp_path / "r.json"), "--out", str(tmp_path / "r")])
    assert res.exit_code == 2  # a missing image is an error (compare exits 2 on a missing file too)
    data = json.loads((tmp_path / "r.json").read_text())
    failed = {c["id"]: c for c in data["cases"] if not c["passed"]}
    assert set(failed) == {"cube/gouraud/pyrender", "cube/gouraud/mitsuba", "cube/flat/pyrender", "cube/flat/mitsuba"}
    assert {k: failed[k]["status"] for k in failed} == {"cube/gouraud/pyrender": "fail", "cube/gouraud/mitsuba": "fail",
                                                          "cube/flat/pyrender": "error", "cube/flat/mitsuba": "error"}
    assert {k: v for k, v in data["summary"].items() if k != "seconds"} == {"total": 6, "pass": 2, "fail": 2, "error": 2}
    assert "2 pass, 2 fail, 2 error in" in res.output
    assert "cube/flat/pyrender: ERROR: missing:" in res.output
    assert all(failed[f"cube/gouraud/{r}"]["error"] is None and failed[f"cube/gouraud/{r}"]["ssim"] < 0.99
               for r in ("pyrender", "mitsuba"))
    assert all(failed[f"cube/flat/{r}"]["error"].startswith("missing") for r in ("pyrender", "mitsuba"))
    # a failing candidate is diagnosed, against either reference, by the one true cause first and no
    # pair that only removes the references' own 8-bit rounding (no other convention changes this cube)
    for r in ("pyrender", "mitsuba"):
        diagnosis = failed[f"cube/gouraud/{r}"]["diagnosis"]
        assert diagnosis and diagnosis[0]["causes"] == ["flipped_vertically"] and diagnosis[0]["explains"], diagnosis
        assert failed[f"cube/gouraud/{r}"]["verdict"].startswith("FAIL: differs by known conventions: flipped_vertically")
        assert f"cube/gouraud/{r}: FAIL: differs by known conventions: flipped_vertically" in res.output
    assert all(c["within_1lsb_interior"] is not None for c in data["cases"] if c["error"] is None)
    assert all(c["within_1lsb_interior"] >= 0.99 for c in data["cases"] if c["passed"])
    assert "--only 'cube*'" in (pack / "README.md").read_text() or ONLY in (pack / "README.md").read_text()


@pytest.mark.slow
def test08_whole_suite_round_trip(tmp_path):
    out = tmp_path / "pack"
    assert CliRunner().invoke(main, ["export-suite", str(out)]).exit_code == 0
    cands = _candidates(out, tmp_path / "cands")
    res = CliRunner().invoke(main, ["validate", "--candidates", str(cands), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output


def test09_a_two_material_mesh_exports_both_materials(tmp_path):
    """An object with several material slots keeps them: one usemtl group each, and the pack's
    scene.toml (reading its own MTL) renders the case exactly."""
    out = tmp_path / "pack"
    export_suite(out, only="real-materials/phong/*")
    folder = out / "real-materials" / "phong"
    text = (folder / "object-0.obj").read_text()
    assert text.count("usemtl ") >= 2
    info = json.loads((folder / "scene.json").read_text())
    assert len(info["objects"][0]["materials"]) == 2
    case = load_suite(only="real-materials/phong/*")[0]
    image = render(load_scene(folder / "scene.toml"))
    assert image.max() > 0.05
    np.testing.assert_array_equal(image, render(case_scene(case)))
