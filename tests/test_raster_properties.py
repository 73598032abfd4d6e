"""Property tests of the rasterizer on valid but awkward geometry (issue 21).

Random thin, tiny, zero-area, needle and huge triangles, edge-on planes and objects smaller
than a pixel, in every precision, depth mode, SSAA factor, frame origin, pixel
offset and projection: the image has the camera's shape, is finite, and shows exactly the
coverage that a direct edge-function test at the sample points predicts (:func:`reference_coverage`,
numpy, written from :mod:`phongref.raster.coverage`'s docstring: canonical edge order, positive
inside, a zero edge function owned by the edge whose oriented direction d has d.y > 0, or d.y = 0
and d.x > 0).

The scenes are lit by ambient light alone on an ambient-only material of reflectance 1, shaded
flat and never clamped away: a sample is 1 where covered and the background (0) elsewhere, so
an SSAA pixel is (covered samples) / k².

Two regimes:

* **exact**: an orthographic camera of one world unit per pixel, image sides powers of two,
  vertices on a 1/16-pixel grid.
  Every window coordinate, every difference of two of them and every sample offset is then
  exact in single precision, so a zero edge function is zero in the rasterizer too and the tie
  rule is tested bit for bit. A product of two differences may round (huge triangles): a
  sample whose exact edge function is within that rounding of zero is left out of the check.
* **tolerant**: vertices off the grid, or a perspective camera. The window coordinates carry the
  vertex transform's rounding; a sample whose edge function could change sign under it is left
  out (:func:`reference_coverage` ``eps``), every other one is checked.

CI runs a bounded, derandomized sample (no example database); ``PHONGREF_SLOW=1`` runs many more
examples (the ``slow`` tests, and the ``phongref-slow`` Hypothesis profile).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st, target, currently_in_test_context

import phongref
from phongref import Camera, Light, Material, SceneObject
from phongref.meshes import Mesh
from phongref.raster.pipeline import RasterRenderer, coverage_counts

from conftest import SLOW, make_scene

#: Random meshes are often inconsistently wound or degenerate: said in a SceneWarning, not an error here.
pytestmark = pytest.mark.filterwarnings("ignore::phongref.SceneWarning")

# ---- Hypothesis profiles: deterministic in CI, many examples with PHONGREF_SLOW=1 -------------

settings.register_profile("phongref-ci", derandomize=True, database=None, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("phongref-slow", parent=settings.get_profile("phongref-ci"), derandomize=False)

#: Examples per property test: CI, and with PHONGREF_SLOW=1.
N_CI, N_SLOW = 40, 1000


def examples(ci: int = N_CI, slow: int = N_SLOW):
    """settings(...) for one property test: ``ci`` derandomized examples, or ``slow`` random ones."""
    return settings(settings.get_profile("phongref-slow" if SLOW else "phongref-ci"),
                    max_examples=slow if SLOW else ci)


# ---- the reference coverage --------------------------------------------------------------------

def _edge(ax, ay, bx, by, px, py):
    """Edge function of a→b at p with the endpoints in canonical (lexicographic) order, and the
    magnitude of its two products (for the rounding bound)."""
    swap = (bx < ax) | ((bx == ax) & (by < ay))
    lx, ly, hx, hy = np.where(swap, bx, ax), np.where(swap, by, ay), np.where(swap, ax, bx), np.where(swap, ay, by)
    p1, p2 = (hx - lx) * (py - ly), (hy - ly) * (px - lx)
    e = p1 - p2
    return np.where(swap, -e, e), np.abs(p1) + np.abs(p2)


def reference_coverage(xs, ys, W: int, H: int, *, eps: float = 0.0, rounding: float = 0.0):
    """Which sample centres (i + 0.5, j + 0.5) of a W×H grid the triangle with window coordinates
    ``xs``, ``ys`` (float64, row 0 at the top) covers, by the fill rule of :mod:`phongref.raster.coverage`.

    Returns (covered [H, W] bool, unsure [H, W] bool): ``unsure`` marks the samples whose answer
    could change when every vertex moves by up to ``eps`` pixels or when each edge function's two
    products round with relative error ``rounding`` — the check leaves those out.
    """
    xs, ys = np.asarray(xs, np.float64), np.asarray(ys, np.float64)
    py, px = np.mgrid[0:H, 0:W].astype(np.float64) + 0.5
    area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0])
    sign = float(np.sign(area))
    inside = np.ones((H, W), bool)
    unsure = np.zeros((H, W), bool)
    for i in range(3):
        a, b = (i + 1) % 3, (i + 2) % 3
        e, mag = _edge(xs[a], ys[a], xs[b], ys[b], px, py)
        e = e * sign
        dx, dy = (xs[b] - xs[a]) * sign, (ys[b] - ys[a]) * sign
        owns = (dy > 0) | ((dy == 0) & (dx > 0))
        inside &= (e > 0) | ((e == 0) & owns)
        # how far e may move: each vertex by eps (e is bilinear in them), the products' rounding
        length = math.hypot(xs[b] - xs[a], ys[b] - ys[a])
        reach = np.hypot(px - xs[a], py - ys[a]) + np.hypot(px - xs[b], py - ys[b])
        slack = 2.0 * eps * (length + reach + 2.0 * eps) + 4.0 * rounding * mag
        unsure |= (np.abs(e) <= slack) & (e != 0 if eps == 0.0 else True)
    if sign == 0:
        inside[:] = False  # zero area: set up as nothing (the rasterizer drops it)
    perimeter = sum(math.hypot(xs[(i + 1) % 3] - xs[i], ys[(i + 1) % 3] - ys[i]) for i in range(3))
    if eps > 0 and abs(area) <= 4.0 * eps * perimeter:
        # (near) zero area: a vertex moved by eps can give it a sliver's coverage, but only within
        # a few eps of its edges — the edge functions' bound (e ≡ 0 for a repeated vertex) would
        # mark the whole frame unsure and leave the triangles beside it unchecked
        unsure = _near_segments(xs, ys, px, py, 4.0 * eps + 1e-6)
    return inside, unsure


def _near_segments(xs, ys, px, py, d):
    """[H, W] bool: samples within ``d`` pixels of any of the triangle's three edges (as segments)."""
    near = np.zeros(px.shape, bool)
    for i in range(3):
        ax, ay, bx, by = xs[i], ys[i], xs[(i + 1) % 3], ys[(i + 1) % 3]
        L2 = (bx - ax) ** 2 + (by - ay) ** 2
        t = 0.0 if L2 == 0 else np.clip(((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / L2, 0.0, 1.0)
        near |= np.hypot(px - (ax + t * (bx - ax)), py - (ay + t * (by - ay))) <= d
    return near


def _union(tris, W, H, **kw):
    covered, unsure = np.zeros((H, W), bool), np.zeros((H, W), bool)
    for xs, ys in tris:
        c, u = reference_coverage(xs, ys, W, H, **kw)
        covered |= c
        unsure |= u
    return covered, unsure


# ---- scenes ------------------------------------------------------------------------------------

WHITE = Material(ambient=1.0, diffuse=0.0, specular=0.0, shininess=1.0)
AMBIENT = (Light(kind="directional", direction=(0.0, 0.0, -1.0), ambient=1.0, diffuse=0.0, specular=0.0),)
#: World z of the triangles of the orthographic scenes (the camera is at z = 10).
Z0 = 0.0


def ortho_camera(W: int, H: int) -> Camera:
    """One world unit per pixel: window x = world x, window y = H − world y."""
    return Camera(projection="orthographic", eye=(W / 2, H / 2, 10.0), target=(W / 2, H / 2, 0.0),
                  ortho_height=float(H), width=W, height=H, near=1.0, far=20.0)


def persp_camera(W: int, H: int, fov: float) -> Camera:
    return Camera(projection="perspective", eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y=fov,
                  width=W, height=H, near=0.1, far=1000.0)


def persp_window(P, cam: Camera, k: int):
    """Window coordinates (sample grid of W·k × H·k) of world points P [n, 3] under ``persp_camera``, float64."""
    P = np.asarray(P, np.float64)
    t = 1.0 / math.tan(math.radians(cam.fov_y) / 2)
    W, H = cam.width * k, cam.height * k
    xn = P[:, 0] * (t / cam.aspect) / -P[:, 2]
    yn = P[:, 1] * t / -P[:, 2]
    return (xn * 0.5 + 0.5) * W, (0.5 - yn * 0.5) * H


def scene_of(P, cam: Camera, **render):
    P = np.asarray(P, np.float64).reshape(-1, 3)
    F = np.arange(len(P)).reshape(-1, 3)
    mesh = Mesh(P, F, None, None, "tris")
    obj = SceneObject(mesh=mesh, normals="face", material=WHITE)
    return make_scene(objects=(obj,), lights=AMBIENT, camera=cam, shading="flat", cull="none", **render)


def render_scene(scene):
    backend = phongref.BACKENDS["raster"]
    with RasterRenderer(scene, device=backend.device(None), backend=backend) as r:
        return r.render(), dict(r.info)


def samples_from_image(img, k: int):
    """[H, W] covered-sample counts of an ambient-only image (pixel = count / k²)."""
    return np.rint(np.asarray(img[..., 0], np.float64) * k * k).astype(np.int64)


def counts_from_mask(mask, k: int):
    H, W = mask.shape[0] // k, mask.shape[1] // k
    return mask.reshape(H, k, W, k).sum(axis=(1, 3))


def check_image(img, cam: Camera, k: int, covered, unsure):
    """Shape, finiteness, grey, and the covered-sample count per pixel where every sample is sure."""
    assert img.shape == (cam.height, cam.width, 3) and img.dtype == np.float32
    assert np.isfinite(img).all()
    assert np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 0], img[..., 2])
    got = samples_from_image(img, k)
    assert np.allclose(img[..., 0] * k * k, got, atol=1e-4)  # a whole number of samples per pixel
    want = counts_from_mask(covered, k)
    sure = ~counts_from_mask(unsure, k).astype(bool)
    bad = np.argwhere(sure & (got != want))
    assert len(bad) == 0, f"{len(bad)} pixels differ, first (row, col) {bad[:5].tolist()}: " \
                          f"got {got[tuple(bad[0])]}, want {want[tuple(bad[0])]}"
    # steer generation toward frames with covered samples the check can decide (most awkward
    # triangles cover nothing; a property that only ever sees blank frames checks little)
    if currently_in_test_context():
        target(float(np.count_nonzero(sure & (want > 0))), label="checked covered pixels")
    return int(sure.sum())


