"""The report: natural order, the strict suite format, and the page driven in headless Chromium.

The browser is Debian's ``chromium`` (installed by ``make test``), driven by Playwright; no
browser is downloaded.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from phongref import SceneError
from phongref.report import FIGURES, natural_key, write_report
from phongref.validate import CASE_KEYS, DEFAULT_SUITE, KINDS, load_suite, run_suite

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run"]
SCENES = DEFAULT_SUITE.parent / "scenes"


def test01_natural_sort():
    names = ["torus-32/phong/truth", "torus-8/phong/truth", "torus-16/phong/truth", "sphere-10", "sphere-9"]
    assert sorted(names, key=natural_key) == ["sphere-9", "sphere-10", "torus-8/phong/truth", "torus-16/phong/truth",
                                              "torus-32/phong/truth"]


def _suite(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "suite.toml"
    path.write_text(text.replace("SCENES", SCENES.as_posix()))
    return path


def test02_suite_parser_is_strict(tmp_path):
    """A misspelt key is an error naming the allowed keys, not a silent default."""
    bad = _suite(tmp_path, '[[cases]]\nname = "c"\nscene = "SCENES/cube.toml"\nreferenes = ["mitsuba"]\n')
    with pytest.raises(SceneError) as e:
        load_suite([bad])
    assert "referenes" in str(e.value) and all(k in str(e.value) for k in CASE_KEYS)
    for line, field in (('kind = "demo"', "kind"), ('figure = "nope"', "figure"), ('shadings = ["toon"]', "shadings"),
                        ('threshold = { simm = 0.9 }', "threshold.simm"), ('sweep = { path = "a", valus = [1] }', "sweep.valus")):
        path = _suite(tmp_path, f'[[cases]]\nname = "c"\nscene = "SCENES/cube.toml"\nreferences = ["mitsuba"]\n{line}\n')
        with pytest.raises(SceneError, match=field.replace(".", r"\.")):
            load_suite([path])
    with pytest.raises(SceneError, match="defaults.shading"):
        load_suite([_suite(tmp_path, '[defaults]\nshading = ["flat"]\n')])


def test03_default_suite_declares_kinds_and_figures():
    cases = load_suite()
    assert {c.kind for c in cases} == set(KINDS)
    fed = {f for c in cases for f in c.figures}
    assert fed == set(FIGURES), fed  # every figure is fed by the suite, by declaration (not by case name)
    renorm = [c for c in cases if "must-renormalize" in c.figures]
    assert renorm and all(c.kind == "demonstration" and c.shading == "phong" for c in renorm)


def test04_only_is_a_union_of_globs_and_comma_lists():
    a, b = load_suite(only="cube/*"), load_suite(only="blinn/*")
    assert a and b
    union = {c.id for c in a} | {c.id for c in b}
    assert {c.id for c in load_suite(only=["cube/*", "blinn/*"])} == union
    assert {c.id for c in load_suite(only="cube/*,blinn/*")} == union
    assert load_suite(only=["no-such-case*"]) == []


REPORT_SUITE = """
[[cases]]
name = "cube-ok"
scene = "SCENES/cube.toml"
shadings = ["flat"]
references = ["mitsuba"]
threshold = { within_1lsb = 0.999 }
reason = "agrees"

[[cases]]
name = "cube-impossible"
scene = "SCENES/cube.toml"
shadings = ["flat"]
references = ["mitsuba"]
threshold = { ssim = { min = 1.5 } }
reason = "an impossible threshold"

