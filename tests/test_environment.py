"""The environment is the pinned one, and every reference says what made it (issue 26).

The pins are ``[tool.uv] constraint-dependencies`` in pyproject.toml (written by ``make upgrade``,
``scripts/pins.py``); the set-up installs exactly them. A drift shows here as one failure naming the
package, not as a strange error deep in another test.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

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
