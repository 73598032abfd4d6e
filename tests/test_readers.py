"""Mesh reading at numpy speed (issue 22): the readers against trimesh, generated meshes written and
read back (Hypothesis), the list layouts a binary PLY can take, malformed files, the winding and
closed-mesh checks against trimesh, caches, progress lines and the scan case's mesh."""

from __future__ import annotations

import re
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import phongref
from phongref import SceneError
from phongref.bench import write_scan
from phongref.meshes import Mesh, load_mesh_file, orient_outward, topology, triangulate, winding

REPO = Path(phongref.__file__).parent / "validation" / "meshes"
REPO_MESHES = sorted(p.name for p in REPO.iterdir() if p.suffix in (".obj", ".ply", ".off"))


def soup(V, F) -> np.ndarray:
    """The triangles as corner positions, each rotated to start at its smallest corner (winding
    kept), sorted: equal for two meshes of the same triangles whatever their vertex numbering."""
    T = np.round(np.asarray(V, dtype=np.float64)[np.asarray(F)], 6)  # [m, 3, 3]
    C = T.reshape(-1, 3)
    rank = np.empty(len(C), dtype=np.int64)
    rank[np.lexsort(C.T[::-1])] = np.arange(len(C))
    first = np.argmin(rank.reshape(-1, 3), axis=1)
    rolled = np.stack([T[np.arange(len(T)), (first + k) % 3] for k in range(3)], axis=1).reshape(len(T), 9)
    return rolled[np.lexsort(rolled.T[::-1])]


@pytest.mark.parametrize("name", REPO_MESHES)
def test01_readers_match_trimesh_on_the_repository_meshes(name):
    """Same triangles with the same winding, and the same positions, as trimesh's loaders."""
    import trimesh

    mesh = load_mesh_file(REPO / name)
    tm = trimesh.load(REPO / name, process=False, force="mesh")
    assert np.array_equal(soup(mesh.vertices, mesh.faces), soup(tm.vertices, tm.faces))
    assert np.array_equal(np.unique(np.round(mesh.vertices, 6), axis=0), np.unique(np.round(tm.vertices, 6), axis=0))


@pytest.mark.parametrize("fmt", ["ply", "obj"])
def test02_generated_scan_files_read_as_trimesh_reads_them(tmp_path, fmt):
    import trimesh

    files = write_scan(tmp_path / "scan", 20_000, (fmt,))
    mesh = load_mesh_file(files[fmt])
    tm = trimesh.load(files[fmt], process=False, force="mesh")
    assert len(mesh.faces) == files["triangles"] and np.array_equal(mesh.faces, tm.faces)
    assert np.array_equal(mesh.vertices, np.asarray(tm.vertices, dtype=np.float64))
    w = winding(mesh)
    assert w.closed and w.disagree == 0 and w.volume > 0  # the scan case is a closed, outward torus


# ---- generated meshes written and read back ----------------------------------------------------

@st.composite
def polygon_meshes(draw):
    n = draw(st.integers(3, 12))
    coords = st.floats(-100, 100, allow_nan=False, width=32)  # float32: what a PLY stores
    V = np.array(draw(st.lists(st.tuples(coords, coords, coords), min_size=n, max_size=n)), dtype=np.float64)
    polygons = draw(st.lists(st.lists(st.integers(0, n - 1), min_size=3, max_size=6), min_size=1, max_size=12))
    return V, polygons


