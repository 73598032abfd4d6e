"""Image I/O, `phongref compare` and the diagnosis of convention mistakes (issue: check your own renderer)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner

from phongref import Camera, Light, Material, RenderSettings, Scene, SceneError, SceneObject, render
from phongref.cli import main
from phongref.comparison import (DEFAULT_THRESHOLDS, DIAGNOSES, UNREPRODUCIBLE, compare_image, parse_threshold,
                                 thresholds_with)
from phongref.mistakes import MISTAKES, candidate, demo_scene, untagged_png
from phongref.imageio import (decode, encode, from_array, load_image, png_tags, read_image, save_exr, save_npy,
                              save_png, srgb_decode, srgb_encode, to_uint8)
from phongref.meshes import Mesh
from phongref.normals import vertex_normals

#: A phongref-made candidate is exact up to its file's quantization: hold it to every pixel.
STRICT = {**DEFAULT_THRESHOLDS, "within_1lsb": 0.99}

SCENE_TOML = """
[camera]
eye = [0.0, 0.3, 3.0]
fov_y = 45.0
width = 64
height = 64
[render]
shading = "phong"
[[lights]]
kind = "point"
position = [1.5, 2.5, 1.0]
ambient = [0.3, 0.3, 0.3]
diffuse = [0.9, 0.85, 0.8]
[[objects]]
mesh = { generator = "icosphere", subdivisions = 1 }
normals = "angle"
[objects.material]
ambient = [0.2, 0.1, 0.05]
diffuse = [0.8, 0.4, 0.2]
specular = [0.6, 0.6, 0.6]
shininess = 12.0
"""


make = demo_scene  # the scene of SCENE_TOML in Python, with changes: coloured, coarse, 64²


def scene_toml(scene: Scene) -> str:
    """``scene`` (generator meshes, table materials) as a scene file, for the CLI."""
    from dataclasses import fields

    def value(v):
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return json.dumps(list(v) if isinstance(v, tuple) else v)

    def table(obj, skip=("where",)):
        return [f"{f.name} = {value(getattr(obj, f.name))}" for f in fields(obj)
                if f.name not in skip and getattr(obj, f.name) is not None]

    lines = ["[camera]", *table(scene.camera), "[render]", *table(scene.render)]
    for L in scene.lights:
        lines += ["[[lights]]", *table(L)]
    for o in scene.objects:
        lines += ["[[objects]]", f"mesh = {value(o.mesh)}", f"normals = {value(o.normals)}", "[objects.material]",
                  *table(o.material)]
    return "\n".join(lines) + "\n"


# ---- image I/O ----------------------------------------------------------------------------

def test01_transfer_functions_closed_form():
    assert srgb_encode(np.array(0.0031308)) == pytest.approx(0.04045, abs=1e-5)
    assert srgb_encode(np.array(1.0)) == pytest.approx(1.0)
    assert srgb_decode(np.array(0.5)) == pytest.approx(((0.5 + 0.055) / 1.055) ** 2.4)
    x = np.linspace(0, 1, 101)
    np.testing.assert_allclose(srgb_decode(srgb_encode(x)), x, atol=1e-12)
    np.testing.assert_allclose(encode(x, "gamma 2.2"), x ** (1 / 2.2))
    np.testing.assert_allclose(decode(encode(x, "gamma 2.2"), "gamma 2.2"), x, atol=1e-12)
    assert to_uint8(np.full((1, 1, 3), 0.5))[0, 0, 0] == 128
    assert to_uint8(np.full((1, 1, 3), 0.5), srgb=True)[0, 0, 0] == 188


@pytest.mark.parametrize("encoding", ["srgb", "linear", "gamma 1.8"])
@pytest.mark.parametrize("bits", [8, 16])
def test02_png_is_tagged_and_reads_back(tmp_path, encoding, bits):
    x = np.random.default_rng(1).random((5, 7, 3)).astype(np.float32)
    p = save_png(x, tmp_path / "x.png", encoding=encoding, bits=bits)
    tags = png_tags(p.read_bytes())
    assert tags["bits"] == bits and tags["srgb"] == (encoding == "srgb")
    assert tags["gamma"] == pytest.approx({"srgb": 0.45455, "linear": 1.0, "gamma 1.8": 1 / 1.8}[encoding], abs=1e-5)
    img = read_image(p)
    assert img.encoding == encoding and img.bits == bits and img.pixels.shape == (5, 7, 3)
    # half a code of the stored values, as linear values (the sRGB curve is steepest at 1)
    step = 0.5 / ((1 << bits) - 1) * (2.5 if encoding != "linear" else 1.0)
    assert np.abs(img.pixels - x).max() <= step


def test03_untagged_png_is_srgb_alpha_ignored_grey_expanded(tmp_path):
    from PIL import Image

    x = np.random.default_rng(2).random((4, 6, 3))
    codes = np.round(srgb_encode(x) * 255).astype(np.uint8)
    Image.fromarray(np.dstack([codes, np.full((4, 6), 9, np.uint8)])).save(tmp_path / "rgba.png")
    img = read_image(tmp_path / "rgba.png")
    assert img.encoding == "srgb" and img.bits == 8
    np.testing.assert_allclose(img.pixels, srgb_decode(codes / 255.0), atol=1e-6)
    # --encoding linear overrides the tags: the stored values as they are
    np.testing.assert_allclose(load_image(tmp_path / "rgba.png", encoding="linear"), codes / 255.0, atol=1e-6)
    raw = png_tags(save_png(codes / 255.0, tmp_path / "raw.png", encoding="linear", tagged=False).read_bytes())
    assert not raw["srgb"] and raw["gamma"] is None and read_image(tmp_path / "raw.png").encoding == "srgb"
    Image.fromarray(codes[..., 0]).save(tmp_path / "grey.png")
    grey = load_image(tmp_path / "grey.png")
    assert grey.shape == (4, 6, 3) and np.all(grey[..., 0] == grey[..., 2])


def test04_exr_and_npy_are_linear(tmp_path):
    x = np.random.default_rng(3).random((6, 5, 3)).astype(np.float32)
    np.testing.assert_array_equal(load_image(save_exr(x, tmp_path / "x.exr")), x)
    np.testing.assert_array_equal(load_image(save_npy(x, tmp_path / "x.npy")), x)
    assert read_image(tmp_path / "x.exr").bits is None


def test05_bad_images_name_the_problem(tmp_path):
    with pytest.raises(SceneError, match="cannot be read: no such file$"):  # as a missing scene file says it
        load_image(tmp_path / "none.png")
    for missing in ("none.npy", "none.exr"):
        with pytest.raises(SceneError, match="cannot be read: no such file$"):
            load_image(tmp_path / missing)
    (tmp_path / "x.jpg").write_bytes(b"x")
    with pytest.raises(SceneError, match="unknown image format"):
        load_image(tmp_path / "x.jpg")
    np.save(tmp_path / "nan.npy", np.full((2, 2, 3), np.nan, np.float32))
    with pytest.raises(SceneError, match="finite"):
        load_image(tmp_path / "nan.npy")
    np.save(tmp_path / "flat.npy", np.zeros((2, 2), np.float32))
    with pytest.raises(SceneError, match=r"\[H, W, 3\]"):
        load_image(tmp_path / "flat.npy")
    with pytest.raises(SceneError, match="encoding"):
        load_image(tmp_path / "flat.npy", encoding="rec709")


# ---- compare ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("scene") / "ball.toml"
    p.write_text(SCENE_TOML)
    return p


def test06_phongref_render_in_every_format_passes_compare(tmp_path, scene_file):
    from phongref import load_scene

    img = render(load_scene(scene_file))
    files = [save_png(img, tmp_path / "srgb.png"), save_png(img, tmp_path / "linear.png", encoding="linear"),
             save_png(img, tmp_path / "srgb16.png", bits=16), save_exr(img, tmp_path / "x.exr"),
             save_npy(img, tmp_path / "x.npy")]
    for f in files:
        out = CliRunner().invoke(main, ["compare", str(scene_file), str(f), "--json", str(tmp_path / "c.json")])
        assert out.exit_code == 0, (f.name, out.output)
        data = json.loads((tmp_path / "c.json").read_text())
        assert set(data) >= {"scene", "image", "reference", "encoding", "metrics", "thresholds", "passed", "diagnosis"}
        assert set(data["metrics"]) == {"ssim", "psnr", "flip", "max_abs", "mean_abs", "within_1lsb", "within_1lsb_interior",
                                        "iou", "within_1lsb_silhouette"}
        assert data["passed"] and data["image"] == f.name
        # an exact renderer scores 100 % within one code of its own encoding
        assert data["metrics"]["within_1lsb"] == 1.0 and data["metrics"]["iou"] == 1.0


def test07_srgb_png_read_as_linear_fails_and_is_named(tmp_path, scene_file):
    from phongref import load_scene

    p = save_png(render(load_scene(scene_file)), tmp_path / "c.png")
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(p), "--encoding", "linear", "--diagnose",
                                    "--json", str(tmp_path / "c.json")])
    assert out.exit_code == 1, out.output
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["encoding"] == "linear" and not data["passed"] and data["metrics"]["ssim"] < 0.99
    first = data["diagnosis"][0]
    assert first["causes"] == ["srgb_vs_linear"] and first["explains"]


def test08_bad_input_exits_2_with_one_line(tmp_path, scene_file):
    small = save_png(np.zeros((32, 64, 3)), tmp_path / "small.png")
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(small)])
    assert out.exit_code == 2 and "64×32" in out.output and "64×64" in out.output
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(small), "--threshold", "ssim"])
    assert out.exit_code == 2 and "METRIC=VALUE" in out.output
    with pytest.raises(SceneError, match="reference"):
        compare_image(make(), np.zeros((64, 64, 3)), reference="blender")
    assert parse_threshold("flip=0.05") == ("flip", 0.05)
    assert thresholds_with(["ssim=0.995"]) == {"ssim": 0.995, "iou": 0.99, "within_1lsb_interior": 0.99,
                                               "within_1lsb_silhouette": 0.8}


def test09_blank_candidate_never_passes():
    c = compare_image(make(), np.zeros((64, 64, 3)), thresholds={"ssim": 0.0})
    assert not c.passed and any("blank" in f for f in c.failures)


def test10_report_labels_the_candidate_and_shows_the_diagnosis(tmp_path, scene_file):
    from phongref import load_scene

    p = save_png(render(load_scene(scene_file))[::-1], tmp_path / "upside-down.png")
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(p), "--out", str(tmp_path / "rep")])
    assert out.exit_code == 1 and "flipped_vertically: explains" in out.output
    html = (tmp_path / "rep" / "index.html").read_text()
    assert "upside-down.png" in html and "flipped_vertically" in html
    results = json.loads((tmp_path / "rep" / "results.json").read_text())
    assert results["cases"][0]["label"] == "upside-down.png"
    assert results["cases"][0]["diagnosis"][0]["causes"] == ["flipped_vertically"]


# ---- the diagnosis: each mistake, made by phongref, is named first -----------------------------

@pytest.mark.parametrize("cause", sorted(MISTAKES))
def test11_every_mistake_fails_the_default_verdict_and_is_named_first(tmp_path, cause):
    """Each id injected (phongref.mistakes) fails the default thresholds, with no threshold added,
    and its own correction is the first entry, explaining the difference."""
    mistake = MISTAKES[cause]
    c = compare_image(mistake.scene, candidate(mistake, tmp_path / "c.png"), diagnose=True)
    assert not c.passed
    # every mistake shows inside the surface, but antialiasing, which changes only silhouettes (coverage)
    assert any(f.startswith("iou" if cause == "supersampled" else "within_1lsb_interior") for f in c.failures), c.failures
    assert c.diagnosis[0].causes == (cause,) and c.diagnosis[0].explains, c.diagnosis
    assert c.verdict.startswith(f"FAIL: differs by known conventions: {cause} (")


@pytest.mark.parametrize("cause", sorted(MISTAKES))
def test12_the_reproduce_command_runs_and_passes(tmp_path, cause):
    """The first entry's command — ``phongref compare SCENE IMAGE`` with the comparison's own flags and
    the entry's ``--set`` / ``--encoding`` tokens, in the CLI line, the JSON and the report — runs as
    given (argv tokens, no shell-splitting) and passes: those flags are exactly the candidate's
    conventions. Row order, channel order and inverted normals have no flags, hence no command."""
    import shlex

    mistake = MISTAKES[cause]
    path = candidate(mistake, tmp_path / "c.png")
    scene_file = _file(tmp_path, mistake.scene)
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(path), "--json", str(tmp_path / "c.json"),
                                    "--out", str(tmp_path / "rep")])
    assert out.exit_code == 1, out.output
    first = json.loads((tmp_path / "c.json").read_text())["diagnosis"][0]
    assert first["causes"] == [cause] and first["explains"]
    if cause in UNREPRODUCIBLE:  # not scene options: nothing to set, no command
        assert first["reproduce"] == [] and first["command"] == [] and first["command_line"] == ""
        return
    command, reproduce = first["command"], first["reproduce"]
    assert command[:4] == ["phongref", "compare", str(scene_file), str(path)] and command[4:] == reproduce
    assert shlex.split(first["command_line"]) == command
    assert f"to check everything else under these conventions: {first['command_line']}" in out.output
    assert first["command_line"] in html_text(tmp_path / "rep" / "index.html")
    again = CliRunner().invoke(main, command[1:])  # argv as given, after the program name
    # a pass under the candidate's conventions says so: it is not a pass of the scene as written
    assert again.exit_code == 0, again.output
    assert again.output.strip().splitlines()[-1] == "PASS under " + shlex.join(reproduce), again.output


def html_text(path) -> str:
    """A report page's text with its character references resolved."""
    import html

    return html.unescape(path.read_text())