[[cases]]
name = "renorm"
kind = "demonstration"
figure = "must-renormalize"
scene = "SCENES/sphere.toml"
overrides = { "objects.0.mesh.subdivisions" = 1, "render.renormalize" = false }
reference_overrides = { "render.renormalize" = true }
shadings = ["phong"]
references = ["raster"]
threshold = { max_abs = { min = 0.05 } }
reason = "must differ"
"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    results = run_suite(load_suite([_suite(tmp, REPORT_SUITE)]), keep_images=True)
    assert [r.passed for r in results] == [True, False, True], [(r.id, r.failures) for r in results]
    return write_report(results, tmp / "out", seconds=1.0, normal_rows=[]), results


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian chromium is installed by `make test`")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _open(browser, index: Path):
    """A page of ``browser`` showing the report ``index``, its errors collected in ``page.errors``."""
    pg = browser.new_page(viewport={"width": 1400, "height": 1000})
    pg.errors = []
    pg.on("console", lambda m: pg.errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    pg.goto(index.as_uri())
    pg.wait_for_function("document.body.hasAttribute('data-images-ok')")
    return pg


@pytest.fixture(scope="module")
def page(browser, report):
    pg = _open(browser, report[0])
    yield pg
    pg.close()


def test05_report_loads_without_errors(page, report):
    loaded, total = map(int, page.get_attribute("body", "data-images-ok").split("/"))
    assert total >= 3 * len(report[1]) and loaded == total
    cases = page.eval_on_selector_all(".card", "cs => cs.map(c => c.dataset.case)")
    assert sorted(cases) == sorted(r.id for r in report[1])
    assert page.errors == []


def test06_failing_case_is_listed_first(page):
    assert page.eval_on_selector("#failures li", "li => li.dataset.case") == "cube-impossible/flat/mitsuba"
    first = page.eval_on_selector(".card", "c => [c.dataset.case, c.dataset.status]")
    assert first == ["cube-impossible/flat/mitsuba", "fail"]
    # the threshold is shown beside the measured value, marked as missed
    row = page.locator(".card").first.locator("table.metrics tr", has_text="ssim")
    assert "≥ 1.5" in row.inner_text() and row.locator("td.bad").count() == 1


def test07_search_and_status_toggles_filter_the_cards(page):
    def visible():
        return page.eval_on_selector_all(".card", "cs => cs.filter(c => c.offsetParent !== null).map(c => c.dataset.case)")

    page.fill("#filter", "cube-ok")
    assert visible() == ["cube-ok/flat/mitsuba"]
    page.fill("#filter", "flat mitsuba")
    assert sorted(visible()) == ["cube-impossible/flat/mitsuba", "cube-ok/flat/mitsuba"]
    page.fill("#filter", "")
    page.uncheck(".status-toggle[value=pass]")
    assert visible() == ["cube-impossible/flat/mitsuba"]
    page.check(".status-toggle[value=pass]")
    assert len(visible()) == 3
    assert page.errors == []


def test08_flip_changes_the_shown_image(page):
    card = page.locator('.card[data-case="renorm/phong/raster"]')
    img = card.locator("img.flip")
    img.scroll_into_view_if_needed()
    page.mouse.move(0, 0)
    before = img.screenshot()
    img.hover()
    page.wait_for_function("document.querySelector('.card[data-case=\"renorm/phong/raster\"] img.flip').complete")
    assert img.get_attribute("data-showing") == "reference"
    after = img.screenshot()
    assert before != after
    page.mouse.move(0, 0)
    assert img.get_attribute("data-showing") == "test"


def test09_srgb_view_and_zoom(page):
    img = page.locator(".card img.flip").first
    w = img.evaluate("i => i.width")
    assert w == img.evaluate("i => i.naturalWidth") * int(img.evaluate("i => i.closest('.imgs').dataset.zoom"))
    page.select_option("#zoom", "4")
    assert img.evaluate("i => i.width") == 4 * img.evaluate("i => i.naturalWidth")
    page.select_option("#zoom", "auto")
    page.check("input[name=view][value=srgb]")
    assert "url" in img.evaluate("i => getComputedStyle(i).filter")
    page.check("input[name=view][value=linear]")
    assert img.evaluate("i => getComputedStyle(i).filter") == "none"
    assert page.errors == []


def test10_clicking_a_pixel_shows_the_model_terms(page, report):
    """A demonstration case embeds its per-pixel inspection: a click shows the triangle and the terms there."""
    import phongref
    from phongref.validate import load_suite, scene_with_overrides

    card = page.locator('.card[data-case="renorm/phong/raster"]')
    assert card.get_attribute("data-inspect")
    assert page.locator('.card[data-case="cube-ok/flat/mitsuba"]').get_attribute("data-inspect") is None
    img = card.locator("img.flip")
    img.scroll_into_view_if_needed()
    zoom = int(img.evaluate("i => i.closest('.imgs').dataset.zoom"))
    x, y = 70, 60
    img.click(position={"x": x * zoom + zoom / 2, "y": y * zoom + zoom / 2})
    page.wait_for_selector('.card[data-case="renorm/phong/raster"] td[data-term="triangle"]')
    assert card.get_attribute("data-pixel") == f"{x},{y}"
    terms = dict(card.locator(".terms table.model tr").evaluate_all(
        "rows => rows.map(r => [r.querySelector('th').textContent, r.querySelector('td').textContent])"))
    case = next(c for c in load_suite([report[0].parent.parent / "suite.toml"]) if c.id == "renorm/phong/raster")
    want = phongref.inspect(scene_with_overrides(case.scene_file, {**case.overrides, "render.shading": "phong"}), x, y)
    assert terms["triangle"] == str(want["triangle"])
    for name in ("light0.n_dot_l", "light0.diffuse", "light0.specular", "normal", "colour"):
        assert name in terms, terms
    # both images' values there, and their difference
    assert card.locator(".terms table.values tr[data-image]").evaluate_all(
        "rows => rows.map(r => r.dataset.image)") == ["test", "reference", "difference"]
    assert abs(float(terms["light0.n_dot_l"]) - want["lights"][0]["n_dot_l"]) < 2e-3
    # the un-renormalized normal is shorter than 1: that is what the case demonstrates
    n = [float(v) for v in terms["normal"].strip("()").split(",")]
    assert abs(sum(c * c for c in n) ** 0.5 - sum(c * c for c in want["normal"]) ** 0.5) < 2e-3
    assert sum(c * c for c in want["normal"]) ** 0.5 < 0.999
    assert page.errors == []


def test11_cli_only_is_a_union_and_validate_says_what_it_runs(tmp_path):
    import json

    from click.testing import CliRunner

    from phongref.cli import main

    suite = _suite(tmp_path, REPORT_SUITE)
    js = tmp_path / "r.json"
    out = CliRunner().invoke(main, ["validate", str(suite), "--out", str(tmp_path / "rep"), "--json", str(js),
                                    "--only", "cube-ok*", "--only", "renorm/*,nothing*"])
    assert out.exit_code == 0, out.output
    # the glob that matches nothing is said once (a typo beside good names is not dropped in silence)
    warned, first = out.output.splitlines()[:2]
    assert warned == "phongref: warning: --only 'nothing*' matches no case; the others chose 2 cases"
    assert first.startswith("running 2 cases") and "1 agreement" in first and "1 demonstration" in first
    assert "no stress study" in first
    assert sorted(c["id"] for c in json.loads(js.read_text())["cases"]) == ["cube-ok/flat/mitsuba", "renorm/phong/raster"]


def test12_stress_study_is_collapsed_at_the_end_with_one_line(tmp_path, report):
    """The stress study comes after every case card, closed, summarized in one line."""
    import re

    rows = [{"study": "offset", "parameter": "translate", "value": v, "precision": p, "origin": "world",
             "within_1lsb": w if p == "single" else 1.0, "max_abs": 0.0, "cracks": 0, "doubles": 0, "zfight": 0.0,
             "nan": 0} for v, w in ((1.0, 1.0), (1e4, 0.5)) for p in ("single", "double")]
    breaks = [{"study": "offset", "precision": "single", "origin": "world", "depth": None, "first_degraded": 1e4},
              {"study": "offset", "precision": "double", "origin": "world", "depth": None, "first_degraded": None}]
    stress = {"rows": rows, "nan_total": 0, "images": len(rows), "breaks": breaks}
    html = write_report(report[1], tmp_path / "r", seconds=1.0, normal_rows=[], stress=stress).read_text()
    details = re.search(r"<details id=\"stress-study\">\s*<summary>(.*?)</summary>", html, re.S)
    assert details and "\n" not in details.group(1).strip()
    assert "0 NaN/Inf pixels in 4 stress images" in details.group(1)
    assert "offset/origin = world single at 10000" in details.group(1) and "double never degrades" in details.group(1)
    assert html.rindex('class="card"') < details.start()


def _folder_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def test13_inspections_are_embedded_within_the_size_budget(tmp_path, report):
    """Failing cases first; what does not fit is left out (and says so), never over the budget."""
    from phongref.report import HTML_RESERVE_BYTES

    results = report[1]
    full = write_report(results, tmp_path / "full", seconds=1.0, normal_rows=[])
    scripts = {p.name: p.stat().st_size for p in (full.parent / "img").glob("*-inspect.js")}
    assert set(scripts) == {"cube-impossible-flat-mitsuba-inspect.js", "renorm-phong-raster-inspect.js"}
    images = sum(p.stat().st_size for p in (full.parent / "img").iterdir()) - sum(scripts.values())
    budget = images + HTML_RESERVE_BYTES + scripts["cube-impossible-flat-mitsuba-inspect.js"] + 1000
    small = write_report(results, tmp_path / "small", seconds=1.0, normal_rows=[], budget=budget)
    html = small.read_text()
    assert sorted(p.name for p in (small.parent / "img").glob("*-inspect.js")) == ["cube-impossible-flat-mitsuba-inspect.js"]
    assert "data-inspect-left-out" in html.split('data-case="renorm/phong/raster"')[1].split(">")[0]
    assert _folder_bytes(small.parent) <= budget


def _card(html: str, case: str) -> str:
    """The HTML of the card of ``case``."""
    start = html.index(f'<div class="card" id=')
    cards = html[start:].split('<div class="card" id=')
    return next(c for c in cards if f'data-case="{case}"' in c.split(">")[0])


def test15_the_cache_is_marked_on_each_card_and_counted_in_the_header(tmp_path, report):
    """What came from the reference cache (``from_cache``, as the JSON and the CLI say it) is on
    each case's card and counted in the header; a case rendered afresh carries no mark."""
    import re
    from dataclasses import replace

    fresh, ref_only, whole = report[1]
    results = [replace(fresh, from_cache=[]), replace(ref_only, from_cache=["reference"]),
               replace(whole, from_cache=["result", "test", "reference"])]
    html = write_report(results, tmp_path / "r", seconds=1.0, normal_rows=[]).read_text()
    line = re.search(r'<p class="muted" id="cache">(.*?)</p>', html, re.S).group(1)
    assert line.startswith("2 of 3 references from the cache · 1 of 3 images under test from the cache · "
                           "1 of 3 cases reused whole"), line
    assert "data-from-cache" not in _card(html, fresh.id)
    assert "from the cache: the reference</span>" in _card(html, ref_only.id)
    assert "from the cache: the whole case" in _card(html, whole.id)
    assert 'data-from-cache="result test reference"' in _card(html, whole.id)
    # nothing from the cache: counted as such
    html = write_report([replace(r, from_cache=[]) for r in report[1]], tmp_path / "n", seconds=1.0,
                        normal_rows=[]).read_text()
    assert re.search(r'id="cache">0 of 3 references from the cache', html) and "data-from-cache" not in html


def test16_a_suite_card_s_inspect_command_runs_with_the_case_s_overrides(tmp_path, report):
    """Given the cases, a card's ``phongref inspect`` command names the scene file and sets the case's
    overrides and shading: run as it reads, it prints the terms of the image the card shows."""
    import re
    import shlex

    from click.testing import CliRunner

    import phongref
    from phongref.cli import main
    from phongref.validate import scene_with_overrides

    cases = load_suite([report[0].parent.parent / "suite.toml"])
    html = write_report(report[1], tmp_path / "r", seconds=1.0, normal_rows=[], cases=cases).read_text()
    card = _card(html, "renorm/phong/raster")
    head = re.search(r'data-inspect-cmd="([^"]*)"', card).group(1)
    tail = re.search(r'data-inspect-tail="([^"]*)"', card).group(1)
    assert 'data-run-where=""' in card
    argv = shlex.split(f"{head} 70 60 {tail}".replace("&#39;", "'").replace("&#34;", '"'))
    assert argv[:2] == ["phongref", "inspect"] and "render.renormalize=false" in argv
    out = CliRunner().invoke(main, argv[1:] + ["--json"])
    assert out.exit_code == 0, out.output
    case = next(c for c in cases if c.id == "renorm/phong/raster")
    want = phongref.inspect(scene_with_overrides(case.scene_file, {**case.overrides, "render.shading": "phong"}), 70, 60)
    got = __import__("json").loads(out.output)
    assert got["triangle"] == want["triangle"] and got["colour"] == pytest.approx(want["colour"], abs=1e-6)
    # every kind of override value is written as --set reads it back (arrays of inline tables, strings)
    from dataclasses import replace

    from phongref.validate import parse_value

    odd = replace(case, overrides={**case.overrides, "objects.0.normals": "face", "lights": [
        {"kind": "point", "position": [0.0, 3.0, -2.0], "diffuse": [0.9, 0.9, 0.9], "falloff": "inverse_square"}]})
    card = _card(write_report(report[1], tmp_path / "o", seconds=1.0, normal_rows=[], cases=[odd]).read_text(),
                 "renorm/phong/raster")
    tail = re.search(r'data-inspect-tail="([^"]*)"', card).group(1).replace("&#39;", "'").replace("&#34;", '"')
    tokens = shlex.split(tail)
    assert dict(parse_pair(t, parse_value) for t in tokens[1::2]) == {**odd.overrides, "render.shading": "phong"}
    assert CliRunner().invoke(main, ["inspect", str(case.scene_file), "70", "60", *tokens]).exit_code == 0
    # without the cases the card says where its command applies
    assert "in the folder of the suite&#39;s scenes" in _card(write_report(
        report[1], tmp_path / "w", seconds=1.0, normal_rows=[]).read_text(), "renorm/phong/raster")


def parse_pair(token: str, parse):
    """``PATH=VALUE`` → (PATH, the value as the CLI reads it)."""
    path, value = token.split("=", 1)
    return path, parse(value)


@pytest.fixture(scope="module")
def candidate_report(tmp_path_factory):
    """A pack of sphere-3 and another renderer's images of it: the pack's own, but its Gouraud
    image given as the Phong one (one failing case); the report written with the cases and files."""
    from phongref.export import export_suite, load_pack, run_candidates

    tmp = tmp_path_factory.mktemp("candidate-report")
    pack, cands = tmp / "pack", tmp / "mine"
    export_suite(pack, only="sphere-3")
    for shading in ("flat", "gouraud", "phong"):
        (cands / "sphere-3").mkdir(parents=True, exist_ok=True)
        src = "gouraud" if shading == "phong" else shading
        shutil.copyfile(pack / "sphere-3" / src / "reference.png", cands / "sphere-3" / f"{shading}.png")
    cases = load_pack(pack)
    results = run_candidates(cases, cands, diagnose=True)
    assert [r.status for r in results] == ["pass", "pass", "fail"], [(r.id, r.verdict) for r in results]
    index = write_report(results, tmp / "out", seconds=1.0, normal_rows=[], title="a check", cases=cases)
    return index, pack, cands


def test17_a_candidate_card_names_the_user_s_files_and_drops_empty_rows(candidate_report):
    import re
    import shlex

    from click.testing import CliRunner

    from phongref.cli import main

    index, pack, cands = candidate_report
    html = index.read_text()
    card = _card(html, "sphere-3/phong")
    # the diagnosis's command names the pack's scene and the user's image, and passes as it reads
    commands = [shlex.split(c.replace("&#39;", "'")) for c in re.findall(r'<code class="reproduce">(.*?)</code>', card)]
    assert commands[0] == ["phongref", "compare", str(pack / "sphere-3" / "phong" / "scene.toml"),
                           str(cands / "sphere-3" / "phong.png"), "--snap-bits", "0", "--set", "render.shading=gouraud"]
    out = CliRunner().invoke(main, commands[0][1:])
    assert out.exit_code == 0 and out.output.splitlines()[-1] == "PASS under --set render.shading=gouraud", out.output
    # no failure line repeats the verdict; no metric row without a value; no literal placeholder
    assert '<li class="fail">' not in card and "FAIL: differs by known conventions: gouraud_for_phong" in card
    rows = re.findall(r"<tr><td>([^<]*)</td><td[^>]*>([^<]*)</td>", html)
    assert rows and all(value.strip() for _, value in rows), [r for r in rows if not r[1].strip()]
    assert "SCENE" not in html and "IMAGE" not in html and "fail FAIL" not in html
    assert "References: the pack's stored images" in html


def test18_clicking_a_candidate_pixel_shows_both_values_as_linear_and_8_bit_codes(browser, candidate_report):
    """The failing candidate's card embeds both images: a click shows the candidate's and the
    reference's linear values and 8-bit sRGB codes (the candidate PNG's own, the pack's reference.png's)
    and their difference; its inspect command runs and prints the reference's colour there."""
    import re
    import shlex

    import numpy as np
    from click.testing import CliRunner
    from PIL import Image

    from phongref.cli import main
    from phongref.imageio import load_image

    index, pack, cands = candidate_report
    mine = np.asarray(Image.open(cands / "sphere-3" / "phong.png").convert("RGB")).astype(int)
    theirs = np.asarray(Image.open(pack / "sphere-3" / "phong" / "reference.png").convert("RGB")).astype(int)
    y, x = np.unravel_index(np.argmax(np.abs(mine - theirs).max(-1)), mine.shape[:2])  # the largest difference
    pg = _open(browser, index)
    card = pg.locator('.card[data-case="sphere-3/phong"]')
    img = card.locator("img.flip")
    img.scroll_into_view_if_needed()
    zoom = int(img.evaluate("i => i.closest('.imgs').dataset.zoom"))
    img.click(position={"x": x * zoom + zoom / 2, "y": y * zoom + zoom / 2})
    pg.wait_for_selector('.card[data-case="sphere-3/phong"] table.values')
    rows = card.locator("table.values tr[data-image]").evaluate_all(
        "rows => rows.map(r => [r.dataset.image, r.querySelector('th').textContent, "
        "r.querySelector('td.linear').textContent, r.querySelector('td.codes').textContent])")
    said = card.locator(".terms code.inspect-cmd").inner_text()
    passing = pg.locator('.card[data-case="sphere-3/flat"]')
    passing.locator("img.flip").scroll_into_view_if_needed()
    passing.locator("img.flip").click(position={"x": zoom / 2, "y": zoom / 2})
    other = passing.locator(".terms").inner_text()
    errors = pg.errors
    pg.close()
    assert errors == []

    def numbers(text):
        return [float(t) for t in re.findall(r"[-+]?\d+(?:\.\d+)?", text)]

    (_, test_name, test_lin, test_codes), (_, ref_name, ref_lin, ref_codes), (_, _, diff_lin, diff_codes) = rows
    assert test_name == "sphere-3/phong.png" and ref_name == "the pack's reference"
    assert numbers(test_codes) == list(mine[y, x]) and numbers(ref_codes) == list(theirs[y, x])
    assert numbers(diff_codes) == list(mine[y, x] - theirs[y, x]) and any(numbers(diff_codes))
    cand = load_image(cands / "sphere-3" / "phong.png")[y, x]
    ref = np.load(pack / "sphere-3" / "phong" / "reference.npy")[y, x]
    assert numbers(test_lin) == pytest.approx(cand, abs=1e-6) and numbers(ref_lin) == pytest.approx(ref, abs=1e-6)
    assert numbers(diff_lin) == pytest.approx(cand - ref, abs=2e-6)
    argv = shlex.split(said)
    assert argv == ["phongref", "inspect", str(pack / "sphere-3" / "phong" / "scene.toml"), str(x), str(y)]
    out = CliRunner().invoke(main, argv[1:] + ["--json"])
    assert out.exit_code == 0, out.output
    assert __import__("json").loads(out.output)["colour"] == pytest.approx(ref, abs=1e-6)
    # a passing card has no values embedded, and says so with its runnable command
    assert "embedded for the cases that did not pass" in other
    assert f"phongref inspect {pack / 'sphere-3' / 'flat' / 'scene.toml'} 0 0" in other


@pytest.mark.slow
def test14_default_report_is_under_30_mb(tmp_path):
    """The whole default suite's report (measured: 16.7 MB, docs/seed.md)."""
    results = run_suite(load_suite(), jobs=2, keep_images=True)
    index = write_report(results, tmp_path / "rep", seconds=1.0)
    assert _folder_bytes(index.parent) < 30e6
    assert all((index.parent / "img" / f"{r.id.replace('/', '-')}-inspect.js").is_file()
               for r in results if r.kind == "demonstration")


def test19_junit_classnames_hold_no_package_separator(tmp_path):
    """A case name with a dot (a sweep's value: real-crease-30.0) is one JUnit class, not a package and a
    class: the classname has the dot as an underscore; the test's name keeps the case id."""
    import xml.etree.ElementTree as ET

    from phongref.report import write_junit
    from phongref.validate import CaseResult

    r = CaseResult(id="real-crease-30.0/phong/pyrender", name="real-crease-30.0", group="real-crease",
                   scene="x.toml", shading="phong", reference="pyrender", threshold={}, reason="")
    r.passed, r.seconds = True, 0.1
    case = ET.parse(write_junit([r], tmp_path / "j.xml")).getroot().find("testcase")
    assert case.get("classname") == "real-crease-30_0" and case.get("name") == "real-crease-30.0/phong/pyrender"


def test20_the_report_says_what_each_number_means(report):
    """A student reading the report meets ssim, within_1lsb_interior, iou...: a glossary (closed by
    default) names each recorded metric's meaning and which way is better (a teacher's trial found none)."""
    import re

    from phongref.metrics import MEANINGS, RECORDED

    html = report[0].read_text()
    glossary = re.search(r'<details id="glossary">(.*?)</details>', html, re.S).group(1)
    assert set(MEANINGS) == set(RECORDED)
    for name in RECORDED:
        assert f"<dt><code>{name}</code></dt>" in glossary
    assert "higher is better" in glossary and "lower is better" in glossary and "interior" in glossary
