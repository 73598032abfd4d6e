"""Mesh files as people bring them: polygons, PLY strips, OBJ + MTL materials, winding, warnings."""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest
import trimesh

from phongref import Material, SceneError, SceneWarning, scene_from_dict
from phongref.meshes import Mesh, load_mesh_file, orient_outward, read_mtl, resolve_materials, triangulate, winding
from phongref.normals import face_normals

# a unit cube as six quads, CCW seen from outside; corners 0..7 = (x, y, z) bits
CUBE_V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
CUBE_Q = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def _obj(path, faces, vertices=CUBE_V, extra=""):
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    lines += [extra] if extra else []
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def _outward(mesh):
    centre = mesh.vertices.mean(axis=0)
    tri_centre = mesh.vertices[mesh.faces].mean(axis=1)
    return np.einsum("ij,ij->i", face_normals(mesh.vertices, mesh.faces), tri_centre - centre)


def test01_triangulate_is_a_fan_from_the_first_corner():
    F, poly = triangulate(np.array([5, 6, 7, 8, 9, 1, 2, 3]), np.array([5, 3]))
    assert F.tolist() == [[5, 6, 7], [5, 7, 8], [5, 8, 9], [1, 2, 3]]
    assert poly.tolist() == [0, 0, 0, 1]
    F, poly = triangulate(np.array([0, 1, 2, 3]), np.array([2, 2]))
    assert len(F) == 0 and len(poly) == 0


@pytest.mark.parametrize("kind", ["all-quad", "ngon", "mixed"])
@pytest.mark.parametrize("ext", ["obj", "off", "ply-ascii", "ply-binary"])
def test02_polygon_files(tmp_path, kind, ext):
    if kind == "all-quad":
        V, faces = CUBE_V, CUBE_Q
    elif kind == "ngon":  # a regular pentagon in z = 0 facing +z
        t = 2 * np.pi * np.arange(5) / 5
        V, faces = np.stack([np.cos(t), np.sin(t), 0 * t], 1), [(0, 1, 2, 3, 4)]
    else:  # the cube with one quad split into two triangles
        V, faces = CUBE_V, CUBE_Q[:5] + [(1, 5, 7), (1, 7, 3)]
    if ext == "obj":
        path = _obj(tmp_path / "m.obj", faces, V)
    elif ext == "off":
        path = tmp_path / "m.off"
        path.write_text("OFF\n# comment\n%d %d 0\n" % (len(V), len(faces))
                        + "".join(f"{float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in V)
                        + "".join(f"{len(f)} " + " ".join(map(str, f)) + "\n" for f in faces))
    else:
        head = ("ply\nformat %s 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
                "element face %d\nproperty list uchar int vertex_indices\nend_header\n")
        path = tmp_path / "m.ply"
        if ext == "ply-ascii":
            path.write_text(head % ("ascii", len(V), len(faces)) + "".join(f"{x} {y} {z}\n" for x, y, z in V)
                            + "".join(f"{len(f)} " + " ".join(map(str, f)) + "\n" for f in faces))
        else:
            body = b"".join(struct.pack("<3f", *p) for p in V)
            body += b"".join(struct.pack("<B", len(f)) + struct.pack(f"<{len(f)}i", *f) for f in faces)
            path.write_bytes((head % ("binary_little_endian", len(V), len(faces))).encode() + body)
    mesh = load_mesh_file(path)
    n_tri = sum(len(f) - 2 for f in faces)
    assert mesh.faces.shape == (n_tri, 3)
    assert np.allclose(mesh.vertices, V.astype(np.float32 if ext.startswith("ply") else np.float64))
    # every triangle is a fan triangle of its polygon, with the polygon's winding
    expected, poly = triangulate(np.concatenate(faces), np.array([len(f) for f in faces]))
    assert mesh.faces.tolist() == expected.tolist()
    assert mesh.face_polygon.tolist() == poly.tolist()
    if kind != "ngon":
        assert (_outward(mesh) > 0).all()
        assert winding(mesh).disagree == 0 and winding(mesh).closed


def test03_ply_tristrips(tmp_path):
    # a 2 × 1 grid of quads as one strip: 0 1 / 2 3 / 4 5 along x
    V = np.array([[0, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0], [2, 0, 0], [2, 1, 0]], float)
    strip = [1, 0, 3, 2, 5, 4, -1, 0, 0, 2]  # a restart, then a strip too short to give a triangle
    path = tmp_path / "s.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
                    "element tristrips 1\nproperty list int int vertex_indices\nend_header\n"
                    + "".join(f"{x} {y} {z}\n" for x, y, z in V) + f"{len(strip)} " + " ".join(map(str, strip)) + "\n")
    mesh = load_mesh_file(path)
    assert len(mesh.faces) == 4
    # odd triangles are flipped back: all four face +z
    assert np.allclose(face_normals(mesh.vertices, mesh.faces), [0, 0, 1])