def test13_pair_srgb_and_blinn_is_named_first(tmp_path):
    scene = make()
    path = untagged_png(tmp_path / "c.png", render(scene.with_render(specular="blinn")))
    c = compare_image(scene, path, thresholds=STRICT, diagnose=True)
    assert not c.passed
    assert set(c.diagnosis[0].causes) == {"srgb_vs_linear", "blinn_vs_phong"} and c.diagnosis[0].explains
    assert not any(d.explains for d in c.diagnosis if len(d.causes) == 1)


def test14_pair_flip_and_bgr(tmp_path):
    scene = make()
    path = save_png(render(scene)[::-1, :, ::-1], tmp_path / "c.png")
    c = compare_image(scene, path, thresholds=STRICT, diagnose=True)
    assert set(c.diagnosis[0].causes) == {"flipped_vertically", "bgr_order"} and c.diagnosis[0].explains


@pytest.mark.parametrize("store", ["srgb", "linear", "float"])
def test15_correct_candidate_has_nothing_to_explain(tmp_path, store):
    scene = make()
    img = render(scene)
    cand = img if store == "float" else save_png(img, tmp_path / "c.png", encoding=store)
    c = compare_image(scene, cand, thresholds=STRICT, diagnose=True)
    assert c.passed and c.diagnosis == ()


