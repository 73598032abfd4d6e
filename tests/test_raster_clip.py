"""Near-plane clipping: geometry behind and around the camera renders finite and correct."""

from __future__ import annotations

import numpy as np

import phongref
from phongref import Camera, Light, Material, SceneObject
from phongref.backend import types
from phongref.meshes import Mesh
from phongref.raster.clip import cut_near

from conftest import make_scene


def _floor(extent=50.0):
    V = np.array([[-extent, -1, -extent], [extent, -1, -extent], [extent, -1, extent], [-extent, -1, extent]])
    return Mesh(V, np.array([[0, 2, 1], [0, 3, 2]]), np.tile([0.0, 1.0, 0.0], (4, 1)), None, "floor")


def test01_floor_through_the_camera_plane():
    """A floor reaching behind the camera (crossing w = 0) covers exactly the pixels whose rays hit it."""
    cam = Camera(eye=(0, 0, 3), target=(0, 0, 0), fov_y=60, width=48, height=48, near=0.1, far=1000)
    obj = SceneObject(mesh=_floor(), normals="file", material=Material(ambient=(1, 1, 1), diffuse=(0, 0, 0),
                                                                        specular=(0, 0, 0)))
    lights = (Light(kind="directional", direction=(0, -1, 0), ambient=(1, 1, 1)),)
    img, info = phongref.render_with_info(make_scene(objects=(obj,), lights=lights, camera=cam))
    assert info["clipped_pieces"] >= 2
    assert np.isfinite(img).all()
    covered = img[..., 0] == 1
    # numpy ray cast through each pixel centre: y-direction of the ray < 0 and the hit inside |x|,|z| <= 50
    j, i = np.meshgrid(np.arange(48) + 0.5, np.arange(48) + 0.5, indexing="ij")
    t = np.tan(np.radians(30))
    d = np.stack([(2 * i / 48 - 1) * t, (1 - 2 * j / 48) * t, -np.ones_like(i)], -1)
    s = -1 / np.minimum(d[..., 1], -1e-12)
    hit = (d[..., 1] < 0) & (np.abs(s * d[..., 0]) < 50) & (np.abs(3 + s * d[..., 2]) < 50) & (s * np.linalg.norm(d, axis=-1) < 1000)
    margin = np.abs(d[..., 1]) > 1e-3
    assert covered.sum() > 500
    assert np.array_equal(covered[margin], hit[margin])


def test02_piece_weights_reproduce_clip_coordinates():
    """Each cut vertex's weights over the original triangle reproduce its clip coordinates, and
    every piece vertex is on or inside the near plane (so w > 0 at the divide)."""
    T = types("llvm", "double")
    rng = np.random.default_rng(3)
    n = 200
    C = np.stack([rng.normal(size=3 * n) for _ in range(3)] + [rng.normal(size=3 * n) * 0.5], -1)  # [3n, 4]
    faces = np.arange(3 * n).reshape(n, 3)
    n_in = (C[faces, 2] + C[faces, 3] >= 0).sum(-1)
    crossing = np.flatnonzero((n_in > 0) & (n_in < 3))
    assert 50 < len(crossing) < n
    cc = [tuple(T.Float(C[faces[crossing, v], c]) for c in range(4)) for v in range(3)]
    ids = [T.UInt32(faces[crossing, v].astype(np.uint32)) for v in range(3)]
    clip, weights, which, uncut = cut_near(T, cc, ids)
    which = np.asarray(which)
    # one piece per crossing triangle with one vertex inside, two with two inside
    assert len(which) == len(crossing) + int(np.sum(n_in[crossing] == 2))
    for v in range(3):
        w = np.stack([np.asarray(weights[v][j]) for j in range(3)], -1)
        expect = np.einsum("kj,kjc->kc", w, C[faces[crossing[which]]])
        got = np.stack([np.asarray(clip[v][c]) for c in range(4)], -1)
        assert np.allclose(got, expect, atol=1e-12)
        assert np.all(got[:, 2] + got[:, 3] >= -1e-12)
        # a vertex marked uncut is that vertex of the triangle, exactly (weight 1, its clip coordinates)
        vid, flag = np.asarray(uncut[v][0]), np.asarray(uncut[v][1], dtype=bool)
        assert flag.any() and not flag.all()
        assert np.array_equal(got[flag], C[vid[flag]]) and np.all(w[flag].max(-1) == 1.0)
        assert np.all(w[~flag].max(-1) < 1.0)


def test03_camera_inside_a_sphere():
    """Looking out from inside a sphere (its inner faces drawn with cull = none) is finite and fully covered."""
    obj = SceneObject(mesh={"generator": "icosphere", "subdivisions": 2, "radius": 5.0}, normals="analytic")
    cam = Camera(eye=(0, 0, 0.5), target=(0, 0, -1), width=32, height=32)
    img = phongref.render(make_scene(objects=(obj,), camera=cam, cull="none", background=(0, 0, 1)))
    assert np.isfinite(img).all()
    assert not np.any(np.all(img == [0, 0, 1], axis=-1))  # no background pixel: the sphere surrounds the camera