# ---- strategies --------------------------------------------------------------------------------

def grid(lo: float, hi: float):
    """Numbers on the 1/16 grid in [lo, hi], pixel centres (i + 0.5) often: ties on every edge kind."""
    sixteenths = st.integers(math.ceil(lo * 16), math.floor(hi * 16)).map(lambda v: v / 16.0)
    a, b = math.ceil(lo - 0.5), math.floor(hi - 0.5)
    return st.one_of(sixteenths, st.integers(a, b).map(lambda v: v + 0.5)) if a <= b else sixteenths


def off_grid(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def triangle(draw, W: int, H: int, coord):
    """One awkward triangle in window space (pixels): generic, axis-aligned edges, tiny (sub-pixel),
    needle, zero-area (collinear or repeated vertices), a sliver or huge (vertices far off screen)."""
    kind = draw(st.sampled_from(["generic", "aligned", "tiny", "needle", "collinear", "repeated", "sliver", "huge"]))
    if kind == "huge":
        pts = [(draw(coord(-40 * W, 41 * W)), draw(coord(-40 * H, 41 * H))) for _ in range(3)]
    else:
        pts = [(draw(coord(-2, W + 2)), draw(coord(-2, H + 2)))]
    if kind == "generic":
        pts += [(draw(coord(-2, W + 2)), draw(coord(-2, H + 2))) for _ in range(2)]
    elif kind == "aligned":  # a horizontal and a vertical edge (through pixel centres, often)
        pts += [(draw(coord(-2, W + 2)), pts[0][1]), (pts[0][0], draw(coord(-2, H + 2)))]
    elif kind == "tiny":  # smaller than a pixel
        pts += [(pts[0][0] + draw(coord(-1, 1)), pts[0][1] + draw(coord(-1, 1))) for _ in range(2)]
    elif kind == "needle":  # two vertices (almost) together, the third far
        far = (draw(coord(-2, W + 2)), draw(coord(-2, H + 2)))
        pts += [(pts[0][0] + draw(coord(-0.25, 0.25)), pts[0][1] + draw(coord(-0.25, 0.25))), far]
    elif kind == "collinear":
        d = (draw(coord(-W, W)), draw(coord(-H, H)))
        s, t = draw(st.integers(-3, 3)), draw(st.integers(-3, 3))
        pts += [(pts[0][0] + s * d[0] / 2, pts[0][1] + s * d[1] / 2),
                (pts[0][0] + t * d[0] / 4, pts[0][1] + t * d[1] / 4)]
    elif kind == "repeated":
        pts += [pts[0], (draw(coord(-2, W + 2)), draw(coord(-2, H + 2)))]
    elif kind == "sliver":  # a long thin triangle: the third vertex a little off the first two's line
        b = (draw(coord(-2, W + 2)), draw(coord(-2, H + 2)))
        t = draw(st.sampled_from([0.25, 0.5, 0.75]))
        off = draw(coord(-0.5, 0.5))
        pts += [b, (pts[0][0] + t * (b[0] - pts[0][0]) + off, pts[0][1] + t * (b[1] - pts[0][1]) - off)]
    order = draw(st.permutations(range(3)))
    return [pts[i] for i in order]


render_options = st.fixed_dictionaries({
    "precision": st.sampled_from(["single", "double"]),
    "depth": st.sampled_from(["standard", "reversed", "linear"]),
    "ssaa": st.integers(1, 4),
    "origin": st.sampled_from(["camera", "world"]),
    "pixel_offset": st.sampled_from([0.5, 0.0]),
})
sizes = st.tuples(st.integers(4, 24), st.integers(4, 24))
#: Image sides of the exact regime: powers of two, so that the camera's matrix (1 / half the side)
#: and the viewport are exact and window coordinates are the world's (10 × 14 would round).
exact_sizes = st.tuples(st.sampled_from([4, 8, 16, 32]), st.sampled_from([4, 8, 16, 32]))


def _window_to_world_ortho(pts, H: int, zs=(Z0, Z0, Z0)):
    return [(x, H - y, z) for (x, y), z in zip(pts, zs)]


def _ortho_case(data, coord):
    W, H = data.draw(exact_sizes if coord is grid else sizes, label="size")
    tris = data.draw(st.lists(triangle(W, H, coord), min_size=1, max_size=4), label="triangles")
    # the same triangles again (up to 12 layers: the depth pass's atomic fallback for deep overlap)
    tris = tris * data.draw(st.sampled_from([1, 1, 1, 2, 12]), label="layers")
    # depths per vertex (tilted and edge-on-in-depth triangles; the coverage does not depend on them)
    depths = data.draw(st.lists(st.tuples(*[st.sampled_from([Z0, -3.0, 2.5, -8.0])] * 3),
                                min_size=len(tris), max_size=len(tris)), label="depths")
    opts = data.draw(render_options, label="render")
    return W, H, tris, opts, depths


def _check_ortho(W, H, tris, opts, depths=None, *, on_grid: bool):
    cam = ortho_camera(W, H)
    k = opts["ssaa"]
    depths = depths or [(Z0, Z0, Z0)] * len(tris)
    P = [p for t, zs in zip(tris, depths) for p in _window_to_world_ortho(t, H, zs)]
    img, info = render_scene(scene_of(P, cam, **opts))
    shift = 0.5 - opts["pixel_offset"]  # samples at pixel corners: the geometry moves by half a pixel
    win = [([(x + shift / k) * k for x, _ in t], [(y + shift / k) * k for _, y in t]) for t in tris]
    single = opts["precision"] == "single"
    rounding = 2.0 ** -24 if single else 2.0 ** -53
    if on_grid:
        covered, unsure = _union(win, W * k, H * k, rounding=rounding)
    else:
        scale = max(W * k, H * k, *(abs(v) for xs, ys in win for v in (*xs, *ys)))
        covered, unsure = _union(win, W * k, H * k, eps=16 * rounding * scale, rounding=rounding)
    check_image(img, cam, k, covered, unsure)
    if on_grid and max(abs(v) for xs, ys in win for v in (*xs, *ys)) < 256:
        assert not unsure.any()  # small exact cases are checked at every sample, ties included
    return info


# ---- the properties ----------------------------------------------------------------------------

@pytest.mark.parametrize("precision", ["single", "double"])
def test00_the_issue_sliver_against_the_reference(precision):
    """Issue 21's repro through the reference: a sliver that reaches the depth pass and covers no
    sample centre (the reference agrees: nothing) is an image of background."""
    tris = [[(15.6875, 15.0), (23.0625, 23.25), (48.125, 51.5625)]]
    opts = {"precision": precision, "depth": "standard", "ssaa": 1, "origin": "camera", "pixel_offset": 0.5}
    info = _check_ortho(64, 64, tris, opts, on_grid=True)
    assert info["covered"] == 0 and info["fragments"] > 0
    assert not reference_coverage(*zip(*tris[0]), 64, 64)[0].any()


@examples()
@given(data=st.data())
def test01_exact_coverage_on_the_sixteenth_pixel_grid(data):
    """Vertices on the 1/16-pixel grid, orthographic, one unit per pixel: the image is the
    reference coverage at every sample, ties included."""
    _check_ortho(*_ortho_case(data, grid), on_grid=True)


@examples()
@given(data=st.data())
def test02_coverage_off_the_grid(data):
    """Vertices anywhere (floats): every sample whose answer rounding cannot change is the reference's."""
    _check_ortho(*_ortho_case(data, off_grid), on_grid=False)


@st.composite
def perspective_case(draw):
    """Triangles in front of a perspective camera at the origin looking down −z: awkward ones in
    window space lifted to a random depth each, and edge-on planes (through the eye)."""
    W, H = draw(sizes)
    fov = draw(st.sampled_from([20.0, 60.0, 120.0]))
    cam = persp_camera(W, H, fov)
    t = 1.0 / math.tan(math.radians(fov) / 2)
    tris = []
    for _ in range(draw(st.integers(1, 3))):
        if draw(st.booleans()):  # window points lifted to depths: any triangle the strategy makes
            pts = draw(triangle(W, H, off_grid))
            zs = [-draw(st.floats(0.5, 50.0)) for _ in range(3)]
            if draw(st.booleans()):
                zs = [zs[0]] * 3  # parallel to the image plane
            tri = []
            for (x, y), z in zip(pts, zs):
                xn, yn = 2 * x / W - 1, 1 - 2 * y / H
                tri.append((xn * -z * cam.aspect / t, yn * -z / t, z))
        else:  # edge-on: three points of a plane through the eye (its image is a line)
            d = np.array([draw(st.floats(-1, 1)), draw(st.floats(-1, 1)), -1.0])
            e = np.array([draw(st.floats(-1, 1)), draw(st.floats(-1, 1)), 0.0])
            tri = [tuple(draw(st.floats(0.5, 30.0)) * d + draw(st.floats(-5, 5)) * e) for _ in range(3)]
        tris.append(tri)
    return cam, tris, draw(render_options)


@examples()
@given(case=perspective_case())
def test03_perspective_coverage(case):
    """Perspective: slivers, needles, sub-pixel and edge-on triangles at random depths."""
    cam, tris, opts = case
    k = opts["ssaa"]
    img, _ = render_scene(scene_of([p for t in tris for p in t], cam, **opts))
    shift = 0.5 - opts["pixel_offset"]  # in samples (as render.pixel_offset moves the window)
    win = [tuple(c + shift for c in persp_window(t, cam, k)) for t in tris]
    single = opts["precision"] == "single"
    rounding = 2.0 ** -24 if single else 2.0 ** -53
    scale = max(cam.width * k, cam.height * k, *(abs(v) for xs, ys in win for v in (*xs, *ys)))
    covered, unsure = _union(win, cam.width * k, cam.height * k, eps=64 * rounding * scale, rounding=rounding)
    check_image(img, cam, k, covered, unsure)


@st.composite
def anywhere_case(draw):
    """Triangles anywhere around a perspective camera: behind the eye, across the near plane, beyond
    the far plane, through the eye itself, enormous."""
    W, H = draw(sizes)
    cam = persp_camera(W, H, draw(st.sampled_from([30.0, 90.0, 170.0])))
    coord = st.one_of(st.floats(-3, 3), st.floats(-1e6, 1e6), st.sampled_from([0.0, -0.1, 0.1, -1000.0, 1e-30]))
    n = draw(st.integers(1, 4))
    P = [(draw(coord), draw(coord), draw(coord)) for _ in range(3 * n)]
    return cam, P, draw(render_options), draw(st.sampled_from(["flat", "gouraud", "phong"]))


@examples()
@given(case=anywhere_case())
def test04_anywhere_the_image_is_finite_and_in_range(case):
    """Any triangle around the camera, in every shading mode: the right shape, finite, each pixel
    a whole number of covered samples of the constant colour (or, shaded, within [0, 1])."""
    cam, P, opts, shading = case
    scene = scene_of(P, cam, **opts).with_render(shading=shading)
    img, info = render_scene(scene)
    assert img.shape == (cam.height, cam.width, 3) and np.isfinite(img).all()
    assert img.min() >= 0.0 and img.max() <= 1.0
    k = opts["ssaa"]
    assert info["covered"] <= cam.width * cam.height * k * k
    if shading == "flat":
        assert np.allclose(img[..., 0] * k * k, samples_from_image(img, k), atol=1e-4)


# ---- conformance (piglit-style): shared edges once, whole-pixel translations ---------------------

@st.composite
def quad(draw, W: int, H: int, on_grid: bool = True):
    """Four points on the 1/16 grid (or anywhere) forming a convex quad (either orientation)."""
    cx, cy = draw(grid(2, W - 2)), draw(grid(2, H - 2))
    angles = sorted(draw(st.lists(st.floats(0, 2 * math.pi, exclude_max=True), min_size=4, max_size=4,
                                  unique=True)))
    radii = [draw(grid(0.5, max(W, H))) for _ in range(4)]
    snap = (lambda v: round(v * 16) / 16) if on_grid else (lambda v: v)
    pts = [(snap(cx + r * math.cos(a)), snap(cy + r * math.sin(a))) for r, a in zip(radii, angles)]
    if draw(st.booleans()):
        pts = pts[::-1]
    return pts


def _strictly_convex(pts) -> bool:
    p = np.asarray(pts, np.float64)
    u = [p[(i + 1) % 4] - p[i] for i in range(4)]
    turns = [u[i][0] * u[(i + 1) % 4][1] - u[i][1] * u[(i + 1) % 4][0] for i in range(4)]
    return all(t > 0 for t in turns) or all(t < 0 for t in turns)


def _inside_quad(pts, W, H, margin: float = 0.0):
    """Pixel centres strictly inside the convex quad, farther than ``margin`` pixels from its sides."""
    p = np.asarray(pts, np.float64)
    py, px = np.mgrid[0:H, 0:W].astype(np.float64) + 0.5
    es = []
    for i in range(4):
        d = p[(i + 1) % 4] - p[i]
        es.append((d[0] * (py - p[i, 1]) - d[1] * (px - p[i, 0])) / math.hypot(*d))
    return np.logical_and.reduce([e > margin for e in es]) | np.logical_and.reduce([e < -margin for e in es])


def _counts(P, cam, precision):
    scene = scene_of(P, cam, precision=precision)
    front, back = coverage_counts(scene)
    return front.astype(np.int64) + back


@examples(ci=40, slow=1500)
@given(data=st.data())
def test05_two_triangles_sharing_an_edge_cover_their_quad_once(data):
    """A convex quad on the 1/16 grid split along either diagonal: every pixel centre inside it is
    covered exactly once, none twice, and each triangle covers what the reference says."""
    W, H = data.draw(exact_sizes)
    pts = data.draw(quad(W, H))
    assume(_strictly_convex(pts))
    diagonal = data.draw(st.sampled_from([0, 1]))
    a, b, c, d = pts[diagonal:] + pts[:diagonal]
    tris = [(a, b, c), (a, c, d)]
    cam = ortho_camera(W, H)
    precision = data.draw(st.sampled_from(["single", "double"]))
    counts = _counts([(x, H - y, Z0) for t in tris for x, y in t], cam, precision)
    assert counts.max() <= 1
    assert np.all(counts[_inside_quad(pts, W, H)] == 1)
    want = sum(reference_coverage([p[0] for p in t], [p[1] for p in t], W, H)[0].astype(np.int64) for t in tris)
    assert np.array_equal(counts, want)


@examples(ci=40, slow=1500)
@given(data=st.data())
def test06_whole_pixel_translation_translates_coverage(data):
    """Moving a triangle by whole pixels (world units of the one-unit-per-pixel camera) moves its
    coverage by exactly as many pixels."""
    W, H = 16, 16
    tri = data.draw(triangle(W, H, grid))
    dx, dy = data.draw(st.integers(-8, 8)), data.draw(st.integers(-8, 8))
    precision = data.draw(st.sampled_from(["single", "double"]))
    cam = ortho_camera(W + 16, H + 16)  # 8 pixels of margin on every side
    P = [(x + 8, (H + 16) - (y + 8), Z0) for x, y in tri]
    base = _counts(P, cam, precision)
    assume(base.any())  # a blank frame translated is blank: nothing to compare
    moved = _counts([(x + dx, y - dy, z) for x, y, z in P], cam, precision)
    shifted = np.zeros_like(base)
    src = base[max(0, -dy):base.shape[0] - max(0, dy), max(0, -dx):base.shape[1] - max(0, dx)]
    shifted[max(0, dy):max(0, dy) + src.shape[0], max(0, dx):max(0, dx) + src.shape[1]] = src
    # compare where neither image's coverage can have left the frame
    inner = np.zeros_like(base, bool)
    inner[8:-8, 8:-8] = True
    assert np.array_equal(np.where(inner, moved, 0), np.where(inner, shifted, 0))


@examples(ci=30, slow=1000)
@given(data=st.data())
def test07_fans_of_a_convex_polygon_are_watertight(data):
    """A convex polygon on the 1/16 grid fanned from a random vertex: its interior covered once."""
    W, H = data.draw(exact_sizes)
    cx, cy = W / 2, H / 2
    n = data.draw(st.integers(5, 12))
    angles = np.sort(np.asarray(data.draw(st.lists(st.floats(0, 2 * math.pi, exclude_max=True), min_size=n,
                                                   max_size=n, unique=True))))
    r = data.draw(grid(1.0, max(W, H)))
    pts = np.round(np.stack([cx + r * np.cos(angles), cy + r * np.sin(angles)], -1) * 16) / 16
    pts = np.unique(pts, axis=0)
    if len(pts) < 3:
        return
    order = np.argsort(np.arctan2(pts[:, 1] - cy, pts[:, 0] - cx))
    pts = pts[order]
    start = data.draw(st.integers(0, len(pts) - 1))
    pts = np.roll(pts, -start, axis=0)
    tris = [(pts[0], pts[i], pts[i + 1]) for i in range(1, len(pts) - 1)]
    cam = ortho_camera(W, H)
    counts = _counts([(x, H - y, Z0) for t in tris for x, y in t], cam, "single")
    want = sum(reference_coverage([p[0] for p in t], [p[1] for p in t], W, H)[0].astype(np.int64) for t in tris)
    assert np.array_equal(counts, want)
    # snapped to the grid, close points can make a reflex vertex: then the fan may overlap itself
    u = np.roll(pts, -1, axis=0) - pts
    turns = u[:, 0] * np.roll(u, -1, axis=0)[:, 1] - u[:, 1] * np.roll(u, -1, axis=0)[:, 0]
    if (turns > 0).all():
        assert counts.max() <= 1


@pytest.mark.parametrize("precision", ["single", "double"])
def test08_the_reference_fill_rule_in_closed_form(precision):
    """The numpy reference itself, on cases decided by hand: a unit square split in two covers its
    pixel once; a pixel centre on a shared edge once; top-left ownership of the square's border."""
    # the square [1, 3]² (window), pixel centres 1.5 and 2.5 inside, 0.5 and 3.5 outside
    a, b, c, d = (1.0, 1.0), (3.0, 1.0), (3.0, 3.0), (1.0, 3.0)
    one, _ = reference_coverage([a[0], b[0], c[0]], [a[1], b[1], c[1]], 5, 5)
    two, _ = reference_coverage([a[0], c[0], d[0]], [a[1], c[1], d[1]], 5, 5)
    total = one.astype(int) + two
    assert total[1:3, 1:3].tolist() == [[1, 1], [1, 1]] and total.sum() == 4
    # the square [0.5, 2.5]²: its corners are pixel centres; of its border it owns two sides only
    a, b, c, d = (0.5, 0.5), (2.5, 0.5), (2.5, 2.5), (0.5, 2.5)
    one, _ = reference_coverage([a[0], b[0], c[0]], [a[1], b[1], c[1]], 4, 4)
    two, _ = reference_coverage([a[0], c[0], d[0]], [a[1], c[1], d[1]], 4, 4)
    total = one.astype(int) + two
    assert total.max() == 1 and total.sum() == 4  # 3×3 centres on or inside, a 2×2 block owned
    # and the rasterizer agrees
    cam = ortho_camera(4, 4)
    counts = _counts([(x, 4 - y, Z0) for t in ((a, b, c), (a, c, d)) for x, y in t], cam, precision)
    assert np.array_equal(counts, total)


@examples(ci=40, slow=1500)
@given(data=st.data())
def test09_a_shared_edge_off_the_grid_is_watertight(data):
    """The same off the grid (any float vertices): the shared diagonal has no crack and no double
    hit at all — both triangles evaluate it from the same endpoints in the same order — and inside
    the quad, away from its outer sides by more than rounding, every pixel centre is covered once."""
    W, H = data.draw(sizes)
    if data.draw(st.booleans()):
        pts = data.draw(quad(W, H, on_grid=False))
        diagonal = data.draw(st.sampled_from([0, 1]))
        a, b, c, d = pts[diagonal:] + pts[:diagonal]
    else:  # the diagonal through pixel centres (a line of rational slope), its endpoints anywhere on it
        px, py = data.draw(st.integers(0, W - 1)) + 0.5, data.draw(st.integers(0, H - 1)) + 0.5
        u = (data.draw(st.integers(-3, 3)), data.draw(st.integers(1, 3)))
        u = u if data.draw(st.booleans()) else (u[1], u[0])
        t0, t1 = data.draw(st.floats(-4 * max(W, H), -0.5)), data.draw(st.floats(0.5, 4 * max(W, H)))
        a, c = (px + t0 * u[0], py + t0 * u[1]), (px + t1 * u[0], py + t1 * u[1])
        n = (-u[1], u[0])
        s0, s1 = data.draw(st.floats(0.3, 2 * max(W, H))), data.draw(st.floats(0.3, 2 * max(W, H)))
        m0, m1 = data.draw(st.floats(0.2, 0.8)), data.draw(st.floats(0.2, 0.8))
        b = (a[0] + m0 * (c[0] - a[0]) + s0 * n[0], a[1] + m0 * (c[1] - a[1]) + s0 * n[1])
        d = (a[0] + m1 * (c[0] - a[0]) - s1 * n[0], a[1] + m1 * (c[1] - a[1]) - s1 * n[1])
        pts = [a, b, c, d]
    assume(_strictly_convex(pts))
    precision = data.draw(st.sampled_from(["single", "double"]))
    counts = _counts([(x, H - y, Z0) for t in ((a, b, c), (a, c, d)) for x, y in t], ortho_camera(W, H), precision)
    assert counts.max() <= 1
    assert np.all(counts[_inside_quad(pts, W, H, margin=1e-3)] == 1)


@pytest.mark.slow
def test10_exhaustive_profile_is_active():
    """PHONGREF_SLOW=1 switches the properties above to the many-example profile."""
    assert SLOW and examples().max_examples == N_SLOW
