"""The speed/accuracy trade for any scene (correctness only: no timing is asserted)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

import phongref
from phongref import Camera, Light, Scene, SceneError, SceneObject, load_scene
from phongref.bench import fastest_within, pareto, sphere_scene, trade_study
from phongref.cli import main
from phongref.meshes import load_mesh_file
from phongref.references import coverage_mask
from phongref.trade import SILHOUETTE_TOLERANCE, Level, front_steps, has_truth, levels_of, trade

COW = Path(__file__).resolve().parents[1] / "validation" / "scenes" / "real_cow.toml"
SETTING = ("backend", "shading", "triangles", "ssaa", "precision")
ERRORS = ("ssim", "flip", "max_abs", "max_abs_interior", "max_abs_silhouette", "silhouette_pixels")


def blob_file(path, subdivisions: int = 3):
    """A closed, non-convex, non-spherical mesh file (an icosphere with bumps, stretched): no exact surface."""
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    V = m.vertices
    V = V * (1 + 0.18 * np.sin(3 * V[:, 0]) * np.cos(2 * V[:, 1]) + 0.1 * V[:, 2] ** 2)[:, None] * [1.3, 0.8, 1.0]
    trimesh.Trimesh(V, m.faces, process=False).export(path)
    return path


def mesh_scene(path, size: int = 64, normals: str = "angle") -> Scene:
    return Scene(camera=Camera(eye=(0.5, 1.0, 4.5), fov_y=45.0, width=size, height=size),
                 lights=(Light(kind="point", position=(3.0, 4.0, 6.0), ambient=(0.15, 0.15, 0.15)),),
                 objects=(SceneObject(mesh=str(path), normals=normals),), name="blob")


def cow(size: int) -> Scene:
    """The real mesh (validation/meshes/cow.obj, 5 804 triangles, no file normals) at ``size``²."""
    scene = load_scene(COW)
    return replace(scene, camera=replace(scene.camera, width=size, height=size))


def key(row):
    return tuple(row[k] for k in SETTING)


def test01_levels_of_generators_follow_their_own_parameters():
    levels = levels_of(sphere_scene(3, 32), 3)
    assert [lv.label for lv in levels] == ["subdivisions 3", "subdivisions 2", "subdivisions 1"]
    assert [lv.triangles for lv in levels] == [20 * 4 ** 3, 20 * 4 ** 2, 20 * 4]
    torus = levels_of(sphere_scene(3, 32, surface="torus"), 2)  # rows 32, cols 64
    assert [lv.label for lv in torus] == ["rows 32, cols 64", "rows 16, cols 32"]
    assert torus[1].triangles == 2 * 16 * 32
    # one level per distinct mesh: an icosphere stops at subdivisions 0, a cube never coarsens
    assert len(levels_of(sphere_scene(1, 32), 5)) == 2
    cube = replace(sphere_scene(1, 32), objects=(SceneObject(mesh={"generator": "cube"}, normals="face"),))
    assert [lv.label for lv in levels_of(cube, 3)] == ["cube"]
    assert Level.of(sphere_scene(2, 32)).label == "subdivisions 2"
    # objects refine together; one that cannot coarsen further stays at its coarsest
    two = replace(cube, objects=(SceneObject(mesh={"generator": "icosphere", "subdivisions": 1}, normals="analytic"),
                                 SceneObject(mesh={"generator": "torus", "rows": 16, "cols": 32})))
    levels = levels_of(two, 3)
    assert [lv.objects[0].mesh["subdivisions"] for lv in levels] == [1, 0, 0]
    assert [lv.objects[1].mesh["rows"] for lv in levels] == [16, 8, 4]
    assert levels[2].label == "subdivisions 0; rows 4, cols 8" and levels[2].triangles == 20 + 2 * 4 * 8


def test02_levels_of_a_mesh_file_are_decimations(tmp_path):
    path = blob_file(tmp_path / "blob.ply")
    levels = levels_of(mesh_scene(path), 4)
    faces = len(load_mesh_file(path).faces)
    assert levels[0].triangles == faces and levels[0].objects[0].mesh == str(path)
    for i, lv in enumerate(levels[1:], start=1):
        assert lv.label == f"1/{2 ** i} of the faces"
        assert abs(lv.triangles - faces / 2 ** i) <= 0.05 * faces / 2 ** i
        mesh = lv.objects[0].mesh
        assert trimesh.Trimesh(mesh.vertices, mesh.faces).is_watertight  # decimation keeps it closed
    # file normals travel to the decimated vertices (here: the sphere's own radial normals, stretched away)
    V = load_mesh_file(path).vertices
    normals = V / np.linalg.norm(V, axis=1, keepdims=True)
    trimesh.Trimesh(V, load_mesh_file(path).faces, vertex_normals=normals, process=False).export(tmp_path / "n.ply")
    lv = levels_of(mesh_scene(tmp_path / "n.ply", normals="file"), 2)[1]
    mesh = lv.objects[0].mesh
    assert mesh.normals is not None and mesh.normals.shape == mesh.vertices.shape
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)


def test03_front_steps_closed_form():
    front = [{"ms": 1.0, "flip": 0.4}, {"ms": 2.0, "flip": 0.1}, {"ms": 6.0, "flip": 0.0}]
    steps = front_steps(front)
    assert steps[0] == {"ms_more": 1.0, "time_ratio": 2.0, "flip_less": pytest.approx(0.3),
                        "error_ratio": pytest.approx(4.0), "ms_per_error": pytest.approx(1 / 0.3)}
    assert steps[1]["time_ratio"] == 3.0 and steps[1]["error_ratio"] is None  # to an error of 0: no finite ratio
    assert steps[2] is None and front_steps([]) == []


def test04_bad_input_names_the_field(tmp_path):
    scene = mesh_scene(blob_file(tmp_path / "blob.ply"))
    assert not has_truth(scene) and has_truth(sphere_scene(1, 32)) and has_truth(sphere_scene(1, 32, surface="torus"))
    for kwargs, field in (({"reference": "truth"}, "reference"), ({"reference": "exact"}, "reference"),
                          ({"ssaa": (0,)}, "ssaa"), ({"shadings": ("toon",)}, "shadings"),
                          ({"precisions": ()}, "precisions"), ({"levels": 0}, "levels"), ({"budget": "speed=1"}, "--budget")):
        with pytest.raises(SceneError) as err:
            trade(scene, runs=1, **kwargs)
        assert err.value.field == field
    away = replace(scene, camera=replace(scene.camera, eye=(0.0, 0.0, 9.0), target=(0.0, 0.0, 20.0)))
    with pytest.raises(SceneError, match="covers no pixel"):  # blank never passes
        trade(away, runs=1, levels=1, shadings=("flat",), ssaa=(1,), precisions=("single",))


def test05_sphere_trade_is_bench_trade_study():
    """One code path: the same settings give the same rows, errors, front and budget answer."""
    bench_rows = trade_study(subdivisions=(1, 2), ssaa=(1, 2), precisions=("single",), backends=("raster",), size=64,
                             runs=1, surfaces=("sphere",))
    result = phongref.trade(sphere_scene(2, 64), levels=2, ssaa=(1, 2), precisions=("single",), runs=1, budget="SSIM=0.95")
    assert result.reference["kind"] == "truth" and not result.reference["self_reference"]
    ours = {key(r): r for r in result.rows}
    theirs = {key(r): r for r in bench_rows}
    assert len(ours) == 12 and ours.keys() == theirs.keys()
    for k, r in ours.items():
        assert {e: r[e] for e in ERRORS} == {e: theirs[k][e] for e in ERRORS}, k  # the same images, bit for bit
        assert theirs[k]["subdivisions"] == {80: 1, 320: 2}[r["triangles"]]
    # timings are measured afresh in each run: with trade's times, bench's front and answer are trade's
    timed = [{**r, "ms": ours[key(r)]["ms"]} for r in bench_rows]
    assert [key(r) for r in pareto(timed)] == [key(r) for r in result.front]
    assert key(fastest_within(timed, "ssim", 0.95)) == key(result.answer)
    # the errors are real: Phong on the finer level beats flat on the coarser, and the answer meets the budget
    assert ours[("raster", "phong", 320, 2, "single")]["flip"] < ours[("raster", "flat", 80, 2, "single")]["flip"]
    assert result.answer["ssim"] >= 0.95 and result.check["matched"]
    # a convex outline: on Phong rows the polygonal silhouette, not the interior, holds max abs
    assert all(r["max_abs_silhouette"] > r["max_abs_interior"] for r in result.rows if r["shading"] == "phong")


@pytest.fixture(scope="module")
def mesh_trade():
    scene = cow(64)
    sweep = dict(levels=3, shadings=("flat", "phong"), ssaa=(1, 2), precisions=("single", "double"), runs=1)
    probe = trade(scene, **sweep)
    bound = float(np.median([r["ssim"] for r in probe.rows]))  # a budget some settings meet and some do not
    return scene, bound, trade(scene, budget=("ssim", bound), **sweep)


def test06_real_mesh_trade_front_and_answer(mesh_trade):
    """validation/meshes/cow.obj against the self-reference: the front, the answer, the check."""
    _, bound, result = mesh_trade
    rows = result.rows
    assert result.reference["kind"] == "best" and result.reference["self_reference"]
    assert result.reference["note"] == "self-reference, not ground truth" and len(rows) == 2 * 3 * 2 * 2
    # the self-reference is the swept Phong/double/finest/highest-SSAA setting: error 0 there, and only there
    ref_rows = [r for r in rows if r["is_reference"]]
    assert len(ref_rows) == 1 and ref_rows[0]["flip"] == 0.0 and ref_rows[0]["ssim"] == pytest.approx(1.0)
    assert all(r["flip"] > 0 for r in rows if not r["is_reference"])
    assert any(r["flip"] > 0.01 for r in rows)  # not a blank comparison
    for p in result.front:  # every front point is non-dominated
        assert not any(r["ms"] <= p["ms"] and r["flip"] <= p["flip"] and (r["ms"] < p["ms"] or r["flip"] < p["flip"])
                       for r in rows)
    for r in rows:  # and every other row is dominated by some front point
        assert r in result.front or any(p["ms"] <= r["ms"] and p["flip"] <= r["flip"] for p in result.front)
    answer = result.answer
    assert answer is not None and answer["ssim"] >= bound
    assert not any(r["ms"] < answer["ms"] and r["ssim"] >= bound for r in rows)  # no faster row meets it
    assert any(r["ssim"] < bound for r in rows)
    assert result.check["matched"] and result.check["max_difference"] <= result.check["tolerance"]
    # the silhouette is counted apart from the interior; together they are the whole image
    assert all(r["max_abs"] == max(r["max_abs_interior"], r["max_abs_silhouette"]) for r in rows)
    assert all(r["silhouette_pixels"] > 0 for r in rows if r["level"] == 2)
    assert len(result.steps) == len(result.front) and result.steps[-1] is None


def test07_decimated_levels_keep_the_silhouette_area():
    """Down to 1/8 of the faces the real mesh's covered pixel count stays within SILHOUETTE_TOLERANCE."""
    scene = cow(96)
    levels = levels_of(scene, 4)
    assert [lv.label for lv in levels[1:]] == ["1/2 of the faces", "1/4 of the faces", "1/8 of the faces"]
    areas = [coverage_mask(replace(scene, objects=lv.objects), "raster").sum() for lv in levels]
    assert areas[0] > 0.1 * 96 * 96
    for area in areas[1:]:
        assert abs(area / areas[0] - 1) <= SILHOUETTE_TOLERANCE
    # the tolerance can fail: decimation far below 1/8 (to about 45 triangles) does change the silhouette
    coarse = levels_of(replace(scene, objects=(replace(scene.objects[0], mesh=levels[3].objects[0].mesh),)), 5)[-1]
    assert coarse.triangles < 100
    assert abs(coverage_mask(replace(scene, objects=coarse.objects), "raster").sum() / areas[0] - 1) > SILHOUETTE_TOLERANCE


