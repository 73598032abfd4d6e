"""An empty frame is an ordinary case (issue 21): frames with no covered sample, and what reads them.

Every stage of the rasterizer handles an empty set — no primitive after culling, primitives that
cover no sample centre — in single and double precision, every depth mode,
SSAA 1–4, both frame origins: the image is the background, exactly. What consumes an image
answers clearly too: ``inspect`` on a pixel with nothing (no triangle, the background's value),
``profile`` (all background, triangle −1), ``compare`` (a blank pair fails, saying so — it never
passes because both sides are blank), ``trade`` (one SceneError: nothing in view to measure),
``validate`` and its HTML report (the blank case fails, named).
"""

from __future__ import annotations

import csv
import itertools
import warnings
import json

import numpy as np
import pytest
from click.testing import CliRunner

import phongref
from phongref import Camera, SceneError, SceneObject, SceneWarning
from phongref.cli import main
from phongref.inspection import inspect_image, triangle_ids
from phongref.profile import row_profile, write_profile
from phongref.raster.pipeline import RasterRenderer, coverage_counts

from conftest import make_scene, triangle_mesh

BG = (0.25, 0.5, 0.75)

#: Triangles that leave a 64×64 frame empty, each for another reason. Both cameras show the plane
#: z = 0 at one world unit per pixel (orthographic; perspective from 32 units with a 90° field).
EMPTY = {
    # issue 21's repro: reaches the depth pass, covers no pixel centre
    "sliver": [(15.6875, 64 - 15.0, 0.0), (23.0625, 64 - 23.25, 0.0), (48.125, 64 - 51.5625, 0.0)],
    # inside one pixel, nearer its corner than any sample of SSAA 1-4 (offsets 1/8 and more)
    "sub_pixel": [(10.01, 54.01, 0.0), (10.05, 54.01, 0.0), (10.01, 54.05, 0.0)],
    "zero_area": [(10.0, 10.0, 0.0), (20.0, 20.0, 0.0), (30.0, 30.0, 0.0)],
    "outside": [(100.0, 10.0, 0.0), (120.0, 10.0, 0.0), (110.0, 30.0, 0.0)],  # right of the frustum
    "behind": [(10.0, 10.0, 40.0), (40.0, 10.0, 40.0), (10.0, 40.0, 40.0)],  # behind the eye (z = 32)
    "beyond_far": [(10.0, 10.0, -500.0), (40.0, 10.0, -500.0), (10.0, 40.0, -500.0)],
    "back_facing": [(10.0, 10.0, 0.0), (10.0, 40.0, 0.0), (40.0, 10.0, 0.0)],  # clockwise: culled
}


def _camera(projection: str) -> Camera:
    return Camera(projection=projection, eye=(32.0, 32.0, 32.0), target=(32.0, 32.0, 0.0), ortho_height=64.0,
                  fov_y=90.0, width=64, height=64, near=1.0, far=100.0)


def _scene(P, projection="orthographic", **render):
    obj = SceneObject(mesh=triangle_mesh(P), normals="face")
    render = {"cull": "back", "background": BG, **render}
    return make_scene(objects=(obj,), camera=_camera(projection), **render)


def _background(shape):
    return np.broadcast_to(np.float32(BG), shape)


@pytest.mark.parametrize("precision", ["single", "double"])
@pytest.mark.parametrize("kind", sorted(EMPTY))
def test01_an_empty_frame_is_the_background_exactly(kind, precision):
    """Every depth mode, SSAA 1–4, both origins, both projections, every shading mode: background."""
    backend = phongref.BACKENDS["raster"]
    device = backend.device(None)
    combos = itertools.product(["orthographic", "perspective"], ["standard", "reversed", "linear"], [1, 2, 3, 4])
    for i, (projection, depth, ssaa) in enumerate(combos):
        origin = ("camera", "world")[i % 2]
        shading = ("flat", "gouraud", "phong")[i % 3]
        scene = _scene(EMPTY[kind], projection, precision=precision, depth=depth, ssaa=ssaa, origin=origin,
                       shading=shading)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", r"objects\[0\]: 1 of 1 faces .* has zero area", SceneWarning)  # test02 asserts it
            with RasterRenderer(scene, device=device, backend=backend) as r:
                img = r.render()
                info = r.info
        assert img.shape == (64, 64, 3) and img.dtype == np.float32
        assert np.array_equal(img, _background(img.shape)), (projection, depth, ssaa, origin, shading)
        assert info["covered"] == 0
        assert info["fragments"] == 0 or info["primitives"] > 0