def test16_the_seeds_shaders_are_blinn_without_the_guard():
    """The seed's Gouraud vertex shader on a scene asking for Phong specular with the guard.

    Its constants (ca = 0.2, p = 16, cr for ambient and diffuse, cl for diffuse and specular)
    are written into the scene, so only the conventions it really changes remain.
    """
    cr, cl = (0.7, 0.35, 0.2), (0.9, 0.85, 0.8)
    scene = Scene(camera=Camera(width=64, height=64, fov_y=45.0),
                  render=RenderSettings(shading="gouraud", specular="phong", highlight_guard=True),
                  lights=(Light(kind="point", position=(0.0, 3.0, -2.0), ambient=(0.2,) * 3, diffuse=cl, specular=cl),),
                  objects=(SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                                       material=Material(ambient=cr, diffuse=cr, specular=(1.0,) * 3, shininess=16.0)),))
    seed = render(scene, backend="pyrender-seed")
    c = compare_image(scene, from_array(seed, bits=8), diagnose=True)
    assert not c.passed
    first = c.diagnosis[0]
    assert set(first.causes) == {"blinn_vs_phong", "missing_highlight_guard"} and first.explains, c.diagnosis
    assert not any(d.explains for d in c.diagnosis[1:] if len(d.causes) == 1)


def test17_every_row_of_the_table_is_complete():
    """The vocabulary is the conventions table: every row has its meaning, what states it, the settings
    it touches, and a mistake made on purpose; :data:`DIAGNOSES` and :data:`UNREPRODUCIBLE` are read
    from the rows, and the docs table lists exactly the rows (regenerated by scripts/diagnosis_pictures.py)."""
    import re
    from pathlib import Path

    from phongref.comparison import CONVENTIONS

    ids = [c.id for c in CONVENTIONS]
    assert len(ids) == len(set(ids)) >= 24 and list(DIAGNOSES) == ids
    for c in CONVENTIONS:
        assert c.meaning and c.states and c.touches, c.id
        assert (c.id in UNREPRODUCIBLE) == (not c.reproducible)
    assert set(UNREPRODUCIBLE) == {"flipped_vertically", "bgr_order", "inverted_normals"}
    helptext = CliRunner().invoke(main, ["compare", "--help"]).output
    assert all(c.id in helptext for c in CONVENTIONS) and "within_1lsb_silhouette=0.8" in helptext
    doc = (Path(__file__).resolve().parents[1] / "docs" / "checking-your-renderer.md").read_text()
    table = doc[doc.index("| id | the mistake |"):]
    assert re.findall(r"^\| `([a-z0-9_]+)` \|", table, flags=re.M) == ids


