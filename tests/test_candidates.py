"""Checking another renderer's images (issue 29): one status vocabulary, consistent exits, nothing
ignored silently, one rule for untagged data, the pack driving the check on a light install."""

from __future__ import annotations

import json
import re
import shutil
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import cli_without, light_blocked

from phongref.cli import main
from phongref.errors import SceneError, SceneWarning
from phongref.export import candidate_plan, export_suite, load_pack, run_candidates, scan_candidates
from phongref.imageio import auto_encoding, from_array, load_image, read_image, save_png
from phongref.validate import DEFAULT_SUITE, load_suite
from phongref.verdict import STATUSES, exit_status, status

ONLY = "cube"


@pytest.fixture(scope="module")
def pack(tmp_path_factory):
    out = tmp_path_factory.mktemp("cube-pack")
    export_suite(out, only=ONLY)
    return out


def _copy_references(pack, out):
    for e in json.loads((pack / "index.json").read_text())["cases"]:
        (out / e["case"]).mkdir(parents=True, exist_ok=True)
        shutil.copy(pack / e["folder"] / "reference.png", out / e["candidate"])
    return out


def test01_three_words_and_one_exit_rule():
    assert STATUSES == ("pass", "fail", "error")
    assert [status(True, None), status(False, None), status(False, "missing: x")] == list(STATUSES)
    assert exit_status([]) == 0 and exit_status(["pass"]) == 0
    assert exit_status(["pass", "fail"]) == 1 and exit_status(["fail", "error"]) == 2 and exit_status(["error"]) == 2


def test02_the_same_codes_read_the_same_however_they_come(tmp_path):
    """Integer codes are sRGB, floats linear: an untagged PNG, a uint8 .npy and a uint8 array of the
    same codes give the same linear pixels (before, the array was read as linear)."""
    rng = np.random.default_rng(3)
    codes = rng.integers(0, 256, size=(5, 7, 3), dtype=np.uint8)
    from PIL import Image

    Image.fromarray(codes).save(tmp_path / "untagged.png")
    np.save(tmp_path / "codes.npy", codes)
    png, npy = read_image(tmp_path / "untagged.png"), read_image(tmp_path / "codes.npy")
    arr = from_array(codes, encoding="auto")
    assert png.encoding == npy.encoding == arr.encoding == auto_encoding(True) == "srgb"
    np.testing.assert_array_equal(png.pixels, npy.pixels)
    np.testing.assert_array_equal(png.pixels, arr.pixels)
    floats = codes / 255.0
    np.save(tmp_path / "floats.npy", floats.astype(np.float32))
    assert read_image(tmp_path / "floats.npy").encoding == auto_encoding(False) == "linear"
    # the rule reaches compare_image: uint8 codes of an exact sRGB image pass
    from phongref import Camera, Light, RenderSettings, Scene, SceneObject, compare_image, render
    from phongref.imageio import to_uint8

    scene = Scene(camera=Camera(width=48, height=48), render=RenderSettings(shading="phong"),
                  lights=(Light(kind="point", position=(2.0, 2.0, 3.0)),),
                  objects=(SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}),))
    image = render(scene)
    assert compare_image(scene, to_uint8(image, srgb=True)).passed
    assert not compare_image(scene, to_uint8(image, srgb=False)).passed  # linear codes are not sRGB codes


def _one_line_error(args):
    out = CliRunner().invoke(main, args)
    assert out.exit_code == 2, out.output
    lines = out.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("phongref: error: "), out.output
    return lines[0]


def test03_compare_says_what_the_arguments_are(pack, tmp_path):
    folder = pack / "cube" / "phong"
    png = folder / "reference.png"
    assert "is JSON" in _one_line_error(["compare", str(folder / "scene.json"), str(png)])
    assert "is a folder" in _one_line_error(["compare", str(folder), str(png)])
    assert "(it holds scene.toml)" in _one_line_error(["compare", str(folder), str(png)])
    assert "is an image, not a scene file" in _one_line_error(["compare", str(png), str(folder / "scene.toml")])
    assert "is a folder" in _one_line_error(["compare", str(folder / "scene.toml"), str(folder)])
    bad = load_image(png)
    bad[7, 11, 1] = np.nan
    np.save(tmp_path / "nan.npy", bad)
    line = _one_line_error(["compare", str(folder / "scene.toml"), str(tmp_path / "nan.npy")])
    assert "nan.npy pixel (row 7, column 11) = nan" in line and "1 pixel holds" in line and "np.float64" not in line