def test02_the_sliver_reaches_the_depth_pass():
    """The regression's path: one primitive set up, fragments tested, none covered (and the others
    stop earlier: culled, outside, behind, zero area — no primitive)."""
    with phongref.prepare(_scene(EMPTY["sliver"], cull="none")) as r:
        r.render()
        assert r.info["primitives"] == 1 and r.info["fragments"] > 0 and r.info["covered"] == 0
    for kind in ("zero_area", "outside", "behind", "back_facing"):
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            with phongref.prepare(_scene(EMPTY[kind])) as r:
                r.render()
                assert r.info["primitives"] == 0 and r.info["fragments"] == 0, kind
        said = [str(w.message) for w in seen if issubclass(w.category, phongref.SceneWarning)]
        assert said == (["objects[0]: 1 of 1 faces of the mesh 'tri' has zero area (collinear or repeated corners): "
                         "it draws nothing"] if kind == "zero_area" else []), (kind, said)


@pytest.mark.parametrize("precision", ["single", "double"])
def test03_coverage_counts_of_nothing_are_zero(precision):
    front, back = coverage_counts(_scene(EMPTY["sliver"], precision=precision))
    assert front.shape == back.shape == (64, 64) and front.sum() == back.sum() == 0
    front, back = coverage_counts(_scene(EMPTY["behind"], precision=precision))
    assert front.sum() == back.sum() == 0


def test04_a_scene_with_an_empty_object_beside_a_visible_one():
    """An object that covers nothing does not disturb one that does (the frame is not all empty)."""
    from phongref.meshes import Mesh

    visible = [(10.0, 10.0, 0.0), (40.0, 10.0, 0.0), (10.0, 40.0, 0.0)]
    P = np.array(EMPTY["sliver"] + visible)
    mesh = Mesh(P, np.array([[0, 1, 2], [3, 4, 5]]), None, None, "two")
    scene = make_scene(objects=(SceneObject(mesh=mesh, normals="face"),), camera=_camera("orthographic"),
                       cull="none", background=BG)
    alone = make_scene(objects=(SceneObject(mesh=triangle_mesh(visible), normals="face"),),
                       camera=_camera("orthographic"), cull="none", background=BG)
    image = phongref.render(alone)
    assert (image != np.float32(BG)).any(-1).sum() > 100  # the visible triangle shows
    assert np.array_equal(phongref.render(scene), image)


# ---- what reads an image ---------------------------------------------------------------------------

BLANK_TOML = """\
[camera]
projection = "orthographic"
eye = [0.0, 0.0, 3.0]
ortho_height = 3.0
width = 24
height = 16

[render]
shading = "gouraud"
background = [0.25, 0.5, 0.75]

[[lights]]
kind = "point"
position = [0.9, 0.9, 0.4]

[[objects]]
mesh = { generator = "plane", size = 2.0 }
normals = "analytic"
transform = { translate = [50.0, 0.0, 0.0] }
"""


@pytest.fixture
def blank(tmp_path):
    """A scene file whose only object is far outside the view."""
    path = tmp_path / "blank.toml"
    path.write_text(BLANK_TOML)
    return path


def test05_inspect_a_pixel_with_nothing(blank):
    """No triangle: the answer says so (None for every term) and gives the background as the pixel's value."""
    scene = phongref.load_scene(blank)
    for shading in ("flat", "gouraud", "phong"):
        out = phongref.inspect(scene.with_render(shading=shading), 3, 4)
        assert out["pixel"] == (3, 4) and out["triangle"] is None and out["colour"] is None
        assert out["barycentrics"] is None and out["normal"] is None and out["position"] is None
        assert out["pixel_value"] == BG and out["shading"] == shading
    # a background pixel of a scene that does cover others: the same answer
    seen = phongref.scene_from_dict(_as_dict(BLANK_TOML, translate=[0.0, 0.0, 0.0]))
    assert phongref.inspect(seen, 12, 8)["triangle"] is not None
    corner = phongref.inspect(seen, 0, 0)
    assert corner["triangle"] is None and corner["pixel_value"] == BG
    data = inspect_image(scene)
    assert data["pixel"].size == 0 and data["columns"] == {} and (data["width"], data["height"]) == (24, 16)
    ids = triangle_ids(scene)
    assert ids.shape == (16, 24) and (ids == -1).all()


