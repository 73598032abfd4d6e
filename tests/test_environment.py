"""The environment is the pinned one, and every reference says what made it (issue 26).

The pins are ``[tool.uv] constraint-dependencies`` in pyproject.toml (written by ``make upgrade``,
``scripts/pins.py``); the set-up installs exactly them. A drift shows here as one failure naming the
package, not as a strange error deep in another test.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from conftest import cli_without

from phongref.environment import describe, gl_strings, pin_mismatches, pins, text, versions

ROOT = Path(__file__).resolve().parents[1]


def _requirement_names(specs) -> set[str]:
    return {re.split(r"[\[<>=!~; ]", s, maxsplit=1)[0].lower().replace("_", "-") for s in specs}


def test01_every_dependency_has_an_exact_pin():
    """Every direct dependency (and every extra's) is pinned exactly; the pins name no registry host."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    direct = _requirement_names(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        direct |= _requirement_names(extra)
    pinned = {n.lower() for n in pins()}
    assert direct - pinned == set(), f"dependencies without a pin: {sorted(direct - pinned)}"
    assert all(re.fullmatch(r"[0-9][0-9A-Za-z.+!-]*", v) for v in pins().values())
    assert "://" not in (ROOT / "pyproject.toml").read_text()


def test02_the_environment_is_the_pinned_one():
    """The installed version of each pinned distribution equals its pin (importlib.metadata)."""
    drift = pin_mismatches()
    assert drift == [], "installed versions differ from pyproject.toml's pins (run `make test`'s set-up, " \
                        "or `make upgrade` to move the pins):\n  " + "\n  ".join(drift)


def test03_a_drift_is_named():
    """The check itself can fail: a pin that is not what is installed, or a missing package, is named."""
    import numpy

    drift = pin_mismatches({"numpy": "0.0.1", "no-such-distribution-here": "1.0"})
    assert drift == [f"no-such-distribution-here: pinned 1.0, installed nothing",
                     f"numpy: pinned 0.0.1, installed {numpy.__version__}"]
    assert pin_mismatches({"NumPy": numpy.__version__}) == []  # names compare canonically


def test04_pins_file_round_trip(tmp_path):
    """scripts/pins.py writes the block it reads, sorted, and leaves the rest of the file alone."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import pins as script
    finally:
        sys.path.pop(0)
    f = tmp_path / "pyproject.toml"
    f.write_text('[tool.uv]\nx = 1\nconstraint-dependencies = [\n    "a==1",\n]\ny = 2\n')
    script.write({"Zeta_pkg": "2.0", "alpha": "1.0.post1"}, f)
    assert script.read(f) == {"alpha": "1.0.post1", "Zeta_pkg": "2.0"}
    assert pins(f) == {"alpha": "1.0.post1", "Zeta_pkg": "2.0"}
    assert f.read_text().startswith("[tool.uv]\nx = 1\n") and f.read_text().endswith("]\ny = 2\n")
    assert tomllib.loads(f.read_text())["tool"]["uv"]["y"] == 2


def test05_versions_and_mesa():
    """versions() lists the libraries a reference depends on; Mesa names its renderer and version."""
    v = versions()
    import drjit
    import numpy

    assert v["drjit"] == drjit.__version__ and v["numpy"] == numpy.__version__
    for key in ("phongref", "python", "platform", "mitsuba", "pyrender", "pyopengl", "scikit-image"):
        assert v[key] and v[key] != "not installed", key
    gl = gl_strings()
    assert "error" not in gl, gl
    assert "Mesa" in gl["version"] and gl["renderer"]
    assert set(describe(gl=False)) == set(v) | {"system"} and describe()["gl"] == gl
    assert "gl renderer" in text(describe()) and "system libosmesa6" in text(describe())
    system = describe()["system"]
    assert set(system) == {"libosmesa6", "libllvm19", "chromium"} and system["libosmesa6"] != "not installed"


def test06_the_cli_says_what_made_it():
    """`phongref --version` lists the libraries; `phongref env --json` the whole record and the pins."""
    out = subprocess.run([sys.executable, "-m", "phongref", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines()[0].split() == ["phongref", versions()["phongref"]]
    assert re.search(r"^mitsuba\s+\S+$", out.stdout, re.M) and re.search(r"^pyopengl\s+\S+$", out.stdout, re.M)
    out = subprocess.run([sys.executable, "-m", "phongref", "env", "--json"], capture_output=True, text=True,
                         check=True)
    record = json.loads(out.stdout)
    assert record["drjit"] == versions()["drjit"] and record["gl"]["renderer"] == gl_strings()["renderer"]
    assert record["pin_mismatches"] == pin_mismatches()


def test07_references_say_what_made_them(tmp_path):
    """The validation JSON, the HTML report's header and the pack's scene.json / index.json carry the record."""
    from phongref.export import export_suite
    from phongref.report import write_report
    from phongref.validate import load_suite, run_suite

    made_by = describe()
    results = run_suite(load_suite(only="sphere-1/gouraud/pyrender"))
    assert results and results[0].passed
    index = write_report(results, tmp_path / "report", seconds=1.0)
    assert json.loads((tmp_path / "report" / "results.json").read_text())["environment"] == made_by
    header = re.search(r'<p class="muted" id="made-by">(.*?)</p>', index.read_text(), re.S).group(1)
    for key in ("drjit", "mitsuba", "pyrender", "pyopengl", "numpy", "scikit-image", "platform"):
        assert f"{key} {made_by[key]}" in header, key
    assert made_by["gl"]["renderer"] in header and made_by["gl"]["version"] in header
    pack = json.loads(export_suite(tmp_path / "pack", only="sphere-1/gouraud/*").read_text())
    assert pack["made_by"] == made_by
    folder = tmp_path / "pack" / pack["cases"][0]["folder"]
    assert json.loads((folder / "scene.json").read_text())["made_by"] == made_by


def test08_the_core_install_is_light():
    """``pip install phongref`` (no extra) brings no renderer: the core requirements name no library of
    an extra, and each extra of pyproject.toml lists exactly the distributions :data:`EXTRAS` names."""
    from phongref.environment import EXTRAS

    from importlib import metadata

    from phongref.environment import canonical_name as canon

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = _requirement_names(project["dependencies"])
    for extra, part in EXTRAS.items():
        dists = {canon(d) for d in part["modules"].values()}
        assert core & dists == set(), f"the core requires {sorted(core & dists)} of the {extra!r} extra"
        listed = project["optional-dependencies"][extra]
        names = {canon(n) for n in _requirement_names(listed)}
        # what the extra's requirements bring through their own extras (dask[distributed]: distributed)
        brought = {canon(re.split(r"[\[<>=!~; ]", r, maxsplit=1)[0]) for spec in listed if "[" in spec
                   for r in metadata.requires(spec.split("[")[0]) or ()
                   if f'extra == "{spec.split("[")[1].split("]")[0]}"' in r}
        assert names <= dists <= names | brought, (extra, names, dists)
    assert {"numpy", "pillow", "flip-evaluator", "click"} <= core


def test09_each_extras_module_is_its_distributions():
    """The import names of :data:`EXTRAS` are what the named distributions install (here, where every
    extra is installed), so that a missing one is named right."""
    from importlib import metadata

    from phongref.environment import EXTRAS, canonical_name

    owners = metadata.packages_distributions()
    for part in EXTRAS.values():
        for module, dist in part["modules"].items():
            assert canonical_name(dist) in {canonical_name(d) for d in owners.get(module, ())}, (module, dist, owners.get(module))


def test10_a_missing_extra_is_one_line(tmp_path, monkeypatch):
    """Without the render extra, a render is one line naming the extra (exit 2), not a traceback; the
    Python API raises one PlatformError; any other import error is left alone."""
    from phongref.environment import missing_extra
    from phongref.errors import PlatformError

    import importlib.util

    real = importlib.util.find_spec
    # installed here: as if drjit and vtk were not (what find_spec says without them)
    monkeypatch.setattr(importlib.util, "find_spec", lambda n, *a: None if n in ("drjit", "vtk") else real(n, *a))
    error = missing_extra(ModuleNotFoundError("No module named 'drjit.llvm'", name="drjit.llvm"))
    assert isinstance(error, PlatformError) and "'render' extra" in str(error) and "drjit" in str(error)
    assert "phongref[peers]" in str(missing_extra(ModuleNotFoundError("x", name="vtk")))
    assert missing_extra(ModuleNotFoundError("x", name="no_such_module")) is None
    # installed but failing to import (a mismatched version): its own error shows, not "not installed"
    assert missing_extra(ImportError("cannot import name 'x' from 'trimesh'", name="trimesh")) is None
    assert missing_extra(ModuleNotFoundError("No module named 'trimesh.nope'", name="trimesh.nope")) is None
    monkeypatch.undo()
    scene = ROOT / "validation" / "scenes" / "cube.toml"
    done = cli_without(("drjit", "mitsuba"), "render", scene, "-o", tmp_path / "x.png")
    assert done.exit == 2, done.stderr
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("phongref: error: rendering"), done.stderr
    assert "pip install 'phongref[render]'" in done.stderr and "validate --candidates DIR --pack PACK" in done.stderr
    assert not (tmp_path / "x.png").exists()


@pytest.fixture(scope="module")
def light_bin(tmp_path_factory):
    """A new environment with only ``uv pip install`` of this tree (no extras) and pytest, as a
    renderer's CI would install it; its ``bin`` folder. About 5 s (from uv's cache, filled by the
    set-up, or the index it used)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("light_check", ROOT / "benchmarks" / "light_check.py")
    light_check = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(light_check)
    return light_check.light_install(tmp_path_factory.mktemp("light") / "env", also=("pytest",))