def test08_cli_trade_writes_report_and_json(tmp_path):
    text = COW.read_text().replace("width = 160", "width = 48").replace("height = 160", "height = 48")
    (tmp_path / "cow.toml").write_text(text.replace("../meshes/cow.obj", (COW.parents[1] / "meshes" / "cow.obj").as_posix()))
    out, js = tmp_path / "out", tmp_path / "t.json"
    args = ["trade", str(tmp_path / "cow.toml"), "--levels", "2", "--shadings", "flat,phong", "--ssaa", "1",
            "--precisions", "single", "--runs", "1", "--budget", "FLIP=0.5", "--out", str(out), "--json", str(js)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "self-reference" in result.output and "fastest under FLIP=0.5" in result.output
    data = json.loads(js.read_text())
    assert data["reference"]["self_reference"] and len(data["rows"]) == 4 and data["answer"]["flip"] <= 0.5
    html = (out / "index.html").read_text()
    assert "Self-reference, not ground truth" in html and (out / "img" / "trade.png").stat().st_size > 1000
    bad = CliRunner().invoke(main, [*args[:2], "--ssaa", "1,x"])
    assert bad.exit_code == 2 and "--ssaa" in bad.output


def test09_a_mismatched_answer_is_an_error():
    """The check can fail: an answer whose recorded error is not what its setting renders raises CheckError."""
    from phongref.errors import CheckError
    from phongref.trade import check_answer, sweep

    scene = sphere_scene(2, 32)
    rows, _, _, context = sweep(scene, levels_of(scene, 1), shadings=("flat",), ssaa=(1,), precisions=("single",), runs=1)
    assert check_answer(rows[0], context)["max_difference"] == 0.0
    with pytest.raises(CheckError, match="flip"):
        check_answer({**rows[0], "flip": rows[0]["flip"] + 0.01}, context)


def test10_a_scheduler_measures_the_same_errors():
    """--scheduler: the settings run as Dask tasks; everything but the times equals a sequential run."""
    pytest.importorskip("distributed", reason="the 'distributed' extra (make test installs it)")
    scene = sphere_scene(2, 32)
    sweep = dict(levels=2, shadings=("flat", "phong"), ssaa=(1,), precisions=("single",), runs=1)
    here, there = trade(scene, **sweep), trade(scene, scheduler="local:1", budget="SSIM=0.5", **sweep)
    assert [key(r) for r in here.rows] == [key(r) for r in there.rows]
    assert [{e: r[e] for e in ERRORS} for r in here.rows] == [{e: r[e] for e in ERRORS} for r in there.rows]
    assert there.check["matched"]
    with pytest.raises(SceneError, match="--scheduler"):
        trade(scene, scheduler="nowhere", **sweep)