def _as_dict(text: str, *, translate):
    import tomllib

    data = tomllib.loads(text)
    data["objects"][0]["transform"]["translate"] = translate
    return data


def test06_inspect_cli_on_a_pixel_with_nothing(blank):
    runner = CliRunner()
    res = runner.invoke(main, ["inspect", str(blank), "3", "4"])
    assert res.exit_code == 0, res.output
    lines = {k.strip(): v for k, v in (line.split(":", 1) for line in res.output.splitlines() if ":" in line)}
    assert lines["triangle"].strip() == "—" and lines["pixel value"].strip() == "(0.25, 0.5, 0.75)"
    res = runner.invoke(main, ["inspect", str(blank), "3", "4", "--json"])
    assert res.exit_code == 0
    data = json.loads(res.output)
    assert data["triangle"] is None and data["pixel_value"] == list(BG)
    res = runner.invoke(main, ["inspect", str(blank), "24", "0"])  # outside the image: bad input, not a crash
    assert res.exit_code == 2 and "x = 24" in res.output


def test07_profile_of_a_blank_row(blank, tmp_path):
    scene = phongref.load_scene(blank)
    prof = row_profile(scene, 5, reference="raster")
    assert (prof["triangle"] == -1).all() and len(prof["x"]) == 24
    for curve in (*prof["modes"].values(), prof["reference"]):
        assert np.allclose(curve, np.mean(BG))
    written = write_profile(prof, tmp_path / "p.png", csv_path=tmp_path / "p.csv")
    assert written["png"].stat().st_size > 0
    rows = list(csv.reader(written["csv"].read_text().splitlines()))
    assert rows[0] == ["x", "triangle", "flat", "gouraud", "phong", "reference"] and len(rows) == 25
    assert all(r[1] == "-1" for r in rows[1:])
    for extra in (["--no-reference"], ["--reference", "raster"]):
        res = CliRunner().invoke(main, ["profile", str(blank), "-o", str(tmp_path / "c.png"),
                                        "--csv", str(tmp_path / "c.csv"), *extra])
        assert res.exit_code == 0, res.output
        assert (tmp_path / "c.png").stat().st_size > 0


def test08_compare_never_passes_a_blank_pair(blank, tmp_path):
    """Both sides blank: every per-pixel metric is perfect, and the comparison still fails, saying why."""
    scene = phongref.load_scene(blank)
    img = phongref.render(scene)
    assert np.array_equal(img, _background(img.shape))
    c = phongref.compare_image(scene, img)
    assert not c.passed and c.metrics["iou"] == 0.0 and c.metrics["max_abs"] == 0.0
    assert any(f.startswith("blank") for f in c.failures), c.failures
    assert not phongref.compare_image(scene, img, thresholds={"max_abs": 0.1}).passed  # whatever the thresholds
    # a candidate that does show something against the blank reference: a failure too, not a crash
    other = img.copy()
    other[4:8, 4:8] = 1.0
    c = phongref.compare_image(scene, other, diagnose=True)
    assert not c.passed and c.metrics["iou"] == 0.0
    np.save(tmp_path / "blank.npy", img)
    res = CliRunner().invoke(main, ["compare", str(blank), str(tmp_path / "blank.npy"), "--out", str(tmp_path / "r"),
                                    "--json", str(tmp_path / "c.json")])
    assert res.exit_code == 1, res.output
    assert "FAIL: blank" in res.output
    assert (tmp_path / "r" / "index.html").is_file()
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["passed"] is False and data["metrics"]["iou"] == 0.0


def test09_trade_on_nothing_is_one_clear_error(blank, tmp_path):
    scene = phongref.load_scene(blank)
    with pytest.raises(SceneError, match="covers no pixel") as err:
        phongref.trade(scene, reference="best", shadings=("flat",), ssaa=(1,), precisions=("single",), levels=1,
                       runs=1)
    assert err.value.field == "camera"
    res = CliRunner().invoke(main, ["trade", str(blank), "--shadings", "flat", "--ssaa", "1", "--precisions", "single",
                                    "--levels", "1", "--runs", "1", "--out", str(tmp_path / "t")])
    assert res.exit_code == 2 and "covers no pixel" in res.output
    assert len([line for line in res.output.splitlines() if line.startswith("phongref: error")]) == 1


