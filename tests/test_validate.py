"""The validation suite: the default suite loads, a run writes the report, and a real bug is caught."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from phongref import SceneWarning
from phongref.validate import DEFAULT_SUITE, judge, load_suite, run_suite


def test01_default_suite_covers_what_the_issue_lists():
    cases = load_suite()
    groups = {c.group for c in cases}
    for needed in ("sphere", "torus", "cube", "two-lights", "directional", "orthographic", "blinn", "affine",
                   "perspective-correct", "seed-shaders", "polygonal-silhouette", "perspective-distortion",
                   "orientation-dependence", "orientation-independent-phong", "rotated-quad",
                   "unrepresentative-normals", "mach-bands", "sphere-accuracy"):
        assert needed in groups, needed
    assert {c.reference for c in cases} >= {"pyrender", "mitsuba", "mitsuba-bsdf", "truth", "pyrender-seed"}
    assert all(c.reason for c in cases)
    assert len({c.id for c in cases}) == len(cases)


def test02_judge():
    assert judge({"ssim": 0.995, "coverage": 0.3, "coverage_test": 0.3}, {"ssim": 0.99}) == []
    assert judge({"ssim": 0.98, "coverage": 0.3, "coverage_test": 0.3}, {"ssim": 0.99})
    assert judge({"max_abs": 0.2, "coverage": 0.3, "coverage_test": 0.3}, {"max_abs": {"min": 0.05}}) == []
    assert judge({"max_abs": 0.2, "coverage": 0.3, "coverage_test": 0.3}, {"max_abs": 0.1})
    # blank vs blank: perfect numbers, still a failure
    blank = {"within_1lsb": 1.0, "iou": 0.0, "coverage": 0.0, "coverage_test": 0.0}
    assert any("blank" in f for f in judge(blank, {"within_1lsb": 0.999}))


def test03_an_injected_bug_fails_the_right_cases():
    """Renormalization switched off in phongref only: the Phong cases fail, flat and Gouraud still pass."""
    cases = load_suite(only="sphere-3/*")
    assert {c.shading for c in cases} == {"flat", "gouraud", "phong"}
    good = run_suite(cases, keep_images=False)
    assert all(r.passed for r in good), [(r.id, r.failures) for r in good if not r.passed]
    with pytest.warns(SceneWarning, match="no effect in (flat|gouraud)"):  # said, not silently ignored
        bad = run_suite(cases, raster_overrides={"renormalize": False}, keep_images=False)
    failed = {r.id for r in bad if not r.passed}
    assert failed == {c.id for c in cases if c.shading == "phong"}


def test04_a_sign_error_in_the_light_fails_everything_lit(monkeypatch):
    """A sign error injected through a test hook (l flipped in phongref's model only)."""

    import phongref.shade as shade

    original = shade.normalize_safe
    calls = {"n": 0}

    def flipped(T, v):
        calls["n"] += 1
        return -original(T, v)

    monkeypatch.setattr(shade, "normalize_safe", flipped)
    cases = load_suite(only="directional/*/pyrender")
    results = run_suite(cases, keep_images=False)
    assert calls["n"] > 0
    assert all(not r.passed for r in results if r.shading != "flat") and len(results) == 3


def test05_cli_writes_report_and_json(tmp_path):
    out, js = tmp_path / "rep", tmp_path / "r.json"
    proc = subprocess.run([sys.executable, "-m", "phongref", "validate", str(DEFAULT_SUITE), "--out", str(out),
                           "--json", str(js), "--only", "cube*", "--jobs", "2"], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads(js.read_text())
    keys = {"scene", "shading", "reference", "ssim", "psnr", "flip", "max_abs", "within_1lsb", "iou", "threshold",
            "passed", "seconds"}
    assert data["cases"] and all(keys <= set(c) for c in data["cases"])
    assert (out / "index.html").is_file() and (out / "results.json").is_file()
    proc = subprocess.run([sys.executable, "-m", "phongref", "validate", "--only", "no-such-case*"],
                          capture_output=True, text=True)
    assert proc.returncode == 2


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian chromium is installed by `make test`")
def test06_report_opens_in_headless_chromium(tmp_path):
    """Every image of the report loads and the summary lists every case."""
    import re

    from phongref.report import write_report

    results = run_suite(load_suite(only="sphere-accuracy-2/*") + load_suite(only="mach-bands/*"), keep_images=True)
    index = write_report(results, tmp_path / "report", seconds=1.0)
    proc = subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                           "--no-first-run", "--disable-background-networking", "--disable-component-update",
                           "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}", "--allow-file-access-from-files",
                           "--virtual-time-budget=5000", "--dump-dom", index.as_uri()],
                          capture_output=True, text=True, timeout=120)
    dom = proc.stdout
    ok = re.search(r'data-images-ok="(\d+)/(\d+)"', dom)
    assert ok, proc.stderr[-2000:]
    loaded, total = map(int, ok.groups())
    assert total >= 4 * len(results) and loaded == total
    rows = re.findall(r'<div class="card" id="[^"]*" data-case="([^"]+)"', dom)
    assert sorted(rows) == sorted(r.id for r in results)


def test07_only_matches_a_suite_entry_s_name():
    """``--only sphere`` keeps the cases of the suite entry called ``sphere`` (a sweep: sphere-1,
    sphere-2, ...), as ``sphere-3`` keeps that one's and ``sphere*`` every name starting so (a new
    user's trial found ``sphere`` matching nothing); a glob matching nothing is still an error."""
    from phongref import SceneError
    from phongref.validate import choose, select

    cases = load_suite()
    entry = select(cases, "sphere")
    assert entry and {c.group for c in entry} == {"sphere"} and len({c.name for c in entry}) > 1
    assert {c.name for c in select(cases, "sphere-3")} == {"sphere-3"}
    assert {c.id for c in select(cases, "sphere*")} >= {c.id for c in entry}
    assert select(cases, "no-such-entry") == []
    with pytest.raises(SceneError, match="matches no case"):
        choose(cases, "no-such-entry", "case", SceneError("suite", "", "has no cases"))
    # --only is a union: a glob matching nothing beside one that matches is one warning naming it
    from phongref import SceneWarning

    with pytest.warns(SceneWarning, match=r"--only 'cueb' matches no case; the others chose") as seen:
        assert {c.name for c in choose(cases, "cube,cueb", "case", SceneError("suite", "", "none"))} == {"cube"}
    assert len(seen) == 1
    assert {c.name for c in choose(cases, ["cube", "sphere-3"], "case", SceneError("suite", "", "none"))} == {"cube", "sphere-3"}