def _write(path: Path, fmt: str, V, polygons, draw_choice) -> None:
    counts = [len(p) for p in polygons]
    if fmt == "obj":
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
        lines += [f"vt 0.5 {k / 10}" for k in range(3)]
        form = draw_choice(["v", "v/vt", "v/vt/vn"])
        if form == "v/vt/vn":
            lines += ["vn 0 0 1"]
        face_lines = []
        for p in polygons:
            corners = []
            for i in p:
                vi = i + 1 if draw_choice([True, False]) else i - len(V)  # negative: counts back
                corners.append(str(vi) if form == "v" else f"{vi}/2" if form == "v/vt" else f"{vi}/-1/1")
            face_lines.append("f " + " ".join(corners))
        path.write_text("\n".join(lines + face_lines) + "\n")
    elif fmt == "off":
        body = [f"{x!r} {y!r} {z!r}" for x, y, z in V.tolist()] + [" ".join(map(str, [len(p), *p])) for p in polygons]
        path.write_text(f"OFF\n# generated\n{len(V)} {len(polygons)} 0\n" + "\n".join(body) + "\n")
    else:
        encoding, count_type, index_type = fmt.split("-")[1:]
        head = (f"ply\nformat {encoding} 1.0\nelement vertex {len(V)}\nproperty float x\nproperty float y\n"
                f"property float z\nelement face {len(polygons)}\nproperty list {count_type} {index_type} "
                "vertex_indices\nend_header\n").encode()
        if encoding == "ascii":
            body = "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in V.astype(np.float32).tolist())
            body += "".join(" ".join(map(str, [len(p), *p])) + "\n" for p in polygons)
            path.write_bytes(head + body.encode())
        else:
            order = "<" if encoding.endswith("little_endian") else ">"
            types = {"uchar": "u1", "int": "i4", "ushort": "u2", "uint": "u4"}
            parts = [V.astype(order + "f4").tobytes()]
            for p, k in zip(polygons, counts):
                parts.append(np.array(k, order + types[count_type]).tobytes()
                             + np.array(p, order + types[index_type]).tobytes())
            path.write_bytes(head + b"".join(parts))


FORMATS = ["obj", "off", "ply-ascii-uchar-int", "ply-binary_little_endian-uchar-int",
           "ply-binary_big_endian-int-uint", "ply-binary_little_endian-ushort-ushort"]


@settings(max_examples=40, deadline=None)
@given(polygon_meshes(), st.sampled_from(FORMATS), st.data())
def test03_generated_meshes_written_in_every_format_read_back_equal(mesh, fmt, data):
    V, polygons = mesh
    counts = np.array([len(p) for p in polygons])
    faces, polygon = triangulate(np.concatenate(polygons), counts)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / ("m." + fmt.split("-")[0])
        _write(path, fmt, V, polygons, lambda options: data.draw(st.sampled_from(options)))
        got = load_mesh_file(path)
    expected = V.astype(np.float32).astype(np.float64) if fmt.startswith("ply") else V
    # the same triangles in the same order, fanned from each polygon's first corner
    assert np.array_equal(got.vertices[got.faces], expected[faces])
    assert (got.face_polygon is None) == bool((counts == 3).all())
    if got.face_polygon is not None:
        assert np.array_equal(got.face_polygon, polygon)
    if fmt != "obj":  # OBJ keeps one vertex per distinct corner (unused ones go); the others every vertex
        assert np.array_equal(got.vertices, expected) and np.array_equal(got.faces, faces)


def test04_binary_ply_lists_in_runs_and_mixed_lengths(tmp_path):
    """Every layout path of the binary reader: long runs of one length (viewed with a structured
    dtype, windows doubling), lengths changing every item (walked), and runs between; scalars
    before and after the list."""
    rng = np.random.default_rng(4)
    k = np.concatenate([np.full(9000, 3), 3 + np.arange(3000) % 2, np.repeat(rng.integers(3, 7, 60), 50),
                        np.full(5000, 4)])
    n = 50
    polygons = [rng.integers(0, n, c) for c in k]
    V = rng.normal(size=(n, 3)).astype(np.float32)
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {len(k)}\nproperty uchar flags\nproperty list uchar int vertex_indices\n"
            "property float quality\nend_header\n").encode()
    items = b"".join(b"\x07" + np.array(len(p), "u1").tobytes() + p.astype("<i4").tobytes()
                     + np.array(0.5, "<f4").tobytes() for p in polygons)
    (tmp_path / "m.ply").write_bytes(head + V.tobytes() + items)
    got = load_mesh_file(tmp_path / "m.ply")
    faces, polygon = triangulate(np.concatenate(polygons), k)
    assert np.array_equal(got.faces, faces) and np.array_equal(got.face_polygon, polygon)
    assert np.array_equal(got.vertices, V.astype(np.float64))