def test10_validate_and_its_report_on_a_blank_case(blank, tmp_path):
    suite = tmp_path / "suite.toml"
    suite.write_text('[defaults]\nshadings = ["flat", "phong"]\nreferences = ["raster"]\n'
                     'threshold = { within_1lsb = 0.999 }\nreason = "a blank scene"\n\n'
                     '[[cases]]\nname = "blank"\nscene = "blank.toml"\n')
    out = tmp_path / "report"
    res = CliRunner().invoke(main, ["validate", str(suite), "--no-stress", "--out", str(out),
                                    "--json", str(tmp_path / "v.json")])
    assert res.exit_code == 1, res.output
    assert "FAIL blank/flat/raster: blank" in res.output and "0 pass, 2 fail, 0 error" in res.output
    html = (out / "index.html").read_text()
    assert "blank/flat/raster" in html
    results = json.loads((tmp_path / "v.json").read_text())
    cases = results["cases"] if isinstance(results, dict) and "cases" in results else results
    assert len(cases) == 2 and not any(c["passed"] for c in cases)


def test11_render_cli_says_nothing_is_in_view(blank, tmp_path):
    res = CliRunner().invoke(main, ["render", str(blank), "-o", str(tmp_path / "b.png")])
    assert res.exit_code == 0 and "nothing of the scene is in view" in res.output
    from PIL import Image

    img = np.asarray(Image.open(tmp_path / "b.png"))
    assert img.shape == (16, 24, 3) and (img == img[0, 0]).all()


@pytest.mark.parametrize("reference", ["pyrender", "mitsuba", "truth"])
def test12_references_render_nothing_as_the_background(reference):
    """The references agree on an empty frame (a sphere behind the eye), and a comparison against
    any of them fails as blank rather than passing."""
    from phongref import Transform

    obj = SceneObject(mesh={"generator": "icosphere", "subdivisions": 2}, normals="analytic",
                      transform=Transform(translate=(0.0, 0.0, 10.0)))
    scene = make_scene(objects=(obj,), camera=Camera(width=16, height=12), background=BG)
    ref = phongref.render(scene, backend=reference)
    lsb = 1 / 255 if reference == "pyrender" else 1e-6  # (an 8-bit framebuffer)
    assert ref.shape == (12, 16, 3) and np.allclose(ref, _background(ref.shape), atol=lsb)
    c = phongref.compare_image(scene, phongref.render(scene), reference=reference)
    assert not c.passed and any(f.startswith("blank") for f in c.failures)


def test11b_the_blank_warning_says_why_where_it_can(tmp_path):
    """A lit scene drawn as the background says why where the geometry shows it (a teacher's trial found
    a zero-area mesh and an eye inside a sphere blamed on the camera): every triangle of zero area; the
    eye inside an object whose back faces are culled (cull = 'none' then draws its inside)."""
    (tmp_path / "line.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    base = ('[camera]\nwidth = 16\nheight = 16\n[[lights]]\nposition = [0.1, 0.1, 0.1]\n[[objects]]\n')
    cases = {
        "flat.toml": (base + 'mesh = "line.obj"\n', "(every triangle of the scene has zero area)"),
        "inside.toml": ('[camera]\nwidth = 16\nheight = 16\neye = [0.0, 0.0, 0.2]\ntarget = [0.0, 0.0, -1.0]\n'
                        '[render]\nbackground = [0.5, 0.5, 0.5]\n[[lights]]\nposition = [0.1, 0.1, 0.1]\n[[objects]]\nmesh = { generator = "icosphere" }\n',
                        "(the eye is inside objects[0]'s bounds, where only its back faces would show: "
                        "render.cull = 'none' draws them"),
    }
    for name, (text, said) in cases.items():
        (tmp_path / name).write_text(text)
        res = CliRunner().invoke(main, ["render", str(tmp_path / name), "-o", str(tmp_path / "x.png")])
        assert res.exit_code == 0 and said in res.output, res.output
    res = CliRunner().invoke(main, ["render", str(tmp_path / "inside.toml"), "-o", str(tmp_path / "y.png"),
                                    "--set", "render.cull=none"])
    assert res.exit_code == 0 and "nothing of the scene is in view" not in res.output, res.output