def test18_every_row_makes_its_mistake_on_purpose():
    """Each row's mistake changes something: the scene the mistaken renderer draws differs from the
    scene asked for, or (rows of the image) the image is stored another way and the scene is kept."""
    from phongref.comparison import CONVENTIONS
    from phongref.mistakes import tagged_png

    for row in CONVENTIONS:
        m = MISTAKES[row.id]
        if row.stores is not None:
            assert m.change is None and m.store is row.stores, row.id
        else:
            assert m.store is tagged_png and m.change(m.scene) != m.scene, row.id


def test19_integer_arrays_are_read_as_codes_not_clipped():
    from phongref.imageio import from_array

    eight = from_array(np.full((2, 2, 3), 128, np.uint8))
    sixteen = from_array(np.full((2, 2, 3), 32768, np.uint16))
    assert eight.bits == 8 and abs(float(eight.pixels[0, 0, 0]) - 128 / 255) < 1e-6
    assert sixteen.bits == 16 and abs(float(sixteen.pixels[0, 0, 0]) - 32768 / 65535) < 1e-6
    # other integer types say nothing of their scale (int32 codes 0-255 read as 16-bit codes were a
    # near-black image judged blank): refused, naming the dtype, as a bool array is
    for dtype in (np.int8, np.int16, np.int32, np.int64, np.uint32, np.uint64, np.bool_):
        with pytest.raises(SceneError, match=rf"dtype {np.dtype(dtype).name}.*uint8 / uint16 codes"):
            from_array(np.full((2, 2, 3), 1, dtype))
    # negative linear values are no light: read as 0, with one warning (values above 1 are HDR: none)
    from phongref import SceneWarning

    a = np.full((2, 2, 3), 0.5, np.float32)
    a[0, 0] = -0.25
    with pytest.warns(SceneWarning, match=r"<array>: 1 pixel holds negative values \(down to -0.25\); they are read as 0"):
        got = from_array(a)
    assert got.pixels[0, 0].max() == 0.0 and got.pixels[1, 1, 0] == np.float32(0.5)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from_array(np.full((2, 2, 3), 2.0, np.float32))  # HDR: no warning
        from_array(np.full((2, 2, 3), -1e-7, np.float32))  # a rounding of 0: no warning


def _seed_scene(shading):
    cr, cl = (0.7, 0.35, 0.2), (0.9, 0.85, 0.8)
    return Scene(camera=Camera(width=64, height=64, fov_y=45.0),
                 render=RenderSettings(shading=shading, specular="phong", highlight_guard=True),
                 lights=(Light(kind="point", position=(0.0, 3.0, -2.0), ambient=(0.2,) * 3, diffuse=cl, specular=cl),),
                 objects=(SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                                      material=Material(ambient=cr, diffuse=cr, specular=(1.0,) * 3, shininess=16.0)),))


def test20_the_seeds_phong_pixel_shader_is_three_causes():
    """The seed's Phong pixel shader (pyrender-seed) on a scene asking for Phong specular with the
    guard and a renormalized normal: Blinn, no guard, and the interpolated normal as it arrives —
    a triple, named exactly, which no single cause or pair explains."""
    scene = _seed_scene("phong")
    seed = render(scene, backend="pyrender-seed")
    c = compare_image(scene, from_array(seed, bits=8), diagnose=True)
    assert not c.passed
    first = c.diagnosis[0]
    assert set(first.causes) == {"blinn_vs_phong", "missing_highlight_guard", "not_renormalized"}, c.diagnosis
    assert first.explains and first.metrics["within_1lsb_interior"] >= 0.99
    assert not any(d.explains for d in c.diagnosis if len(d.causes) < 3), c.diagnosis
    assert set(zip(first.reproduce[::2], first.reproduce[1::2])) == {
        ("--set", "render.specular=blinn"), ("--set", "render.highlight_guard=false"), ("--set", "render.renormalize=false")}


def test21_another_fill_rule_passes_the_default_verdict():
    """A correct renderer whose fill rule differs at silhouettes — here every silhouette pixel on
    the left and top edges may move one pixel outwards, taking its neighbour's colour — passes: only
    the interior is held to one code, and the share of all pixels within one code does drop."""
    from phongref.metrics import silhouette_band

    scene = make(size=96)
    img = render(scene)
    covered = img.max(-1) > 0
    moved = img.copy()
    grow = ~covered & (np.roll(covered, -1, axis=1) | np.roll(covered, -1, axis=0))
    rows, cols = np.nonzero(grow)
    pick = (rows + cols) % 6 == 0  # one in six: a tie rule moves some edge pixels, not all
    src_c = np.where(np.roll(covered, -1, axis=1)[rows, cols], cols + 1, cols)
    src_r = np.where(src_c == cols, rows + 1, rows)
    moved[rows[pick], cols[pick]] = img[src_r[pick], src_c[pick]]
    changed = (moved != img).any(-1)
    assert changed.sum() >= 15 and (changed <= silhouette_band(covered)).all()
    c = compare_image(scene, save_png_bytes(moved))
    assert c.passed, c.failures
    assert c.metrics["within_1lsb"] < 1.0 and c.metrics["within_1lsb_interior"] == 1.0
    # the same image with one covered pixel in 150 off by two codes or more still passes; one in 50 does not
    for every, passes in ((150, True), (50, False)):
        off = moved.copy()
        inner = np.argwhere(covered)[::every]
        off[inner[:, 0], inner[:, 1]] = np.clip(off[inner[:, 0], inner[:, 1]] + 2.5 / 255, 0, 1)
        assert compare_image(scene, save_png_bytes(off, encoding="linear")).passed is passes


def save_png_bytes(img, encoding="srgb"):
    """An 8-bit image in ``encoding`` as the candidate would store it, in memory."""
    from phongref.imageio import encode, from_array

    return from_array(np.round(encode(np.clip(img, 0, 1), encoding) * 255).astype(np.uint8), encoding=encoding)