@pytest.mark.parametrize("name, text, message", [
    ("a.obj", "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", r"line 2: 'v 1 0' holds a vertex that is not three numbers"),
    ("b.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n# c\nf 1 x 3\n", r"line 5: face corner 'x' is not a vertex index"),
    ("c.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 \\\n 9\n", r"refers to vertex 9, but the file has 3"),
    ("d.off", "OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n", r"line 4: '1 0' holds a vertex that is not 3 numbers"),
    ("e.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", r"line 6: '4 0 1 2' is not a face"),
    ("f.off", "OFF\n3 1 0\n0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n", r"line 4: 'zero' is not a number"),
    ("g.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
              "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 two\n",
     r"line 13: 'two' is not a number"),
    ("h.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty floaty x\nend_header\n",
     r"header line 4: 'property floaty x' is not a property"),
    ("i.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
              "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
     r"ends inside element 'face': the header promises 2 items, 1 are complete"),
])
def test05_malformed_files_raise_one_scene_error_naming_the_line(tmp_path, name, text, message):
    (tmp_path / name).write_text(text)
    with pytest.raises(SceneError, match=message):
        load_mesh_file(tmp_path / name)


def test06_truncated_binary_ply_names_the_element(tmp_path):
    files = write_scan(tmp_path / "s", 2000, ("ply",))
    data = files["ply"].read_bytes()
    files["ply"].write_bytes(data[:-7])
    with pytest.raises(SceneError, match=r"ends inside element 'face': the header promises \d+ items"):
        load_mesh_file(files["ply"])


# ---- checks ------------------------------------------------------------------------------------

def _trimesh_winding(mesh):
    """The measurement the checks made before issue 22, with trimesh's graph tools."""
    import trimesh

    from phongref.normals import weld

    ids = weld(mesh.vertices)
    P = np.zeros((int(ids.max()) + 1, 3))
    P[ids] = mesh.vertices
    tm = trimesh.Trimesh(P, ids[mesh.faces], process=False, validate=False)
    fixed = tm.copy()
    trimesh.repair.fix_winding(fixed)
    before, after = np.asarray(tm.faces), np.asarray(fixed.faces)
    same = np.zeros(len(before), dtype=bool)
    for r in range(3):
        same |= (np.roll(before, r, axis=1) == after).all(axis=1)
    disagree = 0
    if (~same).any():
        labels = trimesh.graph.connected_component_labels(tm.face_adjacency, node_count=len(tm.faces))
        size = np.bincount(labels)
        flip = np.bincount(labels, weights=(~same).astype(float)).astype(np.int64)
        disagree = int(np.minimum(flip, size - flip).sum())
    return disagree, bool(tm.is_watertight)


@pytest.mark.parametrize("name", ["cow.obj", "homer.obj", "cube_shared.ply", "alligator.obj"])
def test07_winding_and_closed_checks_agree_with_trimesh(name):
    base = load_mesh_file(REPO / name)
    rng = np.random.default_rng(7)
    F = base.faces.copy()
    flip = rng.random(len(F)) < 0.1
    F[flip] = F[flip][:, ::-1]
    for mesh in (base, Mesh(base.vertices, F), Mesh(base.vertices, base.faces[:, ::-1].copy()),
                 Mesh(base.vertices, F[rng.random(len(F)) > 0.05])):
        w = winding(mesh)
        assert (w.disagree, w.closed) == _trimesh_winding(mesh)
        fixed = winding(orient_outward(mesh))
        assert fixed.disagree == 0 and (fixed.volume > 0 or not fixed.closed or fixed.volume == 0)