def test04_a_bad_candidate_is_an_error_with_the_same_exit_in_validate_and_compare(pack, tmp_path):
    cands = _copy_references(pack, tmp_path / "c")
    save_png(np.zeros((10, 12, 3)), cands / "cube" / "gouraud.png")  # the wrong size
    out = CliRunner().invoke(main, ["compare", str(pack / "cube" / "gouraud" / "scene.toml"),
                                    str(cands / "cube" / "gouraud.png")])
    assert out.exit_code == 2 and "12×10" in out.output
    res = CliRunner().invoke(main, ["validate", "--only", ONLY, "--candidates", str(cands), "--json",
                                    str(tmp_path / "r.json"), "--out", str(tmp_path / "r"), "--pack", str(pack)])
    assert res.exit_code == 2, res.output
    data = json.loads((tmp_path / "r.json").read_text())
    assert [c["status"] for c in data["cases"]] == ["pass", "error", "pass"]
    assert data["summary"]["error"] == 1 and data["summary"]["pass"] == 2 and data["summary"]["fail"] == 0
    assert "cube/gouraud: ERROR: image = " in res.output and "2 pass, 0 fail, 1 error in" in res.output
    html = (tmp_path / "r" / "index.html").read_text()
    assert 'value="error" checked> error (1)' in html and "missing" not in html and "fail FAIL" not in html


def test05_nothing_in_the_candidates_is_ignored_silently(pack, tmp_path):
    cands = _copy_references(pack, tmp_path / "c")
    (cands / "cueb").mkdir()
    (cands / "notes.txt").write_text("x")
    shutil.move(cands / "cube" / "flat.png", cands / "cube" / "flat.jpg")
    (cands / "cube" / "phong").mkdir()
    shutil.copy(cands / "cube" / "phong.png", cands / "cube" / "phong" / "image.png")
    np.save(cands / "cube" / "phong.npy", load_image(cands / "cube" / "phong.png"))
    (cands / "cube" / "glossy.png").write_bytes(b"")
    cases = load_pack(pack)
    with pytest.warns(SceneWarning) as record:
        found = scan_candidates(cands, cases)
    said = [str(w.message) for w in record]
    expected = ["cueb/ is not read: no case is called 'cueb' (did you mean 'cube'?)",
                "notes.txt is not read: no case is called 'notes.txt'", "cube/flat.jpg: .jpg is not an image phongref reads",
                "cube/glossy.png is not read: case cube has no shading 'glossy'",
                "cube/phong/ is not read: a folder; the image goes in cube/phong.png",
                "cube/phong.png and phong.npy are both there: phong.png is used"]
    for text in expected:
        assert sum(text in s for s in said) == 1, (text, said)
    assert len(said) == len(expected), said
    assert found[("cube", "flat")] is None and found[("cube", "phong")].name == "phong.png"
    with pytest.warns(SceneWarning):
        results = run_candidates(cases, cands)
    flat = next(r for r in results if r.shading == "flat")
    assert flat.status == "error" and "flat.jpg is not a format phongref reads" in flat.error
    # the warnings reach the command line, one line each
    res = CliRunner().invoke(main, ["validate", "--candidates", str(cands), "--pack", str(pack), "--out", str(tmp_path / "r")])
    assert res.exit_code == 2 and res.output.count("phongref: warning: --candidates: ") == len(expected), res.output