def test22_cli_verdict_names_the_conventions_and_how_to_reproduce_them(tmp_path):
    """A per-pixel 'Gouraud' on a fine sphere (SSIM 0.996: it passed the old ssim + iou default):
    the CLI diagnoses the failing image by itself, its last line is the verdict naming the
    convention, the flags that reproduce it are printed and in the JSON, and the report is red
    with the verdict beside its status, titled as a comparison of the image."""
    scene = make(shading="gouraud", mesh={"generator": "icosphere", "subdivisions": 3})
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(scene_toml(scene))
    path = save_png(render(scene.with_render(shading="phong")), tmp_path / "their-gouraud.png")
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(path), "--json", str(tmp_path / "c.json"),
                                    "--out", str(tmp_path / "rep")])
    assert out.exit_code == 1, out.output
    last = out.output.strip().splitlines()[-1]
    assert last.startswith("FAIL: differs by known conventions: phong_for_gouraud (within_1lsb_interior = "), last
    line = f"to check everything else under these conventions: phongref compare {scene_file} {path} --set render.shading=phong"
    assert line in out.output, out.output
    assert "within_1lsb_interior" in out.output.splitlines()[0]
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["metrics"]["ssim"] > 0.99 and data["metrics"]["iou"] > 0.99
    assert data["diagnosis"][0]["reproduce"] == ["--set", "render.shading=phong"] and data["verdict"] == last
    assert data["diagnosis"][0]["command"] == ["phongref", "compare", str(scene_file), str(path), "--set",
                                               "render.shading=phong"]
    assert data["thresholds"]["within_1lsb_interior"] == 0.99 and not data["passed"]
    html = (tmp_path / "rep" / "index.html").read_text()
    assert "<title>phongref comparison of their-gouraud.png" in html
    assert '<span class="verdict fail">FAIL: differs by known conventions: phong_for_gouraud' in html
    assert '<span class="fail">fail</span> <span class="verdict' not in html  # the verdict, not "fail FAIL" (issue 29)
    assert 'class="pass"' not in html.split('<div class="card"')[1].split("</h3>")[0]
    assert f"phongref compare {scene_file} {path} --set render.shading=phong" in html
    # --no-diagnose: the plain failures; --threshold loosens the verdict
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(path), "--no-diagnose"])
    assert out.output.strip().splitlines()[-1].startswith("FAIL: within_1lsb_interior = ")
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(path), "--threshold", "within_1lsb_interior=0.3"])
    assert out.exit_code == 0 and out.output.strip().endswith("PASS"), out.output


def test23_three_causes_at_once(tmp_path):
    """A renderer differing in its encoding (untagged linear values), its Gouraud (per pixel) and its
    viewer (at infinity, OpenGL's fixed-function default): one run names all three, and their
    flags reproduce it."""
    import shlex

    scene = make(shading="gouraud")
    path = untagged_png(tmp_path / "c.png", render(scene.with_render(shading="phong", viewer="infinite")))
    c = compare_image(scene, path, diagnose=True)
    first = c.diagnosis[0]
    assert set(first.causes) == {"srgb_vs_linear", "phong_for_gouraud", "infinite_viewer"} and first.explains, c.diagnosis
    assert not any(d.explains for d in c.diagnosis if len(d.causes) < 3), c.diagnosis
    assert set(zip(first.reproduce[::2], first.reproduce[1::2])) == {
        ("--encoding", "linear"), ("--set", "render.shading=phong"), ("--set", "render.viewer=infinite")}
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(scene_toml(scene))
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(path), *first.reproduce])
    assert out.exit_code == 0, out.output


def test24_a_correction_of_the_image_pairs_with_every_convention(tmp_path):
    """Rows flipped and back faces lit two-sided: each correction alone makes the difference
    worse, together they explain it (every image correction is paired with every cause)."""
    scene = MISTAKES["two_sided_lighting"].scene
    path = save_png(render(scene.with_render(two_sided=True))[::-1], tmp_path / "c.png")
    c = compare_image(scene, path, diagnose=True)
    assert set(c.diagnosis[0].causes) == {"flipped_vertically", "two_sided_lighting"} and c.diagnosis[0].explains
    scene_file = _file(tmp_path, scene)
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(path)])
    assert "flipped_vertically: no scene option reproduces it (correct it where your renderer writes the image)" in out.output
    from phongref.comparison import BY_ID, UNREPRODUCIBLE

    assert {i: BY_ID[i].correct_where for i in UNREPRODUCIBLE} == {
        "flipped_vertically": "where your renderer writes the image", "bgr_order": "where your renderer writes the image",
        "inverted_normals": "in the renderer or the mesh"}
    assert (f"to check everything else under these conventions: phongref compare {scene_file} {path} "
            "--set render.two_sided=true") in out.output


def _file(tmp_path, scene):
    p = tmp_path / "scene.toml"
    p.write_text(scene_toml(scene))
    return p


def test25_a_background_one_code_off_is_background():
    """Coverage is a difference from the background of more than one code: a renderer whose clear
    colour is one code off (or dithered by one code) covers the same pixels."""
    from phongref.imageio import encode

    scene = make()
    img = render(scene)
    codes = np.round(encode(np.clip(img, 0, 1), "srgb") * 255).astype(np.uint8)
    rng = np.random.default_rng(5)
    bg = img.max(-1) == 0
    codes[bg] = rng.integers(0, 2, size=(int(bg.sum()), 3), dtype=np.uint8)  # 0 or 1: dithered
    c = compare_image(scene, from_array(codes, encoding="srgb"))
    assert c.metrics["iou"] == 1.0 and c.metrics["within_1lsb"] == 1.0, c.metrics


