"""The benchmark machinery (correctness only: no timing is asserted)."""

from __future__ import annotations

import pytest

from phongref import SceneError
from phongref.bench import fastest_within, pareto, parse_budget, sphere_scene, time_frames, trade_study


def test01_pareto_and_budget_closed_form():
    rows = [{"ms": 1, "flip": 0.5, "ssim": 0.8}, {"ms": 2, "flip": 0.1, "ssim": 0.95},
            {"ms": 3, "flip": 0.2, "ssim": 0.9}, {"ms": 4, "flip": 0.01, "ssim": 0.999}]
    assert [r["ms"] for r in pareto(rows)] == [1, 2, 4]
    assert fastest_within(rows, "ssim", 0.95)["ms"] == 2
    assert fastest_within(rows, "flip", 0.05)["ms"] == 4
    assert fastest_within(rows, "ssim", 0.9999) is None
    assert parse_budget("SSIM=0.99") == ("ssim", 0.99)
    with pytest.raises(SceneError, match="--budget"):
        parse_budget("speed=fast")


def test02_every_backend_times_and_renders_the_same_scene():
    scene = sphere_scene(2, 48)
    images = {}
    for backend in ("raster", "pyrender", "mitsuba"):
        first, warm, img = time_frames(scene, backend, runs=2)
        assert first > 0 and warm > 0 and img.shape == (48, 48, 3)
        images[backend] = img
    assert abs(images["raster"] - images["pyrender"]).max() < 0.05


def test03_trade_study_measures_error_against_truth():
    rows = trade_study(subdivisions=(1, 3), ssaa=(1,), precisions=("single",), backends=("raster",), size=48, runs=1)
    assert len(rows) == 12 and {r["surface"] for r in rows} == {"sphere", "torus"}
    by = {(r["shading"], r["subdivisions"]): r for r in rows if r["surface"] == "sphere"}
    # finer tessellation is closer to the exact sphere, and Phong beats flat
    assert by[("phong", 3)]["flip"] < by[("phong", 1)]["flip"]
    assert by[("phong", 3)]["flip"] < by[("flat", 3)]["flip"]
    torus = {(r["shading"], r["subdivisions"]): r for r in rows if r["surface"] == "torus"}
    assert torus[("phong", 3)]["flip"] < torus[("phong", 1)]["flip"] and torus[("phong", 3)]["triangles"] == 2 * 32 * 64


def test04_grid_cell_is_a_row_with_lean_anchors_that_draw_the_same_image():
    import json

    from phongref.bench import STAGES, CellResult, grid_cell, lean_anchors

    cell = grid_cell((2, 128, 1, False))
    assert isinstance(cell, CellResult) and cell.error is None
    assert set(cell.lean_ms) == set(lean_anchors()) == {"lean-pyrender", "lean-mitsuba"}
    assert cell.lean_ok, cell.lean_ssim  # same image as raster, SSIM ≥ 0.999 (blank frames would not be)
    assert cell.prepared_ms > 0 and cell.public_ms > 0 and cell.ratio > 0 and cell.public_ratio > 0
    assert cell.kernels_per_frame > 5 and cell.compiled_in_warm_frame == 0
    assert cell.transfers_per_frame > 0  # the frame's constants are one-value uploads, counted apart
    assert set(cell.stage_ms) <= set(STAGES) and {"depth", "shade", "resolve"} <= set(cell.stage_ms)
    assert sum(cell.stage_kernels.values()) > 5
    row = json.loads(json.dumps(cell.as_json()))
    assert row["triangles"] == 320 and row["fastest_lean"] in cell.lean_ms
    # the machine's floor beside the ratio: the frame's operations ÷ (cores × SIMD width × clock)
    assert cell.lane_ops > 128 * 128 and 0 < cell.floor_ms < cell.prepared_ms
    assert row["floor_ratio"] == pytest.approx(cell.floor_ms / cell.lean_ms[cell.fastest_lean])


def test05_startup_measures_a_whole_process_with_its_import_profile():
    from phongref.bench import startup

    st = startup(runs=1)
    assert 0 < st["min_s"] <= st["median_s"] and st["imports_s"] > 0  # (the profile is a run of its own)
    modules = [d["module"] for d in st["slowest_imports"]]
    assert "phongref" in modules and "trimesh" not in modules and "mitsuba" not in modules


def test06_compare_startup_pairs_compare_with_a_bare_start_with_and_without_bytecode_writing():
    from phongref.bench import compare_startup

    cs = compare_startup(runs=1, size=64)
    assert [r["dont_write_bytecode"] for r in cs["rows"]] == [False, True]
    for r in cs["rows"]:
        assert r["bare_s"] > 0 and r["cached_s"] > 0 and r["uncached_s"] > 0
        assert r["cached_ratio"] == r["cached_s"] / r["bare_s"] and r["uncached_ratio"] == r["uncached_s"] / r["bare_s"]


def test07_frame_floor_closed_form():
    """A compiled kernel counts lanes × operations, any other pass one operation per element, over
    cores × SIMD width × clock."""
    import drjit as dr

    from phongref.bench import frame_floor

    history = [{"type": dr.KernelType.JIT, "size": 1000, "operation_count": 50},
               {"type": dr.KernelType.BlockPrefixReduce, "size": 400},
               {"type": dr.KernelType.Memset, "size": 100, "operation_count": 0}]
    ops, ms = frame_floor(history, cores=2, width=8, ghz=2.5)
    assert ops == 50_500 and ms == pytest.approx(1000 * 50_500 / (2 * 8 * 2.5e9))


def test08_machine_names_the_simd_width_dr_jit_compiles_for():
    """The width read from a Dr.Jit kernel's LLVM IR is the one the CPU's flags imply (AVX-512 16, AVX
    8, else 4), and the clock is the kernel's report."""
    import re
    from pathlib import Path

    from phongref.bench import llvm_vector_width, machine

    width, how = llvm_vector_width()
    assert how == "LLVM IR of a Dr.Jit kernel"
    flags = Path("/proc/cpuinfo").read_text()
    assert width == (16 if re.search(r"\bavx512f\b", flags) else 8 if re.search(r"\bavx\b", flags) else 4)
    m = machine()
    assert m["simd_width"] == width and m["clock_ghz"] > 0.1 and m["cpus"] >= 1


def test09_the_bench_page_renders_the_sections_a_run_measured(tmp_path):
    """The page's template takes only names it is given (an undefined one is an error): a run that
    measured nothing but its machine (``--scan-only --scan-triangles 0``) and one with a failed grid
    cell and a budget without an answer both render, and bench.json holds the run as measured."""
    import json

    from phongref.bench import write_bench_report

    bare = {"quick": True, "runs": 3, "device": "cpu", "machine": {"cpus": 2, "python": "3", "drjit": "1"}}
    index = write_bench_report(bare, tmp_path / "bare")
    assert "Speed grid" in index.read_text() and "Scan-sized mesh" not in index.read_text()
    assert json.loads((tmp_path / "bare" / "bench.json").read_text()) == bare
    failed = {**bare, "grid": [{"triangles": 80, "size": 64, "error": "no device"}],
              "budget": {"metric": "ssim", "bound": 0.99, "per_surface": {"sphere": None}}}
    html = write_bench_report(failed, tmp_path / "failed").read_text()
    assert "no device" in html and "sphere: no setting meets it" in html
