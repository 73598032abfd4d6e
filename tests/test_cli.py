"""The command line: exit codes, one-line errors, files written."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from click.testing import CliRunner
from PIL import Image

from phongref.cli import main

from test_scene import TOML


def test01_render_png_and_exr(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(TOML)
    out, exr = tmp_path / "o.png", tmp_path / "o.exr"
    result = CliRunner().invoke(main, ["render", str(scene), "-o", str(out), "--shading", "flat", "--ssaa", "2",
                                       "--exr", str(exr)])
    assert result.exit_code == 0, result.output
    img = np.asarray(Image.open(out))
    assert img.shape == (10, 20, 3) and img.max() > 0
    assert exr.stat().st_size > 100


def test02_bad_input_is_one_line_and_exit_2(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(TOML.replace('shading = "gouraud"', 'shading = "toon"'))
    proc = subprocess.run([sys.executable, "-m", "phongref", "render", str(scene), "-o", str(tmp_path / "o.png")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "render.shading" in lines[0] and "toon" in lines[0]
    proc = subprocess.run([sys.executable, "-m", "phongref", "render", str(tmp_path / "nope.toml"), "-o", "x.png"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test03_version_and_help():
    runner = CliRunner()
    from phongref import __version__

    out = runner.invoke(main, ["--version"]).output
    assert out.splitlines()[0].split() == ["phongref", __version__] and "\ndrjit " in out
    assert "render" in runner.invoke(main, ["--help"]).output


def test09_bad_option_values_are_one_line_and_exit_2(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(TOML)
    for args, needle in ((["--backend", "vulkan"], "vulkan"), (["--ssaa", "0"], "--ssaa")):
        proc = subprocess.run([sys.executable, "-m", "phongref", "render", str(scene), "-o", str(tmp_path / "o.png"),
                               *args], capture_output=True, text=True)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and needle in lines[0], proc.stderr
    proc = subprocess.run([sys.executable, "-m", "phongref", "render", str(scene), "-o", str(tmp_path / "o.jpg")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--output" in proc.stderr and not (tmp_path / "o.jpg").exists()
    # a --set path that does not fit says what is there (a teacher's trial: "does not fit" alone)
    from click.testing import CliRunner

    from phongref.cli import main

    for setting, said in (("objects.5.normals=face", "does not fit the scene s.toml: objects has 1 entry (index 0)"),
                          ("objects.x.normals=face", "objects is a list: expected an index, not 'x'")):
        out = CliRunner().invoke(main, ["render", str(scene), "-o", str(tmp_path / "o.png"), "--set", setting])
        assert out.exit_code == 2 and said in out.output, out.output


def test10_an_empty_view_is_one_warning(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(TOML)
    proc = subprocess.run([sys.executable, "-m", "phongref", "render", str(scene), "-o", str(tmp_path / "o.png"),
                           "--set", "camera.target=[0, 50, 3]", "--set", "camera.up=[1, 0, 0]"],
                          capture_output=True, text=True)
    warnings = [ln for ln in proc.stderr.splitlines() if "nothing of the scene is in view" in ln]
    assert proc.returncode == 0 and len(warnings) == 1, proc.stderr
    proc = subprocess.run([sys.executable, "-m", "phongref", "render", str(scene), "-o", str(tmp_path / "o.png")],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and "in view" not in proc.stderr