def test26_threshold_and_encoding_input(tmp_path):
    for bad in ("ssim=2", "iou=-0.1", "psnr=-3"):
        with pytest.raises(SceneError, match="threshold"):
            parse_threshold(bad)
    scene = make()
    scene_file = _file(tmp_path, scene)
    path = save_png(render(scene), tmp_path / "c.png")
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(path), "--threshold", "ssim=2"])
    assert out.exit_code == 2 and out.output.count("\n") == 1, out.output
    # an sRGB file read with another curve: both readings are tried, the sRGB one named
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(path), "--encoding", "GAMMA 2.2",
                                    "--json", str(tmp_path / "c.json")])
    data = json.loads((tmp_path / "c.json").read_text())
    assert out.exit_code == 1 and data["encoding"] == "gamma 2.2" and data["conventions"] == ["--encoding", "gamma 2.2"]
    first = data["diagnosis"][0]
    assert first["causes"] == ["srgb_vs_linear"] and first["detail"] == "decoded as srgb" and first["explains"]
    assert first["reproduce"] == ["--encoding", "srgb"]
    # the command replaces the comparison's own --encoding with the entry's
    assert first["command"] == ["phongref", "compare", str(scene_file), str(path), "--encoding", "srgb"]
    # a passing image asked to be diagnosed: nothing to explain
    out = CliRunner().invoke(main, ["compare", str(scene_file), str(path), "--diagnose"])
    assert out.exit_code == 0 and "nothing to explain" in out.output and out.output.strip().endswith("PASS")


def test27_an_antialiased_image_is_named_with_its_samples(tmp_path):
    """A correct renderer that antialiases (SSAA 4): its interior agrees, its silhouettes do not;
    the diagnosis names it with the sample count that reproduces it."""
    scene = make(size=96)
    path = save_png(render(scene.with_render(ssaa=4)), tmp_path / "c.png")
    c = compare_image(scene, path, diagnose=True)
    assert c.metrics["within_1lsb_interior"] >= 0.99 and not c.passed
    first = c.diagnosis[0]
    assert first.causes == ("supersampled",) and first.detail == "ssaa 4" and first.explains
    assert first.reproduce == ("--set", "render.ssaa=4")


def test28_against_an_8_bit_reference_one_code_allows_for_its_step(tmp_path):
    """OpenGL's framebuffer is 8-bit linear: near black one of its steps spans several sRGB codes,
    so phongref's exact image, stored as sRGB, is held to one code of every value the
    reference's step allows — it passes against pyrender (it fell to 89 % of the interior on this
    scene before), while a wrong shading mode still fails against it."""
    from phongref import load_scene
    from phongref.backends import BACKENDS
    from phongref.validate import DEFAULT_SUITE

    assert BACKENDS["pyrender"].framebuffer_bits == 8 and BACKENDS["raster"].framebuffer_bits is None
    scene = load_scene(DEFAULT_SUITE.parent / "scenes" / "two_lights.toml").with_render(shading="gouraud")
    exact = save_png(render(scene), tmp_path / "exact.png")
    c = compare_image(scene, exact, reference="pyrender")
    assert c.passed and c.metrics["within_1lsb_interior"] >= 0.99, c.failures
    wrong = save_png(render(scene.with_render(shading="phong")), tmp_path / "wrong.png")
    c = compare_image(scene, wrong, reference="pyrender", diagnose=True)
    assert not c.passed and c.diagnosis[0].causes == ("phong_for_gouraud",) and c.diagnosis[0].explains, c.diagnosis


def _torus16(width=160, height=128):
    """The suite's torus-16 (rows 16, cols 48), Phong shading."""
    from phongref import load_scene
    from phongref.validate import DEFAULT_SUITE

    s = load_scene(DEFAULT_SUITE.parent / "scenes" / "torus.toml")
    o = s.objects[0]
    s = replace(s, objects=(replace(o, mesh={**o.mesh, "rows": 16, "cols": 48}),)).with_render(shading="phong")
    return replace(s, camera=replace(s.camera, width=width, height=height))


def test29_a_pair_whose_halves_each_make_it_worse_is_named(tmp_path):
    """torus-16 in Phong drawn with Blinn's n·h and no renormalization: each fix alone makes the squared
    difference larger, so a greedy pair search never tried the pair ("no known mistake explains" was
    false). Every pair of independent ids is tried: the pair is named first, explains, and its
    command passes."""
    from phongref.comparison import BY_ID, search

    scene = _torus16()
    path = save_png(render(scene.with_render(specular="blinn", renormalize=False)), tmp_path / "c.png")
    c = compare_image(scene, path)
    assert not c.passed
    entries, tried = search(scene, c.candidate, c.maps["reference"], tolerance=c.tolerance, failures=c.failures)
    assert set(entries[0].causes) == {"blinn_vs_phong", "not_renormalized"} and entries[0].explains, entries
    assert not any(d.causes in (("blinn_vs_phong",), ("not_renormalized",)) for d in entries)  # each alone: worse
    # what was tried: every single that applies, every pair of them touching no common setting
    ids = tried.singles
    independent = sum(1 for i, a in enumerate(ids) for b in ids[i + 1:] if not BY_ID[a].touches & BY_ID[b].touches)
    assert tried.pairs == independent and tried.pairs + tried.dependent == len(ids) * (len(ids) - 1) // 2
    assert {"blinn_vs_phong", "not_renormalized"} <= set(ids) and len(tried.triples) > 0
    # through the CLI, on the suite's own file with --set: the command keeps them and adds the pair's
    from phongref.validate import DEFAULT_SUITE

    sets = ["objects.0.mesh.rows=16", "objects.0.mesh.cols=48", "render.shading=phong"]
    torus = DEFAULT_SUITE.parent / "scenes" / "torus.toml"
    out = CliRunner().invoke(main, ["compare", str(torus), str(path), "--json", str(tmp_path / "c.json"),
                                    *[t for x in sets for t in ("--set", x)]])
    first = json.loads((tmp_path / "c.json").read_text())["diagnosis"][0]
    assert out.exit_code == 1 and set(first["causes"]) == {"blinn_vs_phong", "not_renormalized"}, out.output
    assert first["command"][4:10] == [t for x in sets for t in ("--set", x)]
    again = CliRunner().invoke(main, first["command"][1:])
    assert again.exit_code == 0 and again.output.strip().splitlines()[-1].startswith("PASS under --set"), again.output