MTL = """# two materials
newmtl red
Ka 0.1 0.0 0.0
Kd 0.123456789012 0.0 0.0
Ks 0.5 0.25 0.125
Ns 17.5
illum 2
newmtl matte
Ka 0.05
Kd 0.2 0.6 0.3
Ks 0.9 0.9 0.9
illum 1
"""


def test04_mtl_full_precision_and_illum(tmp_path):
    (tmp_path / "m.mtl").write_text(MTL)
    mats, notes = read_mtl(tmp_path / "m.mtl")
    assert notes == []
    assert mats["red"] == Material(ambient=(0.1, 0, 0), diffuse=(0.123456789012, 0, 0),
                                   specular=(0.5, 0.25, 0.125), shininess=17.5)
    assert mats["matte"].ambient == (0.05, 0.05, 0.05) and mats["matte"].specular == (0.0, 0.0, 0.0)


def test05_obj_with_two_materials(tmp_path):
    (tmp_path / "m.mtl").write_text(MTL)
    faces = [" ".join(str(i + 1) for i in f) for f in CUBE_Q]
    text = "mtllib m.mtl\n" + "".join(f"v {x} {y} {z}\n" for x, y, z in CUBE_V)
    text += "usemtl red\n" + "".join(f"f {f}\n" for f in faces[:3]) + "usemtl matte\n" + "".join(f"f {f}\n" for f in faces[3:])
    (tmp_path / "m.obj").write_text(text)
    mesh = load_mesh_file(tmp_path / "m.obj")
    assert [m.diffuse for m in mesh.materials] == [(0.123456789012, 0, 0), (0.2, 0.6, 0.3)]
    assert mesh.face_material.tolist() == [0] * 6 + [1] * 6
    mats, fm, notes = resolve_materials(mesh, None)
    assert mats == mesh.materials and fm is mesh.face_material and notes == []
    mats, fm, notes = resolve_materials(mesh, Material())
    assert mats == (Material(),) and fm is None and "not the materials of the file" in notes[0]


def test06_mtl_fallbacks_warn_once_each(tmp_path):
    (tmp_path / "t.mtl").write_text("newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd wood.png\nillum 5\n")
    _obj(tmp_path / "missing.obj", CUBE_Q, extra="mtllib nothere.mtl\nusemtl a")
    _obj(tmp_path / "tex.obj", CUBE_Q, extra="mtllib t.mtl\nusemtl tex")
    with pytest.warns(SceneWarning) as record:
        scene = scene_from_dict({"lights": [{"position": [2, 2, 2]}], "objects": [{"mesh": "missing.obj"}]},
                                base_dir=tmp_path)
    assert [str(w.message) for w in record] == ["missing.obj names the material library 'nothere.mtl', which is not there"]
    mesh = load_mesh_file(tmp_path / "missing.obj")
    assert resolve_materials(mesh, scene.objects[0].material)[0] == (Material(),)
    with pytest.warns(SceneWarning) as record:
        scene_from_dict({"lights": [{"position": [2, 2, 2]}], "objects": [{"mesh": "tex.obj"}]}, base_dir=tmp_path)
    texts = sorted(str(w.message) for w in record)
    assert len(texts) == 2 and "illum 5" in texts[0] and "texture maps (map_Kd)" in texts[1]
    mats = load_mesh_file(tmp_path / "tex.obj").materials
    assert mats[0].diffuse == (0.5, 0.5, 0.5) and mats[0].specular == Material().specular


