"""Real mesh files rendered: per-face materials (closed form, every backend), auto normals,
per-polygon flat shading, winding repair."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

import phongref
from phongref import Camera, Light, Material, SceneObject, SceneWarning
from phongref.meshes import load_mesh_file
from phongref.normals import polygon_flat

from conftest import make_scene, model, unit

MESHES = Path(__file__).resolve().parents[1] / "validation" / "meshes"
EYE = np.array([2.0, 2.5, 3.0])
SUN = Light(kind="directional", direction=(-0.4, -0.7, -1.0), ambient=0.3, diffuse=0.9, specular=0.7)
CAMERA = Camera(projection="orthographic", eye=tuple(EYE), ortho_height=2.2, width=48, height=48)


def _face_colours(mesh, materials):
    """The model for each visible cube face (+x, +y, +z), by hand: constant over the face
    (directional light, viewer at infinity)."""
    out = []
    for axis in range(3):
        n = np.eye(3)[axis]
        # the face's material: from the file's per-face index at a triangle facing n
        fn = np.cross(*(mesh.vertices[mesh.faces[:, k]] - mesh.vertices[mesh.faces[:, 0]] for k in (1, 2)))
        tri = int(np.argmax(unit(fn) @ n))
        mat = materials[mesh.face_material[tri]]
        out.append(model(np.zeros(3), n, eye=EYE, lights=[SUN], material=mat, viewer_dir=-EYE)[0])
    return np.array(out)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("backend, tol", [("raster", 2e-6), ("mitsuba", 2e-6), ("pyrender", 0.5 / 255 + 1e-6)])
def test01_two_materials_each_face_equals_its_own_model(shading, backend, tol):
    mesh = load_mesh_file(MESHES / "cube_materials.obj")
    assert len(mesh.materials) == 2 and mesh.materials[0].diffuse == (0.7038, 0.27048, 0.0828)
    expected = _face_colours(mesh, mesh.materials)
    assert np.abs(expected[0] - expected[1]).max() > 0.1  # copper and jade really differ
    obj = SceneObject(mesh=str(MESHES / "cube_materials.obj"), crease_deg=30.0)  # face normals at the 90° edges
    scene = make_scene(objects=(obj,), lights=(SUN,), camera=CAMERA, shading=shading)
    img = phongref.render(scene, backend=backend).reshape(-1, 3).astype(np.float64)
    covered = img.max(axis=1) > 0
    err = np.abs(img[covered, None, :] - expected[None]).max(axis=2)     # [pixels, 3 faces]
    face = err.argmin(axis=1)
    assert np.bincount(face, minlength=3).min() > 100                     # all three faces seen
    assert (err.min(axis=1) <= tol).all(), err.min(axis=1).max()  # every covered pixel: its face's model


def test02_missing_mtl_renders_the_default_material(tmp_path):
    text = (MESHES / "cube_materials.obj").read_text().replace("cube_materials.mtl", "gone.mtl")
    (tmp_path / "c.obj").write_text(text)
    with pytest.warns(SceneWarning, match="'gone.mtl', which is not there"):
        scene = phongref.scene_from_dict({"lights": [{"position": [2, 2, 2], "ambient": 0.2}],
                                          "camera": {"width": 32, "height": 32, "eye": [2, 2, 3]},
                                          "objects": [{"mesh": "c.obj"}]}, base_dir=tmp_path)
    default = phongref.scene.replace(scene, objects=(phongref.scene.replace(scene.objects[0], material=Material()),))
    img = phongref.render(scene)
    assert (img > 0).any() and np.array_equal(img, phongref.render(default))


def test03_auto_normals_follow_the_file(tmp_path):
    tm = trimesh.creation.icosphere(subdivisions=2)
    tm.export(tmp_path / "with.obj", include_normals=True)
    tm.export(tmp_path / "bare.obj", include_normals=False)
    assert load_mesh_file(tmp_path / "with.obj").normals is not None
    assert load_mesh_file(tmp_path / "bare.obj").normals is None
    for name, same_as in (("with", "file"), ("bare", "angle")):
        auto = phongref.render(make_scene(objects=(SceneObject(mesh=str(tmp_path / f"{name}.obj")),)))
        other = phongref.render(make_scene(objects=(SceneObject(mesh=str(tmp_path / f"{name}.obj"), normals=same_as),)))
        assert (auto > 0).any() and np.array_equal(auto, other)
    # the file's normals and the angle-weighted averages really differ
    a = phongref.render(make_scene(objects=(SceneObject(mesh=str(tmp_path / "with.obj"), normals="uniform", weld=False),)))
    assert not np.array_equal(a, phongref.render(make_scene(objects=(SceneObject(mesh=str(tmp_path / "with.obj")),))))


@pytest.mark.parametrize("backend, tol", [("raster", 2e-6), ("mitsuba", 2e-6), ("pyrender", 0.5 / 255 + 1e-6)])
def test04_flat_per_polygon_is_one_colour_at_the_area_centroid(tmp_path, backend, tol):
    # one planar quad (two fan triangles) lit by a near point light: per triangle, two colours
    (tmp_path / "q.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3 4\n")
    light = Light(kind="point", position=(-0.6, 0.8, 0.7), ambient=0.1, diffuse=0.9, specular=0.5)
    camera = Camera(projection="orthographic", eye=(0, 0, 3), ortho_height=2.5, width=40, height=40)
    mat = Material(ambient=0.2, diffuse=(0.8, 0.6, 0.4), specular=0.4, shininess=8)
    cols = {}
    for per in ("triangle", "polygon"):
        obj = SceneObject(mesh=str(tmp_path / "q.obj"), flat_per=per, material=mat)
        img = phongref.render(make_scene(objects=(obj,), lights=(light,), camera=camera, shading="flat"),
                              backend=backend)
        px = img.reshape(-1, 3)
        cols[per] = np.unique(px[px.max(axis=1) > 0], axis=0)
    assert len(cols["triangle"]) == 2 and len(cols["polygon"]) == 1
    mesh = load_mesh_file(tmp_path / "q.obj")
    points, normals = polygon_flat(mesh.vertices, mesh.faces, mesh.face_polygon)
    assert np.allclose(points, 0) and np.allclose(normals, [0, 0, 1])
    expected = model(points[0], normals[0], eye=np.array([0, 0, 3.0]), lights=[light], material=mat,
                     viewer_dir=np.array([0, 0, -1.0]))[0]
    assert np.abs(cols["polygon"][0] - expected).max() <= tol


def test05_inside_out_sphere_warns_and_outward_fixes_the_render(tmp_path):
    tm = trimesh.creation.icosphere(subdivisions=2)
    trimesh.Trimesh(tm.vertices, np.array(tm.faces)[:, ::-1], process=False).export(tmp_path / "inv.obj")
    tm.export(tmp_path / "ok.obj")
    good = phongref.render(make_scene(objects=(SceneObject(mesh=str(tmp_path / "ok.obj")),)))
    with pytest.warns(SceneWarning, match="inside out"):
        kept = phongref.render(make_scene(objects=(SceneObject(mesh=str(tmp_path / "inv.obj")),)))
    fixed = phongref.render(make_scene(objects=(SceneObject(mesh=str(tmp_path / "inv.obj"), orient="outward"),)))
    assert not np.allclose(kept, good, atol=0.05)
    assert np.abs(fixed - good).max() < 1e-5 and (good > 0).any()


def test06_a_python_scene_warns_at_its_first_render_only():
    import warnings

    from phongref.meshes import Mesh

    tm = trimesh.creation.icosphere(subdivisions=2)
    F = np.array(tm.faces)
    F[:7] = F[:7, ::-1]
    scene = make_scene(objects=(SceneObject(mesh=Mesh(np.array(tm.vertices), F), normals="angle"),))
    with pytest.warns(SceneWarning, match="7 of 320 faces of the mesh 'mesh' disagree"):
        renderer = phongref.prepare(scene)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        renderer.render(lights=(SUN,))
        renderer.render(shading="flat")
        phongref.render(scene)
    renderer.close()