def test30_nothing_known_explains_it_says_what_was_tried(tmp_path):
    """An image no convention explains (another object: a torus where the scene has a sphere): the CLI
    says so with what it tried — the profiles, the single ids, all pairs, which triples — and the JSON
    records it."""
    scene = make()
    other = make(mesh={"generator": "torus", "rows": 8, "cols": 16})
    path = save_png(render(other), tmp_path / "c.png")
    out = CliRunner().invoke(main, ["compare", str(_file(tmp_path, scene)), str(path), "--json", str(tmp_path / "c.json")])
    assert out.exit_code == 1
    data = json.loads((tmp_path / "c.json").read_text())
    assert not any(d["explains"] for d in data["diagnosis"])
    tried = data["tried"]
    assert len(tried["singles"]) >= 10 and tried["pairs"] >= 40 and tried["triples"]
    line = next(x for x in out.output.splitlines() if "no known convention explains it" in x)
    assert f"tried the profiles {', '.join(tried['profiles'])}, {len(tried['singles'])} single ids (" in line
    assert tried["profiles"] and f"all {tried['pairs']} pairs of independent ids" in line
    assert " + ".join(tried["triples"][0]) in line
    # the line names a few triples and counts the rest (the JSON lists them all): it stays readable
    from phongref.cli import TRIPLES_SHOWN

    assert len(tried["triples"]) > TRIPLES_SHOWN
    assert f"; {len(tried['triples']) - TRIPLES_SHOWN} more) (--json lists every triple)" in line
    assert " + ".join(tried["triples"][-1]) not in line
    assert len(line) < 1500, len(line)


def test31_the_diagnosis_judges_the_pixels_the_verdict_judges(tmp_path):
    """A per-pixel "Gouraud" on a fine sphere whose renderer also has another tie rule (one in eight
    left and top silhouette pixels grown outwards, as in test21) fails on the interior only; its 20
    silhouette pixels carry over three quarters of the squared difference over the whole frame, so a
    cause ranked over every pixel could remove at most a quarter of it: the diagnosis was empty.
    Ranked on the pixels the verdict judges (the interior here), phong_for_gouraud is named first and
    explains."""
    from phongref.metrics import interior

    scene = make(size=96, shading="gouraud", mesh={"generator": "icosphere", "subdivisions": 4})
    img = render(scene.with_render(shading="phong"))
    ref = render(scene)
    covered = ref.max(-1) > 0
    grow = ~covered & (np.roll(covered, -1, axis=1) | np.roll(covered, -1, axis=0))
    rows, cols = np.nonzero(grow)
    src_c = np.where(np.roll(covered, -1, axis=1)[rows, cols], cols + 1, cols)
    src_r = np.where(src_c == cols, rows + 1, rows)
    pick = (rows + cols) % 8 == 0
    img[rows[pick], cols[pick]] = img[src_r[pick], src_c[pick]]
    whole = ((np.clip(img, 0, 1) - ref) ** 2).sum(-1)
    assert pick.sum() <= 25 and whole[~interior(covered, covered)].sum() > 0.75 * whole.sum()
    c = compare_image(scene, save_png_bytes(img), diagnose=True)
    assert [f.split(" ")[0] for f in c.failures] == ["within_1lsb_interior"], c.failures
    assert c.diagnosis and c.diagnosis[0].causes == ("phong_for_gouraud",) and c.diagnosis[0].explains, c.diagnosis


@pytest.mark.parametrize("k, common", [((0.5, 0.3, 0.1), False), ((1.0, 0.09, 0.032), True)])
def test32_attenuation_is_named_with_its_coefficients(tmp_path, k, common):
    """A point light attenuated by 1/(kc + kl·d + kq·d²): a common (kc, kl, kq) is named as it is; any
    other is estimated (three renders: the ambient alone, the light unattenuated and by 1/d give each
    pixel's term and distance, and 1/s is fitted), and the estimate's command passes."""
    scene = make()
    lit = replace(scene, lights=tuple(replace(L, attenuation=k) for L in scene.lights))
    path = save_png(render(lit), tmp_path / "c.png")
    c = compare_image(scene, path, diagnose=True, scene_file=_file(tmp_path, scene))
    first = c.diagnosis[0]
    assert first.causes == ("attenuation",) and first.explains, c.diagnosis
    label = "kc, kl, kq = " if common else "estimated kc, kl, kq = "
    assert first.detail.startswith(label), first.detail
    got = tuple(float(x) for x in first.detail[len(label):].split(", "))
    np.testing.assert_allclose(got, k, rtol=0.15, atol=0.01)
    again = CliRunner().invoke(main, list(first.command[1:]))
    assert again.exit_code == 0, again.output


def test33_opengl_attenuation_of_the_ambient_too_is_named_as_the_pair(tmp_path):
    """OpenGL's fixed function attenuates the light's ambient term with its diffuse and specular. On a
    scene with no attenuation at all, attenuated_ambient cannot show alone; it is tried after each
    attenuation id, and the image is named as the pair, whose command passes."""
    scene = make()
    lit = replace(scene, lights=tuple(replace(L, attenuation=(1.0, 0.22, 0.2), attenuate_ambient=True)
                                      for L in scene.lights))
    path = save_png(render(lit), tmp_path / "c.png")
    c = compare_image(scene, path, diagnose=True, scene_file=_file(tmp_path, scene))
    first = c.diagnosis[0]
    assert set(first.causes) == {"attenuation", "attenuated_ambient"} and first.explains, c.diagnosis
    assert first.detail == "kc, kl, kq = 1, 0.22, 0.2"
    assert not any(d.explains for d in c.diagnosis if len(d.causes) == 1)
    assert CliRunner().invoke(main, list(first.command[1:])).exit_code == 0


