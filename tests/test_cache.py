"""The reference cache (issue 30): keys that change with everything that draws the image, hits that
equal a fresh render bit for bit, a bounded folder, and writers that cannot tear an entry."""

from __future__ import annotations

import multiprocessing as mp
import os
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from phongref import cache
from phongref.errors import SceneError
from phongref.scene import Material

from conftest import make_scene

OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n"


def _obj_scene(folder: Path):
    """A quad read from ``folder``/quad.obj, 32×32."""
    from phongref.scene import Camera, Scene, SceneObject

    return Scene(camera=Camera(eye=(0.5, 0.5, 3.0), target=(0.5, 0.5, 0.0), width=32, height=32),
                 lights=make_scene().lights, objects=(SceneObject(mesh="quad.obj", normals="face"),), base_dir=folder)


def test01_the_folder_and_the_bound_come_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("PHONGREF_CACHE_DIR", str(tmp_path / "a"))
    assert cache.directory() == tmp_path / "a"
    monkeypatch.delenv("PHONGREF_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.directory() == tmp_path / "xdg" / "phongref"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.directory() == tmp_path / "home" / ".cache" / "phongref"
    monkeypatch.delenv("PHONGREF_CACHE_SIZE", raising=False)
    assert cache.size_bound() == cache.DEFAULT_BOUND == 2 << 30
    for text, value in (("500M", 500 << 20), ("4G", 4 << 30), ("1234", 1234), ("1.5K", 1536), ("2GiB", 2 << 30)):
        monkeypatch.setenv("PHONGREF_CACHE_SIZE", text)
        assert cache.size_bound() == value, text
    for bad in ("lots", "-1M", "inf"):
        monkeypatch.setenv("PHONGREF_CACHE_SIZE", bad)
        with pytest.raises(SceneError, match="PHONGREF_CACHE_SIZE"):
            cache.size_bound()


def test02_the_key_changes_with_what_draws_the_image_and_nothing_else(tmp_path, monkeypatch):
    (tmp_path / "quad.obj").write_text(OBJ)
    scene = _obj_scene(tmp_path)
    key = cache.image_key(scene, "raster")
    assert key == cache.image_key(replace(scene, name="another name"), "raster")  # the file's name: not drawn
    other = tmp_path / "copy"
    other.mkdir()
    shutil.copy(tmp_path / "quad.obj", other / "quad.obj")
    assert cache.image_key(replace(scene, base_dir=other), "raster") == key  # the same content elsewhere
    # a mesh file edited in place: the same size and modification time, other content
    st = (tmp_path / "quad.obj").stat()
    (tmp_path / "quad.obj").write_text(OBJ.replace("v 1 1 0", "v 1 1 1"))
    os.utime(tmp_path / "quad.obj", ns=(st.st_atime_ns, st.st_mtime_ns))
    assert (tmp_path / "quad.obj").stat().st_size == st.st_size
    assert cache.image_key(scene, "raster") != key
    (tmp_path / "quad.obj").write_text(OBJ)
    assert cache.image_key(scene, "raster") == key
    # a material, a render option, the backend, the device's backend row, a library's version
    obj = scene.objects[0]
    changed = {
        "material": replace(scene, objects=(replace(obj, material=Material(shininess=8.0)),)),
        "render option": scene.with_render(specular="blinn"),
        "shading": scene.with_render(shading="flat"),
        "light": replace(scene, lights=(replace(scene.lights[0], diffuse=(0.5, 0.5, 0.5)),)),
    }
    keys = {what: cache.image_key(s, "raster") for what, s in changed.items()}
    keys["backend"] = cache.image_key(scene, "mitsuba")
    from phongref.backends import BACKENDS

    monkeypatch.setitem(BACKENDS, "raster", replace(BACKENDS["raster"], honours={**BACKENDS["raster"].honours,
                                                                                 "render.ssaa": (1,)}))
    keys["backend row"] = cache.image_key(scene, "raster")
    monkeypatch.undo()
    real = cache.library_versions()
    assert real["drjit"] and real["numpy"]
    monkeypatch.setattr(cache, "library_versions", lambda: {**real, "drjit": "0.0.1"})
    keys["drjit version"] = cache.image_key(scene, "raster")
    assert key not in keys.values() and len(set(keys.values())) == len(keys), keys


def test03_a_mesh_built_in_python_is_keyed_by_its_arrays():
    from phongref.meshes import Mesh
    from phongref.scene import SceneObject

    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    a = make_scene(objects=(SceneObject(mesh=Mesh(V, F), normals="face"),))
    b = make_scene(objects=(SceneObject(mesh=Mesh(V.copy(), F.copy()), normals="face"),))
    V2 = V.copy()
    V2[2, 1] = 1.0 + 1e-12
    c = make_scene(objects=(SceneObject(mesh=Mesh(V2, F), normals="face"),))
    assert cache.image_key(a) == cache.image_key(b) != cache.image_key(c)


def test04_a_hit_is_bit_identical_to_a_fresh_render(reference_cache):
    from phongref.backends import render

    scene = make_scene(camera=None)
    fresh = render(scene)
    image, hit = cache.lookup(scene)
    assert not hit and np.array_equal(image, fresh)
    again, hit = cache.lookup(scene)
    assert hit and again.dtype == fresh.dtype and again.tobytes() == fresh.tobytes()
    assert fresh.max() > 0  # not a blank image
    # (the import graph of phongref's sources is stored once per process beside the images)
    assert cache.info()["entries"].get("image") == 1 and cache.info()["bytes"] >= fresh.nbytes
    with cache.disabled():  # neither read nor written
        before = cache.tally()
        image, hit = cache.lookup(scene.with_render(shading="flat"))
        assert not hit and cache.tally()["off"] == before["off"] + 1
    assert cache.info()["entries"].get("image") == 1
    assert cache.clear() >= 1 and cache.info()["entries"] == {}


def _package_copy(tmp_path, name: str, edit: str | None = None) -> Path:
    """A copy of the package's code in ``tmp_path/name``, with a comment appended to ``edit``."""
    copy = tmp_path / name
    shutil.copytree(Path(cache.__file__).parent, copy,
                    ignore=shutil.ignore_patterns("__pycache__", "validation", "templates"))
    if edit:
        with open(copy / edit, "a") as f:
            f.write("\n# an edit\n")
    return copy


RASTER = ("phongref.backends", "phongref.raster.pipeline")
OPENGL = ("phongref.backends", "phongref.references.opengl")
MITSUBA = ("phongref.backends", "phongref.references.mitsuba")


def test05_an_image_s_key_holds_the_code_its_backend_runs(tmp_path, reference_cache):
    def digests(copy):
        return {name: cache.source_digest(*roots, package=copy)
                for name, roots in (("raster", RASTER), ("opengl", OPENGL), ("mitsuba", MITSUBA))}

    base = digests(_package_copy(tmp_path, "base"))
    assert len(set(base.values())) == 3
    assert digests(_package_copy(tmp_path, "same")) == base  # content, not place or time
    edited = {f: digests(_package_copy(tmp_path, f.replace("/", "-"), f))
              for f in ("raster/pipeline.py", "raster/depth.py", "raster/interpolate.py", "shade.py", "geometry.py",
                        "report.py", "cli.py", "bench.py", "shaders/phong.frag")}
    changed = {f: {b for b in base if d[b] != base[b]} for f, d in edited.items()}
    assert changed["raster/pipeline.py"] == changed["raster/depth.py"] == {"raster"}  # the rasterizer's own stages
    assert changed["raster/interpolate.py"] == {"raster", "mitsuba"}  # its Surface record is Mitsuba's too
    assert changed["shade.py"] == changed["geometry.py"] == {"raster", "opengl", "mitsuba"}
    assert changed["report.py"] == changed["cli.py"] == changed["bench.py"] == set()  # they draw nothing
    assert changed["shaders/phong.frag"] == {"raster", "opengl", "mitsuba"}  # (shaders: every key, to be safe)
    # and image_key uses it: an edit of the rasterizer keys raster images anew, not the others'
    scene = make_scene()
    before = {b: cache.image_key(scene, b) for b in ("raster", "mitsuba", "pyrender")}
    copy = _package_copy(tmp_path, "for-keys", "raster/pipeline.py")
    real = cache.source_digest
    with pytest.MonkeyPatch.context() as m:
        m.setattr(cache, "source_digest", lambda *roots, package=None: real(*roots, package=copy))
        after = {b: cache.image_key(scene, b) for b in before}
    assert after["raster"] != before["raster"]
    assert after["mitsuba"] == before["mitsuba"] and after["pyrender"] == before["pyrender"]


def test06_the_least_recently_used_entries_go_first_within_the_bound(reference_cache, monkeypatch):
    arrays = {f"{i:040x}": np.full((64, 64), i, np.float64) for i in range(6)}  # 32 KiB each
    size = next(iter(arrays.values())).nbytes
    monkeypatch.setenv("PHONGREF_CACHE_SIZE", str(int(4.5 * size)))
    keys = list(arrays)
    for k in keys[:4]:
        cache.store_entry("test", k, {"a": arrays[k]})
    t = 1_000_000_000
    for i, k in enumerate(keys[:4]):  # ages: 0 oldest ... 3 newest
        os.utime(cache.entry_path("test", k, ".npz"), (t + i, t + i))
    assert cache.load_entry("test", keys[0])["a"][0, 0] == 0  # a use: 0 becomes the newest
    cache.store_entry("test", keys[4], {"a": arrays[keys[4]]})
    cache.store_entry("test", keys[5], {"a": arrays[keys[5]]})
    kept = {k for k in keys if cache.entry_path("test", k, ".npz").exists()}
    assert kept == {keys[0], keys[3], keys[4], keys[5]}  # 1 and 2 were the least recently used
    assert cache.info()["bytes"] <= 4.5 * size


def test07_a_damaged_entry_is_a_miss_and_is_removed(reference_cache):
    scene = make_scene()
    image, _ = cache.lookup(scene)
    path = cache.entry_path("image", cache.image_key(scene), ".npy")
    path.write_bytes(path.read_bytes()[:100])  # cut short
    again, hit = cache.lookup(scene)
    assert not hit and np.array_equal(again, image) and path.stat().st_size > 100  # rendered and stored again


def test08_stored_entries_keep_nested_records_and_arrays(reference_cache):
    value = {"a": 1.5, "b": [1, "x", None], "c": {"d": np.arange(3.0), "e": {"f": np.zeros((2, 2), np.uint32)}},
             "nan": float("nan")}
    assert cache.load_entry("test", "ab" * 20) is None
    cache.store_entry("test", "ab" * 20, value)
    back = cache.load_entry("test", "ab" * 20)
    assert back["a"] == 1.5 and back["b"] == [1, "x", None] and np.isnan(back["nan"])
    assert np.array_equal(back["c"]["d"], np.arange(3.0)) and back["c"]["e"]["f"].dtype == np.uint32


def _writer(args):
    folder, seed = args
    os.environ["PHONGREF_CACHE_DIR"] = folder
    os.environ.pop("PHONGREF_NO_CACHE", None)
    os.environ["PHONGREF_CACHE_SIZE"] = str(6 * 200_000)  # evictions race the writes
    bad = 0
    for i in range(40):
        k = (seed + i) % 10
        key = f"{k:040x}"
        want = np.full(25_000, k, np.float64)  # 200 kB
        if i % 2:
            cache.store_entry("race", key, {"v": want, "k": k})
        got = cache.load_entry("race", key)
        if got is not None and not (got["k"] == k and np.array_equal(got["v"], want)):
            bad += 1
    return bad


def test09_concurrent_writers_never_leave_a_torn_entry(tmp_path):
    folder = str(tmp_path / "shared")
    with mp.get_context("spawn").Pool(4) as pool:
        bad = pool.map(_writer, [(folder, s) for s in range(4)])
    assert bad == [0, 0, 0, 0]
    files = [p for p in Path(folder).rglob("*") if p.is_file()]
    assert files and not [p for p in files if p.name.endswith(".tmp")]  # something was written, nothing left half
    assert sum(p.stat().st_size for p in files) <= 6 * 200_000 + 4 * 200_500  # within the bound (+ one in flight each)


SUITE = """
[[cases]]
name = "small-sphere"
scene = "scenes/sphere.toml"
shadings = ["phong"]
references = ["{reference}"]
{extra}
"""


def _suite(tmp_path, reference: str, extra: str = "") -> Path:
    from phongref.validate import DEFAULT_SUITE

    (tmp_path / "scenes").mkdir(exist_ok=True)
    text = (DEFAULT_SUITE.parent / "scenes" / "sphere.toml").read_text()
    (tmp_path / "scenes" / "sphere.toml").write_text(text.replace("width = 160", "width = 48")
                                                     .replace("height = 160", "height = 48"))
    path = tmp_path / f"suite-{reference}.toml"
    path.write_text(SUITE.format(reference=reference, extra=extra))
    return path


def test10_validate_reuses_an_unchanged_case_and_after_a_raster_edit_only_the_references(tmp_path, reference_cache,
                                                                                       monkeypatch):
    from phongref.validate import load_suite, run_suite

    cases = load_suite([_suite(tmp_path, "truth")])
    assert len(cases) == 1
    first = run_suite(cases, keep_images=True)[0]
    assert first.passed and first.from_cache == [] and first.ssim > 0.9 and first.images["test"].max() > 0
    second = run_suite(cases, keep_images=True)[0]
    assert second.from_cache == ["result", "test", "reference"]
    assert {k: v for k, v in second.as_json().items() if k not in ("seconds", "from_cache")} == \
        {k: v for k, v in first.as_json().items() if k not in ("seconds", "from_cache")}
    assert all(np.array_equal(second.images[k], first.images[k]) for k in ("test", "reference", "error", "ssim"))
    # phongref's rasterizer edited (a copy of the package, its pipeline.py changed, stands for this
    # one): the image under test is drawn again and the case measured again, the reference is reused
    real = cache.source_digest
    copies = {"as is": _package_copy(tmp_path, "as-is"), "edited": _package_copy(tmp_path, "edited", "raster/pipeline.py")}
    results = {}
    for name, copy in copies.items():
        monkeypatch.setattr(cache, "source_digest", lambda *roots, package=None, copy=copy: real(*roots, package=copy))
        results[name] = run_suite(cases, keep_images=True)[0]
    assert results["as is"].from_cache == ["result", "test", "reference"]  # the copy's code is the package's
    assert results["edited"].from_cache == ["reference"] and results["edited"].ssim == first.ssim
    monkeypatch.setattr(cache, "source_digest", real)
    with cache.disabled():
        assert run_suite(cases, keep_images=False)[0].from_cache == []


def test11_the_command_line_says_what_came_from_the_cache(tmp_path, reference_cache):
    import json

    from click.testing import CliRunner

    from phongref.cli import main

    runner = CliRunner()
    suite = _suite(tmp_path, "raster", 'reference_overrides = { "render.ssaa" = 2 }\nthreshold = { ssim = 0.9 }')
    out = []
    for flags in ((), (), ("--no-cache",)):
        r = runner.invoke(main, ["validate", str(suite), "--out", str(tmp_path / "rep"), "--json",
                                 str(tmp_path / "r.json"), *flags])
        assert r.exit_code == 0, r.output
        out.append((r.output, json.loads((tmp_path / "r.json").read_text())["cases"][0]["from_cache"]))
    assert "cache: 0 of 1 cases unchanged" in out[0][0] and out[0][1] == []
    assert "cache: 1 of 1 cases unchanged (reused); references from the cache 1 of 1" in out[1][0]
    assert out[1][1] == ["result", "test", "reference"] and out[2][1] == []
    # compare: its reference is the image validate drew under test (the same scene, raster), then its own
    scene = tmp_path / "scenes" / "sphere.toml"
    image = tmp_path / "x.png"
    assert runner.invoke(main, ["render", str(scene), "-o", str(image)]).exit_code == 0
    runs = [runner.invoke(main, ["compare", str(scene), str(image), "--json", str(tmp_path / f"c{i}.json"), *flags])
            for i, flags in enumerate(((), (), ("--no-cache",)))]
    assert [r.exit_code for r in runs] == [0, 0, 0], [r.output for r in runs]
    shown = ["against raster (from the cache)" in r.output for r in runs]
    recorded = [json.loads((tmp_path / f"c{i}.json").read_text())["reference_from_cache"] for i in range(3)]
    assert shown == recorded == [True, True, False]
    r = runner.invoke(main, ["cache", "info"])
    assert r.exit_code == 0 and str(reference_cache) in r.output and "image" in r.output and "case" in r.output
    r = runner.invoke(main, ["cache", "clear"])
    assert r.exit_code == 0 and "removed" in r.output and cache.info()["entries"] == {}
    # a failing image's diagnosis looks the reference up again: the first run's reference is still a render
    from phongref.imageio import read_image, save_png

    flipped = tmp_path / "flipped.png"
    save_png(read_image(image).pixels[::-1], flipped)
    runs = [runner.invoke(main, ["compare", str(scene), str(flipped), "--json", str(tmp_path / f"f{i}.json")])
            for i in range(2)]
    assert [r.exit_code for r in runs] == [1, 1] and all("explains" in r.output for r in runs), [r.output for r in runs]
    shown = ["against raster (from the cache)" in r.output for r in runs]
    recorded = [json.loads((tmp_path / f"f{i}.json").read_text())["reference_from_cache"] for i in range(2)]
    assert shown == recorded == [False, True]
    r = runner.invoke(main, ["cache"])  # alone: its help, not a usage error
    assert r.exit_code == 0 and "info" in r.output and "clear" in r.output, r.output


def test12_a_file_made_from_unchanged_inputs_is_written_from_the_cache(tmp_path, reference_cache):
    calls = []

    def make(path):
        calls.append(path)
        path.write_bytes(b"png bytes " + str(len(calls)).encode())
        return path

    image = np.arange(12.0).reshape(2, 2, 3)
    a = cache.produce(tmp_path / "a.png", {"inputs": [image]}, make, code=("phongref.report",))
    b = cache.produce(tmp_path / "b.png", {"inputs": [image.copy()]}, make, code=("phongref.report",))
    assert len(calls) == 1 and a.read_bytes() == b.read_bytes() == b"png bytes 1"  # the same inputs: written, not made
    c = cache.produce(tmp_path / "c.png", {"inputs": [image + 1]}, make, code=("phongref.report",))
    assert len(calls) == 2 and c.read_bytes() == b"png bytes 2"
    assert cache.produce(tmp_path / "d.png", {"inputs": []}, lambda p: None) is None  # no file: nothing stored
    with cache.disabled():
        cache.produce(tmp_path / "e.png", {"inputs": [image]}, make, code=("phongref.report",))
    assert len(calls) == 3


def test13_a_cached_coverage_mask_is_the_backends_own(reference_cache):
    """Through the cache, a backend that draws no Phong (OpenGL's fixed function) gets its coverage
    scene in Gouraud, as :func:`phongref.references.coverage_mask` makes it (the cached path once
    asked gl-fixed for Phong: the suite's peer-gl-fixed Gouraud cases were errors); the mask equals
    the uncached one, covers pixels, and a second call hits."""
    pytest.importorskip("OpenGL")
    from phongref.profiles import apply_profile
    from phongref.references import coverage_mask

    scene = apply_profile(make_scene(shading="gouraud"), "gl-fixed")
    mask, hit = cache.coverage_mask(scene, "gl-fixed")
    assert not hit and mask.any() and np.array_equal(mask, coverage_mask(scene, "gl-fixed"))
    again, hit = cache.coverage_mask(scene, "gl-fixed")
    assert hit and np.array_equal(again, mask)