@pytest.fixture(scope="module")
def cube_pack(tmp_path_factory):
    from phongref.export import export_suite

    return export_suite(tmp_path_factory.mktemp("pack") / "pack", only="cube").parent


def test11_the_light_install_checks_a_pack_and_refuses_a_render(light_bin, cube_pack, tmp_path):
    """In that environment no renderer can be imported; ``validate --candidates --pack`` passes the
    pack's own references (exit 0), and ``compare`` (which renders) is refused in one line (exit 2)."""
    import shutil

    from phongref.environment import EXTRAS

    pack = cube_pack
    render_modules = tuple(EXTRAS["render"]["modules"])  # the render extra's import names
    listed = subprocess.run([str(light_bin / "python"), "-c", "import importlib.util as u; print([m for m in "
                             f"{render_modules!r} if u.find_spec(m)])"],
                            capture_output=True, text=True, check=True)
    assert listed.stdout.strip() == "[]"
    (tmp_path / "c" / "cube").mkdir(parents=True)
    shutil.copy(pack / "cube" / "phong" / "reference.png", tmp_path / "c" / "cube" / "phong.png")
    done = subprocess.run([str(light_bin / "phongref"), "validate", "--candidates", str(tmp_path / "c"), "--pack",
                           str(pack), "--only", "cube/phong", "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0 and "1 pass, 0 fail, 0 error" in done.stdout, done.stdout + done.stderr
    refused = subprocess.run([str(light_bin / "phongref"), "compare", str(pack / "cube" / "phong" / "scene.toml"),
                              str(tmp_path / "c" / "cube" / "phong.png")], capture_output=True, text=True, cwd=tmp_path)
    assert refused.returncode == 2 and "pip install 'phongref[render]'" in refused.stderr, refused.stderr
    assert "Traceback" not in refused.stderr


def test12_a_renderers_ci_on_the_light_install(light_bin, cube_pack, tmp_path):
    """The documented CI file (docs/checking-your-renderer.md, section 5) run by pytest in the light
    environment, the renderer being the test suite's own numpy one: one test per case, all pass; a
    flipped image fails its test with the verdict, the flip named (no renderer needed for that)."""
    doc = (ROOT / "docs" / "checking-your-renderer.md").read_text()
    code = doc.split("<!-- ci-example -->\n```python\n", 1)[1].split("```", 1)[0]
    (tmp_path / "test_conformance.py").write_text(code.replace('"reference-pack"', repr(str(cube_pack))))
    (tmp_path / "pack_renderer.py").write_text((ROOT / "tests" / "pack_renderer.py").read_text())
    draw = "def draw(scene, folder):\n    image = pack_renderer.render(folder)\n"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    runs = {}
    for name, body in (("right", draw + "    return image\n"),
                       ("flipped", draw + "    return image[::-1] if scene['render']['shading'] == 'gouraud' else image\n")):
        (tmp_path / "myrenderer.py").write_text("import pack_renderer\n\n\n" + body)
        runs[name] = subprocess.run([str(light_bin / "python"), "-m", "pytest", "-q", "-p", "no:cacheprovider",
                                     "test_conformance.py"], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert runs["right"].returncode == 0 and "3 passed" in runs["right"].stdout, runs["right"].stdout
    out = runs["flipped"].stdout
    assert runs["flipped"].returncode == 1 and "1 failed, 2 passed" in out, out
    # named without a renderer: the flip is the image's own convention
    assert "cube/gouraud: FAIL: differs by known conventions: flipped_vertically" in out, out
    assert "flipped_vertically: explains" in out, out
