"""What a conformant GPU may do, and nothing more (issue 27): sub-pixel snapping of window coordinates
tolerated at every edge, internal ones included, and one answer for antialiasing whatever the object's size.

The snapped images are drawn by an independent numpy rasterizer written here (edge functions at pixel
centres, a depth buffer, one colour per face), not by phongref's rasterizer: it snaps each vertex's
window coordinates to a grid of 2^-N pixel as a GPU does (Vulkan: N ≥ 4; Direct3D: 8).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from phongref import Light, Material, SceneError, load_scene, render
from phongref.comparison import DEFAULT_THRESHOLDS, compare_image, edge_tolerance, snap_tolerance
from phongref.comparison.measuring import edge_hits
from phongref.imageio import encode, from_array
from phongref.mistakes import demo_scene
from phongref.validate import DEFAULT_SUITE


def as_png(img, encoding="srgb"):
    """An 8-bit image in ``encoding`` as a renderer stores it, in memory."""
    return from_array(np.round(encode(np.clip(img, 0, 1), encoding) * 255).astype(np.uint8), encoding=encoding)


# ---- closed form first ------------------------------------------------------------------------

def test01_the_tolerance_is_half_a_step_times_root_two():
    assert snap_tolerance(4) == pytest.approx(2 ** -5 * math.sqrt(2)) == pytest.approx(0.0441942)
    assert snap_tolerance(8) == pytest.approx(2 ** -9 * math.sqrt(2))
    assert snap_tolerance(0) == 0.0


def test02_edge_hits_finds_the_centres_near_a_segment_and_no_other():
    # a horizontal segment through the centres of row 2, a vertical one 0.03 px beside column 3's centres,
    # a diagonal through centres (1.5, 1.5) … (4.5, 4.5), and one 0.1 px away from every centre
    xs = np.array([[0.5, 10.5], [3.53, 3.53], [1.5, 4.5], [0.6, 8.6]])
    ys = np.array([[2.5, 2.5], [5.0, 8.0], [1.5, 4.5], [6.6, 6.6]])
    seg, pix = edge_hits(xs, ys, 12, 12, 0.05)
    found = {(int(s), int(p) % 12, int(p) // 12) for s, p in zip(seg, pix)}
    assert {(x, y) for s, x, y in found if s == 0} == {(i, 2) for i in range(11)}
    assert {(x, y) for s, x, y in found if s == 1} == {(3, 5), (3, 6), (3, 7)}  # centres 5.5, 6.5, 7.5 within y-range
    assert {(x, y) for s, x, y in found if s == 2} == {(i, i) for i in range(1, 5)}
    assert not any(s == 3 for s, _, _ in found)


# ---- an independent rasterizer that snaps ---------------------------------------------------------

def dense_scene(size: int = 224):
    """The suite's cow (5 804 triangles) flat-shaded at ``size``², under one directional light,
    no specular term: one colour per face, the same wherever it is evaluated."""
    s = load_scene(DEFAULT_SUITE.parent / "scenes" / "real_cow.toml")
    light = Light(kind="directional", direction=(-0.4, -0.6, -0.7), ambient=(0.15,) * 3, diffuse=(0.9,) * 3,
                  specular=(0.0,) * 3)
    o = s.objects[0]
    o = replace(o, material=replace(o.material, specular=(0.0, 0.0, 0.0)))
    return replace(s, camera=replace(s.camera, width=size, height=size), lights=(light,),
                   objects=(o,)).with_render(shading="flat")


def numpy_raster(scene, bits: int) -> np.ndarray:
    """Flat shading of ``scene`` by edge functions at pixel centres, window coordinates snapped to 2^-bits px."""
    from phongref.camera import projection_matrix, view_matrix
    from phongref.geometry import assemble, requirements

    cam = scene.camera
    W, H = cam.width, cam.height
    g = assemble(scene, requirements(scene))
    P = np.c_[g.vertices, np.ones(len(g.vertices))] @ (projection_matrix(cam) @ view_matrix(cam)).T
    x = (P[:, 0] / P[:, 3] * 0.5 + 0.5) * W
    y = (0.5 - P[:, 1] / P[:, 3] * 0.5) * H
    z = P[:, 2] / P[:, 3]
    if bits:
        x, y = np.round(x * 2 ** bits) / 2 ** bits, np.round(y * 2 ** bits) / 2 ** bits
    L, m = scene.lights[0], scene.objects[0].material
    l = -np.asarray(L.direction) / np.linalg.norm(L.direction)
    image = np.zeros((H, W, 3))
    image[:] = scene.render.background
    depth = np.full((H, W), np.inf)
    p = g.vertices[g.faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    colour = np.clip(np.asarray(m.ambient) * L.ambient + np.asarray(m.diffuse) * L.diffuse
                     * np.maximum(0.0, n @ l)[:, None], 0.0, 1.0)
    for t, (a, b, c) in enumerate(g.faces):
        xa, xb, xc, ya, yb, yc = x[a], x[b], x[c], y[a], y[b], y[c]
        area = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
        if area >= 0:  # counter-clockwise in NDC is clockwise with row 0 at the top: back face or degenerate
            continue
        i0, i1 = max(int(np.floor(min(xa, xb, xc))), 0), min(int(np.ceil(max(xa, xb, xc))), W - 1)
        j0, j1 = max(int(np.floor(min(ya, yb, yc))), 0), min(int(np.ceil(max(ya, yb, yc))), H - 1)
        if i0 > i1 or j0 > j1:
            continue
        px, py = np.meshgrid(np.arange(i0, i1 + 1) + 0.5, np.arange(j0, j1 + 1) + 0.5)
        w0 = (xc - xb) * (py - yb) - (yc - yb) * (px - xb)
        w1 = (xa - xc) * (py - yc) - (ya - yc) * (px - xc)
        w2 = (xb - xa) * (py - ya) - (yb - ya) * (px - xa)
        inside = (w0 <= 0) & (w1 <= 0) & (w2 <= 0)
        zz = (w0 * z[a] + w1 * z[b] + w2 * z[c]) / area
        sub = depth[j0:j1 + 1, i0:i1 + 1]
        win = inside & (zz < sub)
        sub[win] = zz[win]
        image[j0:j1 + 1, i0:i1 + 1][win] = colour[t]
    return image


@pytest.fixture(scope="module")
def dense():
    return dense_scene()


def test03_the_numpy_rasterizer_draws_phongrefs_image_without_snapping(dense):
    """The independent rasterizer, unsnapped, is phongref's image to within one code everywhere but
    a handful of tie pixels: it is a fair judge of what snapping changes."""
    c = compare_image(dense, as_png(numpy_raster(dense, 0)), snap_bits=0)
    assert c.passed and c.metrics["within_1lsb_interior"] >= 0.999 and c.metrics["iou"] > 0.999, c.metrics


@pytest.mark.parametrize("bits", [4, 8])
def test04_a_snapped_dense_mesh_passes_and_would_not_without_the_tolerance(dense, bits):
    """Drawn with 4-bit and 8-bit snapping, the flat-shaded cow passes the default verdict: the pixels
    that take a neighbouring triangle's colour all lie within the snapping tolerance of an edge. The
    4-bit image fails when no snapping is tolerated (those pixels are real, and inside the surface)."""
    snapped = as_png(numpy_raster(dense, bits))
    c = compare_image(dense, snapped)
    assert c.passed, c.failures
    strict = compare_image(dense, snapped, snap_bits=0)
    moved = ~strict.maps["close"] & c.maps["close"]
    assert moved.any() and (moved <= c.tolerance.near).all()  # what was forgiven lies near an edge
    if bits == 4:
        assert not strict.passed and strict.metrics["within_1lsb_interior"] < DEFAULT_THRESHOLDS["within_1lsb_interior"]
    tol = edge_tolerance(dense, bits=4)
    assert 0.005 < tol.share < 0.2  # the band is narrow: most of the frame is judged exactly


def test05_the_tolerance_does_not_forgive_a_convention(dense):
    """Colours interpolated per vertex (gouraud_for_phong) on the same dense mesh, where the scene asks
    for Phong: still a failure with the tolerance, inside the surface."""
    scene = dense.with_render(shading="phong")
    wrong = as_png(render(scene.with_render(shading="gouraud")))
    c = compare_image(scene, wrong)
    assert not c.passed and any(f.startswith("within_1lsb_interior") for f in c.failures), c.failures


# ---- antialiasing: one answer at every size ---------------------------------------------------------

@pytest.mark.parametrize("size, eye", [(96, (0.0, 0.3, 3.0)), (512, (0.0, 0.0, 2.45))])
@pytest.mark.parametrize("k", [2, 4])
def test06_antialiasing_fails_on_the_silhouettes_at_every_size(size, eye, k):
    """An antialiased image (k×k samples a pixel) of a small object (96², half the frame covered) and
    of one filling the frame (512², 83 % covered): the same answer, FAIL on ``within_1lsb_silhouette``, its interior
    agreeing; ``iou`` alone passed the frame-filling one (issue 27)."""
    scene = demo_scene(size=size, camera={"eye": eye})
    c = compare_image(scene, as_png(render(scene.with_render(ssaa=k))))
    assert not c.passed and any(f.startswith("within_1lsb_silhouette") for f in c.failures), c.failures
    assert c.metrics["within_1lsb_interior"] >= 0.99
    if size == 512:
        assert c.metrics["iou"] >= 0.99  # what used to make it pass
    exact = compare_image(scene, as_png(render(scene)))
    assert exact.passed and exact.metrics["within_1lsb_silhouette"] == 1.0


def test07_the_cli_tolerates_the_snapping_it_is_told(dense, tmp_path):
    """``phongref compare --snap-bits``: the 4-bit snapped cow passes by default (4 bits) and fails with
    ``--snap-bits 0``, from a scene file that states the dense scene."""
    from click.testing import CliRunner

    from phongref.cli import main
    from phongref.imageio import save_png

    text = (DEFAULT_SUITE.parent / "scenes" / "real_cow.toml").read_text()
    text = text.replace('kind = "point"\nposition = [2.0, 2.5, 3.0]', 'kind = "directional"\ndirection = [-0.4, -0.6, -0.7]')
    text = text.replace("diffuse = 0.9\nspecular = 0.6", "diffuse = 0.9\nspecular = 0.0")
    text = text.replace("specular = 0.4\n", "specular = 0.0\n").replace("width = 160\nheight = 160", "width = 224\nheight = 224")
    text = text.replace('"../meshes/cow.obj"', repr(str(DEFAULT_SUITE.parent / "meshes" / "cow.obj")).replace("'", '"'))
    scene_file = tmp_path / "dense.toml"
    scene_file.write_text(text + '\n[render]\nshading = "flat"\n')
    loaded = load_scene(scene_file)
    loaded = replace(loaded, objects=(replace(loaded.objects[0], mesh=dense.objects[0].mesh),))  # the path's spelling
    assert loaded == replace(dense, base_dir=tmp_path, name="dense")
    image = tmp_path / "snapped.png"
    save_png(numpy_raster(dense, 4), image)
    runs = {bits: CliRunner().invoke(main, ["compare", str(scene_file), str(image), "--no-diagnose",
                                            *(("--snap-bits", str(bits)) if bits is not None else ())])
            for bits in (None, 4, 0)}
    assert runs[None].exit_code == 0 and runs[None].output.strip().endswith("PASS"), runs[None].output
    assert runs[4].exit_code == 0, runs[4].output
    assert runs[0].exit_code == 1 and "FAIL" in runs[0].output and "within_1lsb_interior" in runs[0].output, runs[0].output
    # the help states the default compare_image owns
    from phongref.comparison import SNAP_BITS

    shown = " ".join(CliRunner().invoke(main, ["compare", "--help"]).output.split())
    assert f"(default {SNAP_BITS}, comparison.SNAP_BITS:" in shown
    bad = CliRunner().invoke(main, ["compare", str(scene_file), str(image), "--snap-bits", "17"])
    assert bad.exit_code == 2 and "snap_bits = 17: must be <= 16" in bad.output
    # the command that checks everything else keeps the allowance it was judged with
    strict = compare_image(dense, image, snap_bits=0, scene_file=scene_file)
    assert strict.command[-2:] == ("--snap-bits", "0") and "--snap-bits" not in compare_image(
        dense, image, scene_file=scene_file).command
    for bad_bits in (-1, 2.5, "4", None, True):
        with pytest.raises(SceneError, match="snap_bits"):
            compare_image(dense, image, snap_bits=bad_bits)
