"""The whole reference pack as a renderer's test suite (issue 29): every folder passable from what it says.

One export of the default suite (module fixture) serves every test here: each folder's
``scene.toml`` renders its ``reference.exr`` bit for bit, and a renderer that is not phongref
(``tests/pack_renderer.py``: numpy, reading only ``scene.json`` and the OBJ files) passes the
default verdict on every folder.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

import pack_renderer
from phongref import compare_image, load_scene, render
from phongref.comparison import DEFAULT_THRESHOLDS, measure
from phongref.export import agreement_cases, export_suite, load_pack, run_candidates
from phongref.imageio import from_array, load_image
from phongref.validate import DEFAULT_SUITE, load_suite
from phongref.verdict import judge

TIMES: dict = {}  # seconds of each stage (printed by the last test, for the report)


@pytest.fixture(scope="module")
def whole_pack(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole-pack")
    t0 = time.perf_counter()
    export_suite(out)
    TIMES["export"] = time.perf_counter() - t0
    return out


def _entries(pack):
    return json.loads((pack / "index.json").read_text())["cases"]


def test01_the_pack_holds_every_agreement_case_and_says_the_polygon_grouping(whole_pack):
    entries = _entries(whole_pack)
    folders = {(c.name, c.shading) for c in agreement_cases(load_suite((DEFAULT_SUITE,)))}
    assert {(e["case"], e["shading"]) for e in entries} == folders and len(entries) == len(folders) >= 97
    grouped = [e for e in entries if "polygons" in e["case"]]
    assert {e["folder"] for e in grouped} == {"flat-fragment-polygons/flat", "real-beast-polygons/flat"}
    for e in grouped:
        folder = whole_pack / e["folder"]
        info = json.loads((folder / "scene.json").read_text())
        obj = info["objects"][0]
        assert obj["flat_per"] == "polygon" and 0 < obj["polygons"] < obj["triangles"]
        faces = [ln for ln in (folder / "object-0.obj").read_text().splitlines() if ln.startswith("f ")]
        assert len(faces) == obj["polygons"] and sum(len(f.split()) - 3 for f in faces) == obj["triangles"]
        assert 'flat_per = "polygon"' in (folder / "scene.toml").read_text()
    # a folder without the grouping writes triangles and says so
    info = json.loads((whole_pack / "cube" / "flat" / "scene.json").read_text())
    assert info["objects"][0]["flat_per"] == "triangle" and "polygons" not in info["objects"][0]


@pytest.fixture(scope="module")
def independent(whole_pack, tmp_path_factory):
    """tests/pack_renderer.py's image of every folder, as CANDIDATES/<case>/<shading>.npy (linear float32)."""
    out = tmp_path_factory.mktemp("independent")
    t0 = time.perf_counter()
    for e in _entries(whole_pack):
        (out / e["case"]).mkdir(exist_ok=True)
        np.save(out / e["case"] / f"{e['shading']}.npy", pack_renderer.render(whole_pack / e["folder"]))
    TIMES["independent"] = time.perf_counter() - t0
    return out


FULL: dict = {}  # folder → the full install's comparison of the independent image (test02, for test03)


def test02_every_scene_toml_renders_its_reference_bit_for_bit(whole_pack, independent):
    """phongref's render of each folder's scene.toml is its reference.exr (and reference.npy) exactly;
    the full install's compare_image of the independent renderer's image is recorded for test03."""
    t0 = time.perf_counter()
    for e in _entries(whole_pack):
        folder = whole_pack / e["folder"]
        scene = load_scene(folder / "scene.toml")
        image = render(scene)
        reference = load_image(folder / "reference.exr")
        assert reference.max() > 0.05, e["folder"]  # not a blank pair
        np.testing.assert_array_equal(image, reference, err_msg=e["folder"])
        np.testing.assert_array_equal(np.load(folder / "reference.npy"), reference, err_msg=e["folder"])
        FULL[e["folder"]] = compare_image(scene, independent / e["case"] / f"{e['shading']}.npy")
    TIMES["phongref"] = time.perf_counter() - t0
    assert len(FULL) >= 97