def test07_inside_out_and_half_flipped_warn_and_orient_outward_fixes(tmp_path):
    tm = trimesh.creation.icosphere(subdivisions=2)
    F = np.array(tm.faces)
    _obj(tmp_path / "inv.obj", F[:, ::-1], tm.vertices)
    half = F.copy()
    half[:30] = half[:30, ::-1]
    _obj(tmp_path / "half.obj", half, tm.vertices)
    base = {"lights": [{"position": [2, 2, 2]}]}
    with pytest.warns(SceneWarning, match=r"inside out \(signed volume -"):
        scene_from_dict({**base, "objects": [{"mesh": "inv.obj"}]}, base_dir=tmp_path)
    with pytest.warns(SceneWarning, match="30 of 320 faces of the mesh 'half' disagree"):
        scene_from_dict({**base, "objects": [{"mesh": "half.obj"}]}, base_dir=tmp_path)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene_from_dict({**base, "objects": [{"mesh": "inv.obj", "orient": "outward"},
                                             {"mesh": "half.obj", "orient": "outward"}]}, base_dir=tmp_path)
    for name in ("inv", "half"):
        fixed = orient_outward(load_mesh_file(tmp_path / f"{name}.obj"))
        assert (_outward(fixed) > 0).all()
        w = winding(fixed)
        assert w.disagree == 0 and w.closed and w.volume > 0


def test08_no_lights_and_file_normals_missing_warn(tmp_path):
    with pytest.warns(SceneWarning, match="no lights"):
        scene_from_dict({"objects": [{"mesh": {"generator": "cube"}, "normals": "face"}]})
    _obj(tmp_path / "c.obj", CUBE_Q)
    with pytest.warns(SceneWarning, match="stores no vertex normals; angle-weighted"):
        scene_from_dict({"lights": [{"position": [2, 2, 2]}], "objects": [{"mesh": "c.obj", "normals": "file"}]},
                        base_dir=tmp_path)


def test09_bad_files_name_the_problem(tmp_path):
    _obj(tmp_path / "bad.obj", [(0, 1, 9)])
    with pytest.raises(SceneError, match="refers to vertex 10, but the file has 8"):
        load_mesh_file(tmp_path / "bad.obj")
    (tmp_path / "e.ply").write_text("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                                    "property float z\nend_header\n")
    with pytest.raises(SceneError, match="no faces"):
        load_mesh_file(tmp_path / "e.ply")


def test10_mesh_per_face_arrays_are_validated():
    from phongref.meshes import validate_mesh
    V = CUBE_V[:3]
    with pytest.raises(SceneError) as info:
        validate_mesh(Mesh(V, np.array([[0, 1, 2]]), materials=(Material(),), face_material=np.array([1])))
    assert info.value.field == "mesh.face_material"
    with pytest.raises(SceneError) as info:
        validate_mesh(Mesh(V, np.array([[0, 1, 2]]), face_polygon=np.array([0, 0])))
    assert info.value.field == "mesh.face_polygon"


def test11_scalar_colours_and_new_object_keys(tmp_path):
    from phongref import Light, SceneObject
    assert Material(ambient=0.2).ambient == (0.2, 0.2, 0.2)
    assert Light(position=(0, 0, 1), diffuse=0.5, specular=1).specular == (1.0, 1.0, 1.0)
    with pytest.warns(SceneWarning, match="has no materials; the default is used"):
        scene = scene_from_dict({"lights": [{"position": [1, 1, 1], "ambient": 0.25}],
                                 "objects": [{"mesh": {"generator": "cube"}, "material": {"diffuse": 0.4},
                                              "crease_deg": 30, "weld": False, "orient": "outward",
                                              "flat_per": "polygon"},
                                             {"mesh": {"generator": "cube"}, "material": "file", "normals": "face"}]})
    a, b = scene.objects
    assert scene.lights[0].ambient == (0.25,) * 3 and a.material.diffuse == (0.4,) * 3
    assert (a.normals, a.crease_deg, a.weld, a.orient, a.flat_per) == ("auto", 30.0, False, "outward", "polygon")
    assert b.material == "file" and SceneObject(mesh="x.obj").material is None
    for key, value in [("crease_deg", 0), ("crease_deg", 181), ("orient", "inward"), ("flat_per", "quad"),
                       ("weld", 1), ("material", "mtl")]:
        with pytest.raises(SceneError) as info:
            scene_from_dict({"lights": [{"position": [1, 1, 1]}], "objects": [{"mesh": {"generator": "cube"}, key: value}]})
        assert info.value.field == f"objects[0].{key}"
    with pytest.raises(SceneError, match="are not averaged"):
        SceneObject(mesh="x.obj", normals="file", crease_deg=30)
    with pytest.raises(SceneError) as info:
        Material(diffuse=-0.1)
    assert info.value.field == "material.diffuse"


def test12_cli_prints_each_warning_once_on_one_line(tmp_path):
    from click.testing import CliRunner

    from phongref.cli import main

    tm = trimesh.creation.icosphere(subdivisions=1)
    _obj(tmp_path / "inv.obj", np.array(tm.faces)[:, ::-1], tm.vertices)
    (tmp_path / "s.toml").write_text('[camera]\nwidth = 16\nheight = 16\n[[objects]]\nmesh = "inv.obj"\n'
                                     '[[objects]]\nmesh = "inv.obj"\n[objects.transform]\ntranslate = [3, 0, 0]\n')
    result = CliRunner().invoke(main, ["render", str(tmp_path / "s.toml"), "-o", str(tmp_path / "o.png")])
    assert result.exit_code == 0, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln]
    assert len(lines) == 3, lines  # no lights; objects[0] and objects[1] inside out
    assert all(ln.startswith("phongref: warning: ") for ln in lines)
    assert "no lights" in lines[0] and "objects[0]: the closed mesh 'inv' is inside out" in lines[1]