def test06_the_plan_counts_what_it_judges_and_refuses_what_it_cannot_honour(pack, tmp_path):
    suite = load_suite((DEFAULT_SUITE,))
    from phongref.export import agreement_cases

    agree = agreement_cases(suite)
    line = candidate_plan(agree, tmp_path, suite_cases=suite)
    images = len({(c.name, c.shading) for c in agree})
    assert f"checking {images} candidate images" in line and f": {len(agree)} comparisons" in line
    assert f"{len(suite) - len(agree)} cases of the suite are not agreement cases and not judged" in line
    cands = _copy_references(pack, tmp_path / "c")
    for flag in (["--jobs", "2"], ["--stress"], ["--scheduler", "local:2"]):
        line = _one_line_error(["validate", "--only", ONLY, "--candidates", str(cands), *flag])
        assert flag[0] in line and "--candidates checks the images in this process" in line
    assert "give them with --candidates" in _one_line_error(["validate", "--pack", str(pack)])
    assert "not a reference pack" in _one_line_error(["validate", "--candidates", str(cands), "--pack", str(cands)])
    assert "is the pack itself" in _one_line_error(["validate", "--candidates", str(pack), "--pack", str(pack)])
    assert "is a reference pack: give the pack with --pack" in _one_line_error(["validate", "--candidates", str(pack)])
    res = CliRunner().invoke(main, ["validate", "--only", ONLY, "--candidates", str(cands), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0 and res.output.startswith("checking 3 candidate images in c: 6 comparisons"), res.output
    assert "6 pass, 0 fail, 0 error in" in res.output
    # --only leaves the other cases' images unread without a word: they are meant for those cases
    res = CliRunner().invoke(main, ["validate", "--only", "cube/flat", "--candidates", str(cands), "--pack", str(pack),
                                    "--out", str(tmp_path / "r")])
    assert res.exit_code == 0 and "warning" not in res.output and "1 pass, 0 fail, 0 error" in res.output, res.output
    assert res.output.startswith("checking 1 candidate image in c against") and "(1 comparison;" in res.output


def test07_the_pack_drives_the_check_and_junit_says_each_case(pack, tmp_path):
    cands = _copy_references(pack, tmp_path / "c")
    img = load_image(cands / "cube" / "gouraud.png")
    save_png(img[::-1], cands / "cube" / "gouraud.png")
    res = CliRunner().invoke(main, ["validate", "--candidates", str(cands), "--pack", str(pack), "--json",
                                    str(tmp_path / "r.json"), "--junit", str(tmp_path / "j.xml"), "--out", str(tmp_path / "r")])
    assert res.exit_code == 1, res.output
    assert res.output.startswith("checking 3 candidate images in c against the stored references of the pack")
    data = json.loads((tmp_path / "r.json").read_text())
    assert [(c["id"], c["status"], c["reference"]) for c in data["cases"]] == [
        ("cube/flat", "pass", "pack"), ("cube/gouraud", "fail", "pack"), ("cube/phong", "pass", "pack")]
    gouraud = data["cases"][1]
    assert gouraud["diagnosis"][0]["causes"] == ["flipped_vertically"]  # this install diagnoses
    assert "cube/gouraud: FAIL: differs by known conventions: flipped_vertically" in res.output
    suite = ET.parse(tmp_path / "j.xml").getroot()
    assert suite.get("tests") == "3" and suite.get("failures") == "1" and suite.get("errors") == "0"
    failure = suite.find("testcase[@name='cube/gouraud']/failure")
    assert failure.get("message").startswith("FAIL: differs by known conventions: flipped_vertically")
    assert "flipped_vertically: explains" in failure.text
    assert f"report: {tmp_path / 'r' / 'index.html'}#" in failure.text  # the card, for the CI's reader
    assert suite.find("testcase[@name='cube/flat']/failure") is None
    # the report names the user's case and files, with a runnable inspect command and no empty rows
    html = (tmp_path / "r" / "index.html").read_text()
    # (validate tells the report the cases and the candidate folder: the command names the pack's scene file)
    cmd = re.search(r'data-inspect-cmd="phongref inspect ([^" ]*cube/gouraud/scene\.toml)"', html)
    assert cmd and Path(cmd.group(1)).resolve() == (pack / "cube" / "gouraud" / "scene.toml").resolve(), cmd
    assert "inspect SCENE" not in html and "cube/gouraud.png" in html
    assert "silhouette px" not in html and "fail FAIL" not in html and "sphere.toml" not in html
    # the pack's verdict is the full install's: the same images against the suite's references
    full = run_candidates(load_suite(only=ONLY), cands, diagnose=False)
    by_image = {}
    for r in full:
        by_image.setdefault(f"{r.name}/{r.shading}", []).append(r.status)
    assert {k: ("pass" if set(v) == {"pass"} else "fail") for k, v in by_image.items()} == \
        {c["id"]: c["status"] for c in data["cases"]}


def test08_a_light_install_judges_the_pack_without_any_renderer(pack, tmp_path):
    """In a process where nothing outside the core install can be imported (Dr.Jit, Mitsuba, pyrender,
    PyOpenGL, trimesh, SciPy, scikit-image, ...: as with only ``pip install phongref``), --pack gives
    the same verdicts and metrics, and says where the diagnosis needs the full install."""
    from phongref.environment import EXTRAS

    blocked = light_blocked()
    assert set(EXTRAS["render"]["modules"]) <= set(blocked)  # the render extra's import names
    cands = _copy_references(pack, tmp_path / "c")
    img = load_image(cands / "cube" / "gouraud.png")
    save_png(img[::-1], cands / "cube" / "gouraud.png")
    args = ["validate", "--candidates", str(cands), "--pack", str(pack), "--out", str(tmp_path / "r")]
    light = cli_without(blocked, *args, "--json", str(tmp_path / "light.json"))
    assert (light.exit, light.loaded) == (1, []), light.stdout + light.stderr
    assert "diagnosis: only the image's own conventions were tried (row and channel order, encoding: they render " \
           "nothing); naming a rendering mistake renders alternatives with phongref's rasterizer, which needs the " \
           "full install (Dr.Jit: pip install 'phongref[render]')" in light.stdout
    with warnings.catch_warnings():
        full = CliRunner().invoke(main, args + ["--json", str(tmp_path / "full.json")])
    assert full.exit_code == 1
    a, b = (json.loads((tmp_path / f).read_text())["cases"] for f in ("light.json", "full.json"))
    for x, y in zip(a, b):
        assert x["status"] == y["status"] and all(x[m] == y[m] for m in ("ssim", "psnr", "within_1lsb_interior", "iou"))
    # the flip is the image's own convention: named without a renderer, as the full install names it
    assert a[1]["diagnosis"][0]["causes"] == b[1]["diagnosis"][0]["causes"] == ["flipped_vertically"], (a[1], b[1])
    assert a[1]["diagnosis"][0]["explains"] and "Only the image's own conventions were tried" in a[1]["reason"]


def test08b_the_light_install_refuses_an_exr_candidate_in_one_line(pack, tmp_path):
    """EXR is read through Mitsuba: in a light process an .exr candidate is that case's error, saying
    so and what to store instead; the other cases are judged."""
    cands = _copy_references(pack, tmp_path / "c")
    (cands / "cube" / "phong.png").unlink()
    shutil.copy(pack / "cube" / "phong" / "reference.exr", cands / "cube" / "phong.exr")
    light = cli_without(light_blocked(), "validate", "--candidates", str(cands), "--pack", str(pack), "--out",
                        str(tmp_path / "r"))
    assert (light.exit, light.loaded) == (2, []), light.stdout + light.stderr
    assert "cube/phong: ERROR: image = " in light.stdout and "reading EXR needs Mitsuba" in light.stdout
    assert "2 pass, 0 fail, 1 error" in light.stdout, light.stdout


def test09_a_pack_with_no_such_case_is_one_error(pack):
    with pytest.raises(SceneError, match="matches no case of the pack"):
        load_pack(pack, only="sphere*")
    # the pack's index.json names the pack too (export_suite returns it); another file is one clear error
    assert [c.id for c in load_pack(pack / "index.json")] == [c.id for c in load_pack(pack)]
    with pytest.raises(SceneError, match="is a file; a reference pack is the folder that holds index.json"):
        load_pack(pack / "README.md")


def test09b_a_pack_with_no_cases_says_so_not_only(pack, tmp_path):
    """An index.json with an empty case list is the pack's error, not --only's (no globs were given)."""
    import json

    empty = tmp_path / "empty"
    empty.mkdir()
    data = json.loads((pack / "index.json").read_text())
    (empty / "index.json").write_text(json.dumps({**data, "cases": []}))
    with pytest.raises(SceneError, match="holds no cases") as got:
        load_pack(empty)
    assert "--only" not in str(got.value)
    # the Python API given cases none of which is an agreement case: the cases' error, not --only's
    from phongref.export import is_agreement, run_candidates
    from phongref.validate import load_suite

    others = [c for c in load_suite() if not is_agreement(c)]
    assert others
    with pytest.raises(SceneError, match="hold no agreement case") as got:
        run_candidates(others, tmp_path)
    assert got.value.field == "cases" and "--only" not in str(got.value)