def test08_a_mesh_is_welded_and_checked_once_and_the_normals_reuse_its_weld(tmp_path, monkeypatch):
    import phongref.meshes.orientation as wmod
    import phongref.normals as nmod

    calls = {"n": 0}
    original = nmod.weld

    def counting(V):
        calls["n"] += 1
        return original(V)

    for module in (wmod, nmod):  # the check's weld and the normals' own: one of them, once
        monkeypatch.setattr(module, "weld", counting)
    files = write_scan(tmp_path / "s", 3000, ("ply",))
    scene = phongref.scene_from_dict({"camera": {"width": 32, "height": 32}, "lights": [{"position": [0, 3, 3]}],
                                      "objects": [{"mesh": str(files["ply"])}]})
    mesh = phongref.geometry.object_mesh(scene.objects[0], scene.base_dir, "objects[0]")
    assert winding(mesh) is winding(mesh) and topology(mesh) is topology(mesh)
    phongref.render(scene)
    assert calls["n"] == 1  # the load's winding check welded; the normals took its weld


def test09_prepare_after_render_and_a_second_renderer_share_the_geometry(assemble_calls, tmp_path):
    from phongref.backends import clear_cache

    clear_cache()
    files = write_scan(tmp_path / "s", 2000, ("obj",))
    scene = phongref.scene_from_dict({"camera": {"width": 32, "height": 32}, "lights": [{"position": [0, 3, 3]}],
                                      "objects": [{"mesh": str(files["obj"])}]})
    a = phongref.render(scene)
    with phongref.prepare(scene) as r1, phongref.prepare(scene) as r2:
        b, c = r1.render(), r2.render()
    assert assemble_calls["n"] == 1 and a.tobytes() == b.tobytes() == c.tobytes()


# ---- progress and the scan case ----------------------------------------------------------------

def test10_slow_steps_are_announced_on_stderr_only_when_progress_is_on(monkeypatch, capsys):
    from phongref import progress

    monkeypatch.setattr(progress, "SLOW_S", 0.01)
    monkeypatch.setenv("PHONGREF_PROGRESS", "1")
    with progress.step("read", "big.ply (100 MB)"):
        time.sleep(0.1)
    with progress.step("checks", "fast"):
        pass
    err = capsys.readouterr().err
    assert "phongref: read big.ply (100 MB)…" in err and re.search(r"… \d+\.\d s", err) and "fast" not in err
    assert progress.timings()[-2][0] == "read" and progress.timings()[-2][1] >= 0.1
    monkeypatch.setenv("PHONGREF_PROGRESS", "0")
    with progress.step("read", "quiet"):
        time.sleep(0.05)
    assert capsys.readouterr().err == ""


def test11_scan_mesh_is_a_closed_torus_of_the_asked_size_in_both_formats(tmp_path):
    files = write_scan(tmp_path / "s", 10_000)
    assert abs(files["triangles"] - 10_000) < 200
    ply, obj = load_mesh_file(files["ply"]), load_mesh_file(files["obj"])
    assert np.array_equal(ply.faces, obj.faces) and np.allclose(ply.vertices, obj.vertices, atol=1e-7)
    assert ply.face_polygon is None and obj.face_polygon is None


def test12_scan_case_runs_both_sides_in_fresh_processes():
    """The bench's scan case end to end at a small size (its child scripts are strings: an import
    they name that moved is found here, not by the layer test)."""
    from phongref.bench import scan_first_image

    out = scan_first_image(2000, size=64, formats=("ply",))
    row = out["rows"][0]
    assert row["phongref"]["covered"] > 0.05 and abs(row["phongref"]["covered"] - row["anchor"]["covered"]) < 0.05
    assert row["time_ratio"] > 0 and row["memory_ratio"] > 0


@pytest.mark.parametrize("length", ["nan", "inf", "2.5", "-1"])
@pytest.mark.parametrize("where", ["first", "later"])
def test13_an_ascii_ply_list_length_that_is_not_a_count(tmp_path, length, where):
    """A face's list length that is no count (nan, inf, fractional, negative), first or after a
    run of good faces: one SceneError naming the element, not a cast's ValueError."""
    faces = ["3 0 1 2"] * 3
    faces[0 if where == "first" else 2] = f"{length} 0 1 2"
    text = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 3\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
            + "\n".join(faces) + "\n")
    (tmp_path / "m.ply").write_text(text)
    with pytest.raises(SceneError, match="element 'face'") as err:
        load_mesh_file(tmp_path / "m.ply")
    assert "ValueError" not in str(err.value) and "OverflowError" not in str(err.value)