def test03_an_independent_renderer_passes_every_folder_offline_as_on_the_full_install(whole_pack, independent):
    """tests/pack_renderer.py reads scene.json and the OBJ files only; its image meets every folder's
    thresholds (the default verdict) in ``validate --candidates --pack``'s check against the stored
    reference, with the same metrics and verdict as the full install's compare_image (test02)."""
    t0 = time.perf_counter()
    results = run_candidates(load_pack(whole_pack), independent, diagnose=False, keep_images=False)
    TIMES["offline"] = time.perf_counter() - t0
    assert len(results) == len(_entries(whole_pack)) >= 97
    failed = {r.id: r.verdict for r in results if r.status != "pass"}
    assert not failed, failed
    for r in results:
        assert r.threshold == DEFAULT_THRESHOLDS and r.coverage > 0.01 and r.iou > 0.99
        full = FULL[r.id] if r.id in FULL else pytest.fail(f"test02 did not run for {r.id}")
        assert full.passed and full.failures == () and r.failures == []
        for k in ("ssim", "psnr", "within_1lsb", "within_1lsb_interior", "iou", "max_abs"):
            assert getattr(r, k) == full.metrics[k], (r.id, k)


def test04_the_independent_renderer_is_not_blind(whole_pack):
    """The same renderer with one convention changed fails: upside down, or without the polygon
    grouping on a polygon case (each triangle its own polygon: the issue's 50 % interior)."""
    folder = whole_pack / "real-beast-polygons" / "flat"
    reference = load_image(folder / "reference.exr")
    image = pack_renderer.render(folder)
    assert not judge(measure(from_array(image), reference), DEFAULT_THRESHOLDS)
    assert judge(measure(from_array(image[::-1].copy()), reference), DEFAULT_THRESHOLDS)
    info = json.loads((folder / "scene.json").read_text())
    info["objects"][0]["flat_per"] = "triangle"
    text = (folder / "object-0.obj").read_text()
    tri = pack_renderer.read_obj(folder / "object-0.obj")
    lines = [ln for ln in text.splitlines() if not ln.startswith("f ")]
    lines += [f"f {a + 1}//{na + 1} {b + 1}//{nb + 1} {c + 1}//{nc + 1}"
              for (a, b, c), (na, nb, nc) in zip(tri[2].tolist(), tri[3].tolist())]
    alt = folder.parent / "as-triangles"
    alt.mkdir()
    (alt / "object-0.obj").write_text("\n".join(lines) + "\n")
    (alt / "scene.json").write_text(json.dumps(info))
    assert judge(measure(from_array(pack_renderer.render(alt)), reference), DEFAULT_THRESHOLDS)


def _edited(folder, tmp, edit):
    """A copy of the pack folder's scene.json and OBJ files with ``edit(info)`` applied to scene.json."""
    import shutil

    shutil.copytree(folder, tmp, ignore=shutil.ignore_patterns("reference.*"))
    info = json.loads((tmp / "scene.json").read_text())
    edit(info)
    (tmp / "scene.json").write_text(json.dumps(info))
    return tmp


def test05_the_new_cases_catch_what_the_pack_missed(whole_pack, tmp_path):
    """A renderer that ignores the clear colour, ignores the falloff, never clips at the near plane
    or has no highlight guard passed every folder before; each now fails its case (and only its
    convention changed: the same renderer passes them as they are, test03)."""
    def fails(folder, image):
        ref = load_image(folder / "reference.exr")
        bg = json.loads((folder / "scene.json").read_text())["render"]["background"]
        return judge(measure(from_array(image), ref, bg), DEFAULT_THRESHOLDS)

    def set_render(**kw):
        return lambda info: info["render"].update(kw)

    def no_falloff(info):
        for L in info["lights"]:
            L["falloff"] = "none"

    for shading in ("flat", "gouraud", "phong"):
        bg = whole_pack / "background" / shading
        assert fails(bg, pack_renderer.render(_edited(bg, tmp_path / f"bg-{shading}", set_render(background=[0, 0, 0]))))
        fo = whole_pack / "falloff" / shading
        assert fails(fo, pack_renderer.render(_edited(fo, tmp_path / f"fo-{shading}", no_falloff)))
        near = whole_pack / "near-clip" / shading
        assert fails(near, pack_renderer.render(near, clip=False))
    for shading in ("gouraud", "phong"):
        guard = whole_pack / "highlight-guard" / shading
        assert fails(guard, pack_renderer.render(_edited(guard, tmp_path / f"g-{shading}",
                                                         set_render(highlight_guard=False))))