def test13_normals_at_only_some_corners_warn_once(tmp_path):
    text = "".join(f"v {x} {y} {z}\n" for x, y, z in CUBE_V) + "vn 0 0 1\n"
    text += "f 1//1 2//1 4//1 3//1\n" + "".join("f " + " ".join(str(i + 1) for i in f) + "\n" for f in CUBE_Q[1:])
    (tmp_path / "p.obj").write_text(text)
    mesh = load_mesh_file(tmp_path / "p.obj")
    assert mesh.normals is None and len(mesh.faces) == 12
    with pytest.warns(SceneWarning, match="have no normal in the file; averaged normals") as record:
        scene_from_dict({"lights": [{"position": [2, 2, 2]}], "objects": [{"mesh": "p.obj"}]}, base_dir=tmp_path)
    assert len(record) == 1


def test14_zero_area_and_duplicated_faces_say_so(tmp_path):
    """A face of zero area draws nothing: one warning counts them. A duplicated face (the same corner
    positions twice) makes the winding disagree, and orient = 'outward' cannot repair it (its copies share
    every edge; their welded normals cancel): the warning names the duplicate instead (a teacher's trial
    followed the old advice and got a half-dark triangle). A plain misoriented face still says orient."""
    cases = {"deg.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 2 2 3\n",
                         "1 of 2 faces of the mesh 'deg' has zero area (collinear or repeated corners): it draws nothing"),
             "dup.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 0\nf 1 2 3\nf 4 2 3\n",
                         "1 of 2 faces of the mesh 'dup' repeats another face's corners (a duplicated face: remove it; "
                         "orient = 'outward' cannot repair it)"),
             "flip.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 3 4\n",
                          "1 of 2 faces of the mesh 'flip' disagree with the majority orientation (orient = 'outward' repairs it)")}
    for name, (text, said) in cases.items():
        (tmp_path / name).write_text(text)
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            scene_from_dict({"lights": [{"position": [0, 0, 3]}], "objects": [{"mesh": name}]}, base_dir=tmp_path)
        got = [str(x.message) for x in w if issubclass(x.category, SceneWarning)]
        assert got == [f"objects[0]: {said}"], got
