"""docs/conventions.md, line by line."""

from __future__ import annotations

import numpy as np

import phongref
from phongref import Camera, Light, Material, SceneObject, Transform
from phongref.meshes import Mesh
from phongref.normals import face_normals

from conftest import make_scene

WHITE = Material(ambient=(1, 1, 1), diffuse=(0, 0, 0), specular=(0, 0, 0))
AMBIENT = (Light(kind="directional", direction=(0, 0, -1), ambient=(1, 1, 1)),)


def _quad(x0, x1, y0, y1):
    V = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)
    return Mesh(V, np.array([[0, 1, 2], [0, 2, 3]]), None, None, "quad")


def _render(mesh, W=16, H=16):
    # square image, ortho_height 2: world x, y equal NDC x, y
    cam = Camera(projection="orthographic", eye=(0, 0, 1), ortho_height=2.0, width=W, height=H)
    obj = SceneObject(mesh=mesh, normals="face", material=WHITE)
    return phongref.render(make_scene(objects=(obj,), lights=AMBIENT, camera=cam))[..., 0]


def test01_ccw_face_normal_and_the_seed_convention():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    assert np.allclose(face_normals(V, [[0, 1, 2]]), [[0, 0, 1]])
    seed = np.cross(V[2] - V[0], V[1] - V[0])  # the seed's (p2 − p0) × (p1 − p0)
    assert np.allclose(seed / np.linalg.norm(seed), [0, 0, -1])  # clockwise convention: the other way
    assert np.array_equal(face_normals(np.zeros((3, 3)), [[0, 1, 2]]), [[0, 0, 0]])


def test02_row_zero_is_the_top():
    img = _render(_quad(-1, 1, 0.0, 1))  # the upper half of the view (y > 0)
    assert np.all(img[:8] == 1) and np.all(img[8:] == 0)


def test03_pixel_centres():
    """NDC x ∈ [−1, −0.5] spans window x ∈ [0, 4): pixel centres 0.5 … 3.5 are in, 4.5 is out.
    An edge exactly through the centres 4.5 (x = −0.4375) is owned by one side only."""
    img = _render(_quad(-1, -0.5, -1, 1))
    assert np.all(img[:, :4] == 1) and np.all(img[:, 4:] == 0)
    left = _render(_quad(-1, -0.4375, -1, 1))
    right = _render(_quad(-0.4375, 1, -1, 1))
    assert np.all(left + right == 1)


def test04_back_faces_culled_by_default_and_drawn_with_cull_none():
    V = np.array([[-1, -1, 0], [0, 1, 0], [1, -1, 0]], float)  # clockwise seen from +z
    cam = Camera(projection="orthographic", eye=(0, 0, 1), width=8, height=8)
    obj = SceneObject(mesh=Mesh(V, np.array([[0, 1, 2]]), None, None, "cw"), normals="face", material=WHITE)
    assert phongref.render(make_scene(objects=(obj,), lights=AMBIENT, camera=cam)).max() == 0
    assert phongref.render(make_scene(objects=(obj,), lights=AMBIENT, camera=cam, cull="none")).max() == 1


def test05_mirror_transform_keeps_faces_outward():
    """Mirroring in x (negative determinant) equals the unmirrored image flipped, with the light mirrored too.

    Without the winding flip the near faces would be culled and the far, inward-facing ones shown.
    """
    mesh = {"generator": "icosphere", "subdivisions": 1}
    light = Light(kind="point", position=(2.0, 1.5, 3.0), ambient=(0.1, 0.1, 0.1))
    mirror_light = Light(kind="point", position=(-2.0, 1.5, 3.0), ambient=(0.1, 0.1, 0.1))
    cam = Camera(eye=(0, 0, 3), width=48, height=48)
    mirrored = phongref.render(make_scene(objects=(SceneObject(mesh=mesh, normals="analytic",
                                                               transform=Transform(scale=(-1.0, 1.0, 1.0))),),
                                          lights=(light,), camera=cam, precision="double"))
    plain = phongref.render(make_scene(objects=(SceneObject(mesh=mesh, normals="analytic"),),
                                       lights=(mirror_light,), camera=cam, precision="double"))
    assert (mirrored > 0).any(-1).mean() > 0.15
    assert np.abs(mirrored - plain[:, ::-1]).max() < 1e-5