#: For each id of the vocabulary, one pack case whose default verdict fails that mistake (from
#: scripts/catch_table.py, whose table in docs/checking-your-renderer.md lists every catching case).
CATCHERS = {
    "srgb_vs_linear": "sphere-1/phong", "gamma_2_2": "sphere-1/phong", "flipped_vertically": "sphere-1/phong",
    "bgr_order": "sphere-1/phong", "half_pixel_offset": "sphere-3/phong", "blinn_vs_phong": "sphere-3/phong",
    "phong_vs_blinn": "blinn/phong", "missing_highlight_guard": "highlight-guard/phong",
    "not_renormalized": "sphere-1/phong", "gouraud_for_phong": "sphere-1/phong", "phong_for_gouraud": "sphere-1/gouraud",
    "flat_at_vertex": "sphere-1/flat", "inverted_normals": "sphere-1/phong", "inverse_square_falloff": "sphere-1/phong",
    "other_normal_weighting": "torus-8/gouraud", "flat_per_fragment": "sphere-1/flat",
    "two_sided_lighting": "one-sided/phong", "one_sided_lighting": "two-sided/phong",
    "local_viewer": "orthographic/phong", "infinite_viewer": "sphere-1/phong", "normalized_specular": "sphere-1/phong",
    "flat_for_smooth": "sphere-1/phong", "smooth_for_flat": "sphere-1/flat", "supersampled": "sphere-1/phong",
    # issue 27's ids (phongref.testing.mistaken reads their rows of the conventions table)
    "vertex_clamp": "two-lights/gouraud", "attenuation": "sphere-1/phong", "attenuated_ambient": "attenuation/phong",
    "flat_vertex_normal": "sphere-1/flat", "specular_times_nl": "sphere-1/phong", "schlick_fresnel": "highlight-guard/phong",
    "brdf_normalized_specular": "sphere-1/phong",
}


def test06_every_id_of_the_vocabulary_fails_some_pack_case(whole_pack, tmp_path):
    """Each mistake (phongref.testing.mistaken: the scene as a renderer with it renders it, or the
    image stored the wrong way) fails the default verdict on its catching case."""
    from phongref.comparison import DIAGNOSES
    from phongref.testing import catches

    assert set(CATCHERS) == set(DIAGNOSES)
    cases = {c.id: c for c in load_pack(whole_pack)}
    for mistake, case_id in CATCHERS.items():
        got = catches([cases[case_id]], [mistake], out=tmp_path)
        assert got["tried"][mistake] == 1 and got[mistake] == [case_id], (mistake, case_id)
    # a mistake that changes nothing in a case is not tried there (Blinn asked for: no blinn_vs_phong)
    assert catches([cases["blinn/phong"]], ["blinn_vs_phong"], out=tmp_path)["tried"]["blinn_vs_phong"] == 0


@pytest.mark.slow
def test07_the_catch_table_every_id_on_every_case(whole_pack, tmp_path):
    """The exhaustive table (scripts/catch_table.py): every id caught by at least one case."""
    from phongref.testing import catches

    table = catches(load_pack(whole_pack), out=tmp_path)
    tried = table.pop("tried")
    assert all(tried.values()) and not [m for m, ids in table.items() if not ids], table


def test08_timings(whole_pack, independent):
    """Not a check: the stages' seconds, for the issue's report (pytest -s shows them)."""
    print("test_pack seconds:", {k: round(v, 1) for k, v in TIMES.items()})
    assert set(TIMES) >= {"export", "independent"}