def test34_every_variant_is_a_scene_the_model_takes_gl_flat_included(tmp_path):
    """A scene lit as GL_FLAT (render.flat_normal = "vertex", flat_at = "last") is diagnosed, not an
    error: every row's variants are scenes the model takes (flat_per_fragment lights per fragment
    with the face normal: it needed a provoking vertex otherwise, and the diagnosis raised), and a
    flipped image of it is named as flipped."""
    from phongref.comparison import BY_ID, CONVENTIONS
    from phongref.comparison.conventions import facts

    scene = demo_scene(shading="flat", flat_at="last", flat_normal="vertex")
    f = facts(scene)
    for row in CONVENTIONS:
        for v in row.tries(f):
            if v.scene is not None:
                v.scene(scene)  # a SceneError here is the diagnosis failing on this scene
    fragment = next(v for v in BY_ID["flat_per_fragment"].tries(f))
    assert fragment.reproduce == ("--set", "render.flat_at=fragment", "--set", "render.flat_normal=face")
    path = save_png(render(scene)[::-1], tmp_path / "c.png")
    c = compare_image(scene, path, diagnose=True)
    assert c.verdict.startswith("FAIL: differs by known conventions: flipped_vertically"), c.verdict


def test35_an_explaining_cause_ranks_before_its_pairs(tmp_path):
    """Parsimony: the pack's flat cube drawn by an independent renderer (the suite's numpy one) and
    stored upside down, as floats, is ``flipped_vertically``, first, although the pairs holding it
    (with smooth_for_flat or flat_vertex_normal, alike on flat faces) leave a hair less of the float
    rounding (they were ranked first before); and the search without a renderer (image_only) names
    the same first, trying nothing but the image's own conventions."""
    import pack_renderer

    from phongref.comparison.search import diagnose_image
    from phongref.export import export_suite
    from phongref.loader import load_scene

    folder = export_suite(tmp_path / "pack", only="cube").parent / "cube" / "flat"
    path = save_npy(pack_renderer.render(folder)[::-1].astype(np.float32), tmp_path / "flat.npy")
    scene, ref = load_scene(folder / "scene.toml"), np.load(folder / "reference.npy")
    full = diagnose_image(scene, read_image(path), ref)
    assert full[0].causes == ("flipped_vertically",) and full[0].explains, full
    assert any(len(d.causes) > 1 and d.explains for d in full[1:]), full  # the pairs that once ranked first
    light = diagnose_image(scene, read_image(path), ref, image_only=True)
    assert light[0].causes == ("flipped_vertically",) and light[0].explains, light
    assert all(set(d.causes) <= {"flipped_vertically", "bgr_order", "srgb_vs_linear", "gamma_2_2"} for d in light), light


def test36_a_16_bit_png_is_judged_as_the_8_bit_file_it_rounds_to(tmp_path):
    """A 16-bit PNG is judged as the 8-bit file it rounds to (float data is judged to 1/255, 8-bit
    files to one code): an 8-bit rendering widened to 16 bits (v · 257), as it is, one code off
    either way and two codes off, scores exactly what its 8-bit file scores (pass, pass, fail), and
    so does a dim strip two codes above the background (coverage); a true 16-bit image one 8-bit
    code off either way passes, three codes off fails."""
    scene = make()
    img = render(scene)
    codes8 = np.round(encode(np.clip(img, 0, 1), "srgb") * 255).astype(np.int64)
    covered = img.max(-1) > 0
    dim = codes8.copy()
    dim[:4, :20] = 2  # a dim strip the reference does not have
    assert covered.mean() > 0.2
    for delta, codes, passes in ((0, codes8, True), (1, codes8, True), (-1, codes8, True), (2, codes8, False),
                                 (0, dim, False)):
        shifted = codes.copy()
        shifted[covered] = np.clip(shifted[covered] + delta, 0, 255)
        eight = compare_image(scene, from_array(shifted.astype(np.uint8), encoding="srgb"))
        wide = from_array((shifted * 257).astype(np.uint16), encoding="srgb")
        sixteen = compare_image(scene, wide)
        assert wide.bits == 16 and eight.passed == sixteen.passed == passes, (delta, eight.metrics, sixteen.metrics)
        for k in ("within_1lsb", "within_1lsb_interior", "within_1lsb_silhouette", "iou", "coverage_test"):
            assert sixteen.metrics[k] == eight.metrics[k], (delta, k)
    exact16 = np.round(encode(np.clip(img, 0, 1), "srgb") * 65535).astype(np.int64)
    for off, passes in ((0, True), (257, True), (-257, True), (3 * 257, False)):  # 0, ±1 and 3 8-bit codes
        true16 = exact16.copy()
        true16[covered] = np.clip(true16[covered] + off, 0, 65535)
        assert compare_image(scene, from_array(true16.astype(np.uint16), encoding="srgb")).passed == passes, off


def test37_profiles_with_a_shading_row_are_named_once_and_never_for_one_convention():
    """Where a profile does not explain an image alone it is tried with the rows that change only the
    shading mode, to a mode its renderer draws: each (profile, row) is named once (its best variant), not
    at all where the row explains alone (a renderer is not blamed for one convention), and the scenes
    tried warn nothing (a Phong scene with renormalize = false moved to Gouraud would)."""
    import warnings

    from phongref.profiles import apply_profile

    base = _seed_scene("phong")
    plain = base.with_render(renormalize=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = compare_image(plain, render(plain.with_render(specular="blinn")), diagnose=True)
    assert c.diagnosis[0].causes == ("blinn_vs_phong",) and c.diagnosis[0].explains
    # an image that is the scene under Gouraud: the row explains alone, so no renderer is named for it
    c = compare_image(base, render(base.with_render(shading="gouraud")), diagnose=True)
    assert c.diagnosis[0].causes == ("gouraud_for_phong",)
    assert not [d for d in c.diagnosis if d.profile and len(d.causes) > 1]
    # a flat scene drawn by three.js's conventions with Phong: one entry for (three, smooth_for_flat)
    flat = base.with_render(shading="flat")
    c = compare_image(flat, render(apply_profile(base, "three")), diagnose=True)
    pairs = [(d.profile, d.causes[1:]) for d in c.diagnosis if d.profile]
    assert len(pairs) == len(set(pairs)), pairs
    first = c.diagnosis[0]
    assert first.causes == ("profile three", "smooth_for_flat") and first.explains, [d.causes for d in c.diagnosis[:4]]
    assert first.reproduce == ("--profile", "three", "--set", "render.shading=phong")
