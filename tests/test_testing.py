"""phongref.testing: the reference pack as a renderer's pytest suite, and the documented CI example run as it is."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pack_renderer
from phongref.errors import SceneError
from phongref.export import export_suite
from phongref.testing import CaseFailed, check_case, check_pack, pack_cases

DOC = Path(__file__).resolve().parents[1] / "docs" / "checking-your-renderer.md"


@pytest.fixture(scope="module")
def pack(tmp_path_factory):
    out = tmp_path_factory.mktemp("pack")
    export_suite(out, only="cube")
    return out


def test01_a_passing_image_returns_its_result_and_writes_nothing(pack, tmp_path):
    case = next(c for c in pack_cases(pack) if c.shading == "phong")
    result = check_case(case, pack_renderer.render, out=tmp_path)
    assert result.status == "pass" and result.ssim > 0.99 and not (tmp_path / "report").exists()


def test02_a_failing_image_fails_with_the_verdict_the_diagnosis_and_a_report(pack, tmp_path):
    case = next(c for c in pack_cases(pack) if c.shading == "gouraud")
    with pytest.raises(CaseFailed) as info:
        check_case(case, lambda folder: pack_renderer.render(folder)[::-1], out=tmp_path)
    text = str(info.value)
    assert text.startswith("cube/gouraud: FAIL: differs by known conventions: flipped_vertically")
    assert "(ssim = " in text.splitlines()[0]  # the failed bounds, on the verdict line
    assert "\n  flipped_vertically: explains" in text and info.value.result.status == "fail"
    assert info.value.report == tmp_path / "report" / "cube" / "gouraud" / "index.html"
    assert info.value.report.is_file() and f"report: {info.value.report}" in text
    # the command under the explaining pair names the case's scene and the image it judged: it runs as it reads
    import shlex

    line = next(t for t in text.splitlines() if "to check everything else under these conventions: " in t)
    argv = shlex.split(line.split("to check everything else under these conventions: ", 1)[1])
    assert argv[:2] == ["phongref", "compare"] and Path(argv[2]).resolve() == case.scene_file.resolve()
    assert Path(argv[3]).resolve() == (tmp_path / "candidates" / "cube" / "gouraud.npy").resolve()
    assert argv[4:] == ["--snap-bits", "0", "--set", "render.shading=phong"]  # as the pack judges: no edge allowance
    # a file path works as well as an array; the wrong size is an error, said as one
    png = tmp_path / "small.png"
    from phongref.imageio import save_png

    save_png(np.zeros((8, 8, 3)), png)
    with pytest.raises(CaseFailed, match=r"cube/gouraud: ERROR: image = 'cube/gouraud.png: 8×8': the scene renders 144×144"):
        check_case(case, lambda folder: png, out=tmp_path / "b")


def _example() -> str:
    text = DOC.read_text(encoding="utf-8")
    block = re.search(r"<!-- ci-example -->\n```python\n(.*?)```", text, re.S)
    assert block, "docs/checking-your-renderer.md lost its CI example"
    return block.group(1)


def _run(tmp_path, pack, draw: str):
    code = _example()
    assert len(code.strip().splitlines()) <= 14 and '"reference-pack"' in code
    (tmp_path / "test_conformance.py").write_text(code.replace('"reference-pack"', repr(str(pack))))
    (tmp_path / "myrenderer.py").write_text(
        f"import sys\nsys.path.insert(0, {str(Path(__file__).parent)!r})\nimport pack_renderer\n\n\n{draw}")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path)] + sys.path)}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_conformance.py"],
                          cwd=tmp_path, capture_output=True, text=True, env=env)


def test03_the_documented_ci_file_runs_one_test_per_case(pack, tmp_path):
    done = _run(tmp_path, pack, "def draw(scene, folder):\n    return pack_renderer.render(folder)\n")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "3 passed" in done.stdout
    flipped = ("def draw(scene, folder):\n    image = pack_renderer.render(folder)\n"
               "    return image[::-1] if scene['render']['shading'] == 'gouraud' else image\n")
    (tmp_path / "again").mkdir()
    done = _run(tmp_path / "again", pack, flipped)
    assert done.returncode == 1 and "1 failed, 2 passed" in done.stdout, done.stdout
    assert "test_pack[cube/gouraud]" in done.stdout
    assert "cube/gouraud: FAIL: differs by known conventions: flipped_vertically" in done.stdout
    assert (tmp_path / "again" / "pack-report" / "report" / "cube" / "gouraud" / "index.html").is_file()
    assert json.loads((pack / "index.json").read_text())["cases"][1]["folder"] == "cube/gouraud"


def test04_the_pack_beside_the_test_file_short_failures_current_reports(pack, tmp_path):
    """``check_pack("reference-pack", ...)`` finds the pack beside the test file when pytest runs from
    another folder; a failure shows its message, not phongref's frames; a case that passes again has
    its old report removed; a render that returns nothing is one clear error."""
    ci = tmp_path / "ci"
    shutil.copytree(pack, ci / "reference-pack")
    (ci / "test_conformance.py").write_text(_example())
    right = "def draw(scene, folder):\n    return pack_renderer.render(folder)\n"
    flipped = ("def draw(scene, folder):\n    image = pack_renderer.render(folder)\n"
               "    return image[::-1] if scene['render']['shading'] == 'gouraud' else image\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ci)] + sys.path)}
    report = tmp_path / "pack-report" / "report" / "cube" / "gouraud" / "index.html"
    runs = []
    for draw in (flipped, right):
        (ci / "myrenderer.py").write_text(
            f"import sys\nsys.path.insert(0, {str(Path(__file__).parent)!r})\nimport pack_renderer\n\n\n{draw}")
        runs.append(subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                                    "ci/test_conformance.py"], cwd=tmp_path, capture_output=True, text=True, env=env))
        if draw is flipped:
            assert report.is_file()
    assert runs[0].returncode == 1 and "1 failed, 2 passed" in runs[0].stdout, runs[0].stdout + runs[0].stderr
    assert "cube/gouraud: FAIL: differs by known conventions: flipped_vertically" in runs[0].stdout
    assert "testing.py:" not in runs[0].stdout and "def check_case" not in runs[0].stdout, runs[0].stdout
    assert runs[1].returncode == 0 and "3 passed" in runs[1].stdout, runs[1].stdout
    assert not report.exists() and not report.parent.exists()
    case = next(c for c in pack_cases(pack) if c.shading == "phong")
    from PIL import Image  # a PIL image is an image (its 8-bit codes sRGB, as a PNG's)

    assert check_case(case, lambda folder: Image.open(folder / "reference.png"), out=tmp_path / "pil").status == "pass"
    with pytest.raises(SceneError, match=r"render\(cube/phong\) = None: returned no image"):
        check_case(case, lambda folder: None, out=tmp_path / "none")
    # integer codes of no stated depth (nested lists of ints are int64) are refused where render returned them
    with pytest.raises(SceneError, match=r"render\(cube/phong\) = 'dtype int64': expected float values or uint8"):
        check_case(case, lambda folder: np.asarray(Image.open(folder / "reference.png")).astype(np.int64).tolist(),
                   out=tmp_path / "ints")
    with pytest.raises(SceneError, match=r"check_pack\(pack\) = .*no-such-pack': no such folder"):
        check_pack("no-such-pack", lambda folder: None)
    # under pytest, a render that returns nothing and a pack that is not there show their line, no
    # frame of phongref's (a new user's trial found both as tracebacks through testing.py and export.py)
    (ci / "myrenderer.py").write_text("def draw(scene, folder):\n    return None\n")
    (ci / "test_nopack.py").write_text("from phongref.testing import check_pack\n\n"
                                       "test_x = check_pack('no-such-pack', lambda folder: None)\n")
    for name, said in (("test_conformance.py", "render(cube/phong) = None: returned no image"),
                       ("test_nopack.py", "no-such-pack': no such folder")):
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"ci/{name}"],
                              cwd=tmp_path, capture_output=True, text=True, env=env)
        assert done.returncode != 0 and said in done.stdout, done.stdout + done.stderr
        assert "testing.py:" not in done.stdout and "export.py:" not in done.stdout, done.stdout


def test05_every_mistake_makes_a_scene_the_renderer_takes(pack):
    """``mistaken`` on suite scenes (not only pack folders, whose normals are a file's): the sphere with
    analytic normals, inverted, renders and differs (negated exact normals, reversed winding)."""
    import warnings

    from phongref import render
    from phongref.testing import mistaken
    from phongref.validate import case_scene, load_suite

    case = next(c for c in load_suite(only="sphere-3") if c.shading == "phong")
    scene = case_scene(case)
    assert scene.objects[0].normals == "analytic"
    changed, _ = mistaken("inverted_normals", scene)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        wrong, right = render(changed), render(scene)
    # the same silhouette, drawn (not blank, not culled away), and lit differently inside it
    bg = np.asarray(scene.render.background, dtype=np.float32)
    drawn = [(img != bg).any(-1) for img in (wrong, right)]
    assert np.array_equal(drawn[0], drawn[1]) and drawn[1].mean() > 0.2
    assert np.abs(wrong - right)[drawn[1]].max() > 0.1
