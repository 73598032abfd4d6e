"""Measuring a candidate image against a reference: every metric, on the pixels the verdict judges.

Contract
--------
:func:`measure` returns the metrics of :data:`phongref.metrics.METRICS` for a
:class:`~phongref.imageio.LoadedImage` against a linear reference, in the candidate's own
encoding and bit depth (a 16-bit file as the 8-bit file it rounds to: :func:`judged_bits`).
Coverage is what each image shows: the pixels whose value differs from the
scene's background by more than one code (a background one code off, or dithered, is background);
a covered pixel within one code of the background counts as uncovered in both.

What a conformant GPU may do is tolerated (:class:`EdgeTolerance`, from :func:`edge_tolerance`):
GPUs snap window coordinates to a sub-pixel grid (:data:`~.thresholds.SNAP_BITS`), which moves every
edge by up to :func:`~.thresholds.snap_tolerance` pixel, so a pixel whose centre lies that close to
an edge of the scene's triangles — internal edges too, not only silhouettes — may take the value of
either triangle sharing it (the value the reference has at a neighbouring pixel that triangle
covers, or the background). Everything else is judged exactly.

:func:`judged` is the set of pixels a verdict's failed conditions judge, and :func:`squared_error`
the mean squared difference over it: the diagnosis ranks causes on the same pixels the verdict
judges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..imageio import LoadedImage, encode, quantize
from ..metrics import LSB, compare, interior, share, silhouette_band
from .thresholds import SNAP_BITS, snap_tolerance

__all__ = ["measure", "EdgeTolerance", "edge_tolerance", "edge_hits", "judged", "squared_error", "shown",
           "judged_bits"]

#: The 8 neighbours of a pixel, (dy, dx).
_NEIGHBOURS = tuple((dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx)


def _codes(linear: np.ndarray, encoding: str, bits: int) -> np.ndarray:
    return quantize(encode(linear, encoding), bits)


def judged_bits(bits: int) -> int:
    """The bit depth a ``bits``-bit file's codes are judged at: its own, up to 8. A 16-bit file is
    judged as the 8-bit file it rounds to (its values rounded to 8-bit codes, then within one code):
    the suite's standard is agreement to 8-bit rounding and float data is judged to 1/255, so a file
    more precise than either is not held 256 times as tight, and an 8-bit image widened to 16 bits
    (v · 257) scores exactly what its 8-bit file does."""
    return min(bits, 8)


def shown(candidate: LoadedImage, image: np.ndarray, background) -> np.ndarray:
    """[H, W] bool: pixels of ``image`` (linear) that differ from the background by more than one
    code as the candidate would store them (a background one code off, or dithered, is background)."""
    bg = np.asarray(background, dtype=np.float64).reshape(1, 1, 3)
    if candidate.bits:
        bits = judged_bits(candidate.bits)
        return (np.abs(_codes(image, candidate.encoding, bits) - _codes(bg, candidate.encoding, bits)) > 1).any(-1)
    return (np.abs(np.clip(image, 0.0, 1.0) - np.clip(bg, 0.0, 1.0)) > LSB + 1e-9).any(-1)


# ---- the edges a GPU may move -------------------------------------------------------------------

@dataclass(frozen=True)
class EdgeTolerance:
    """Which other value each pixel near an edge may take: pixel ``pixel[k]`` (a flat index) may take
    the reference's value at pixel ``other[k]`` (one of its 8 neighbours). ``near`` [H, W] bool: the
    pixels within ``tolerance`` pixel of an edge; ``bits``: the snapping it allows for."""

    pixel: np.ndarray
    other: np.ndarray
    near: np.ndarray
    tolerance: float
    bits: int

    @property
    def share(self) -> float:
        """The fraction of the frame's pixels within the tolerance of an edge."""
        return float(self.near.mean())


def edge_hits(xs: np.ndarray, ys: np.ndarray, width: int, height: int, tol: float):
    """The pixel centres within ``tol`` (< 0.25) pixel of segments: ``xs``, ``ys`` [E, 2] window
    coordinates of each segment's ends (pixel centres at i + 0.5, row 0 at the top). Returns
    (segment index [K], flat pixel index [K]), every pair once per axis that finds it.

    Along the longer axis of a segment, each pixel column (or row) it spans has one centre that
    can be that close (within tol·√2 < 0.5 of the line's crossing), so the candidates are counted,
    not searched."""
    seg_out, pix_out = [], []
    for axis in (0, 1):  # 0: mostly horizontal segments walk columns; 1: mostly vertical walk rows
        u, v = (xs, ys) if axis == 0 else (ys, xs)
        du, dv = u[:, 1] - u[:, 0], v[:, 1] - v[:, 0]
        longer = (np.abs(du) >= np.abs(dv)) if axis == 0 else (np.abs(du) > np.abs(dv))
        pick = np.flatnonzero(longer & (np.abs(du) > 0))
        if not len(pick):
            continue
        lo = np.ceil(np.minimum(u[pick, 0], u[pick, 1]) - tol - 0.5).astype(np.int64)
        hi = np.floor(np.maximum(u[pick, 0], u[pick, 1]) + tol - 0.5).astype(np.int64)
        limit = width if axis == 0 else height
        lo, hi = np.maximum(lo, 0), np.minimum(hi, limit - 1)
        n = np.maximum(hi - lo + 1, 0)
        seg = np.repeat(pick, n)
        step = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        i = np.repeat(lo, n) + step
        uc = i + 0.5
        t_line = (uc - u[seg, 0]) / du[seg]
        vline = v[seg, 0] + t_line * dv[seg]
        j = np.floor(vline).astype(np.int64)
        vc = j + 0.5
        # distance from the centre (uc, vc) to the segment
        pu, pv = uc - u[seg, 0], vc - v[seg, 0]
        L2 = du[seg] ** 2 + dv[seg] ** 2
        t = np.clip((pu * du[seg] + pv * dv[seg]) / L2, 0.0, 1.0)
        d2 = (pu - t * du[seg]) ** 2 + (pv - t * dv[seg]) ** 2
        other_limit = height if axis == 0 else width
        keep = (d2 <= tol * tol) & (j >= 0) & (j < other_limit)
        x, y = (i, j) if axis == 0 else (j, i)
        seg_out.append(seg[keep])
        pix_out.append((y * width + x)[keep])
    if not seg_out:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(seg_out), np.concatenate(pix_out)


def edge_tolerance(scene, *, bits: int = SNAP_BITS, ids: np.ndarray | None = None) -> EdgeTolerance:
    """What snapping to ``bits`` sub-pixel bits may change in ``scene``'s reference.

    The edges are the scene's triangles in window coordinates, as the rasterizer computes them
    (:func:`phongref.raster.vertex.project` of the assembled world-space vertices; a triangle with a
    vertex at or behind the eye plane is left out: its window coordinates mean nothing), and the
    visible triangle per pixel is the rasterizer's (:func:`phongref.inspection.triangle_ids`). A pixel
    within :func:`~.thresholds.snap_tolerance` of an edge of triangle t may take the value of its
    neighbour pixels that show t or the background.
    """
    cam = scene.camera
    W, H = cam.width, cam.height
    tol = snap_tolerance(bits)
    empty = np.zeros(0, np.int64)
    if tol <= 0:  # no allowance: nothing rendered, nothing assembled (the light install can ask it)
        return EdgeTolerance(empty, empty, np.zeros((H, W), bool), tol, bits)
    from ..camera import projection_matrix, view_matrix
    from ..geometry import assemble, requirements
    from ..inspection import triangle_ids
    from ..raster.vertex import project

    if ids is None:
        ids = triangle_ids(scene)
    g = assemble(scene, requirements(scene, shading="flat"))
    P = np.c_[g.vertices, np.ones(len(g.vertices))] @ (projection_matrix(cam) @ view_matrix(cam)).T
    front = P[:, 3] > 1e-9 * np.abs(P[:, :3]).max(initial=1.0)
    x, y, _, _ = project(None, tuple(P.T), W, H, 0.5 - scene.render.pixel_offset)
    snap = getattr(scene.render, "snap_bits", 0)
    if snap:  # the reference's own snapping (render.snap_bits), as the rasterizer rounds (its edges are there)
        x, y = np.round(x * 2.0 ** snap) / 2.0 ** snap, np.round(y * 2.0 ** snap) / 2.0 ** snap
    faces = g.faces[front[g.faces].all(1)]
    tri = np.flatnonzero(front[g.faces].all(1))
    a, b = faces, np.roll(faces, -1, axis=1)  # edges (0,1), (1,2), (2,0)
    xs = np.stack([x[a].ravel(), x[b].ravel()], 1)
    ys = np.stack([y[a].ravel(), y[b].ravel()], 1)
    owner = np.repeat(tri, 3)
    seg, pix = edge_hits(xs, ys, W, H, tol)
    near = np.zeros(H * W, bool)
    near[pix] = True
    flat_ids = ids.ravel()
    pixel, other = [], []
    py, px = np.divmod(pix, W)
    for dy, dx in _NEIGHBOURS:
        qy, qx = py + dy, px + dx
        inside = (qy >= 0) & (qy < H) & (qx >= 0) & (qx < W)
        q = np.where(inside, qy * W + qx, 0)
        show = flat_ids[q]
        ok = inside & ((show == owner[seg]) | (show < 0))
        pixel.append(pix[ok])
        other.append(q[ok])
    keys = np.unique(np.concatenate(pixel) * (H * W) + np.concatenate(other))
    return EdgeTolerance(keys // (H * W), keys % (H * W), near.reshape(H, W), tol, bits)


# ---- the metrics ----------------------------------------------------------------------------------

def _within_one_code(candidate: LoadedImage, stored: np.ndarray, reference: np.ndarray, half: float) -> np.ndarray:
    """Whether the candidate's stored values ``stored`` lie within one code (every channel, at
    :func:`judged_bits`) of ``reference`` encoded and quantized alike, allowing for its step ``half``."""
    bits = judged_bits(candidate.bits)
    codes = quantize(stored, bits)
    lo = _codes(np.clip(reference - half, 0.0, 1.0), candidate.encoding, bits)
    hi = _codes(np.clip(reference + half, 0.0, 1.0), candidate.encoding, bits)
    return ((codes >= lo - 1) & (codes <= hi + 1)).all(-1)


def _close(candidate: LoadedImage, reference: np.ndarray, half: float) -> np.ndarray | None:
    """[H, W] bool: within one code (every channel) of the reference, in the candidate's encoding,
    allowing for the reference's own step ``half``; None for float data without a step (the
    metrics' own test applies)."""
    if candidate.bits:
        return _within_one_code(candidate, candidate.stored, reference, half)
    err = np.abs(np.clip(candidate.pixels, 0.0, 1.0) - np.clip(reference, 0.0, 1.0)).max(-1)
    return err <= LSB + half + 1e-9


def _close_to(candidate: LoadedImage, reference: np.ndarray, half: float, pixel, other) -> np.ndarray:
    """[K] bool: candidate pixel ``pixel[k]`` within one code of the reference's value at ``other[k]``."""
    H, W = reference.shape[:2]
    ref = reference.reshape(-1, 3)[other].reshape(-1, 1, 3)
    if candidate.bits:
        return _within_one_code(candidate, candidate.stored.reshape(-1, 3)[pixel].reshape(-1, 1, 3), ref, half).ravel()
    cand = np.clip(candidate.pixels.reshape(-1, 3)[pixel], 0.0, 1.0)
    return (np.abs(cand - np.clip(ref.reshape(-1, 3), 0.0, 1.0)).max(-1) <= LSB + half + 1e-9)


def measure(candidate: LoadedImage, reference: np.ndarray, background=(0.0, 0.0, 0.0), *, maps: bool = False,
            reference_bits: int | None = None, tolerance: EdgeTolerance | None = None) -> dict:
    """Every metric of ``candidate`` against the linear ``reference`` [H, W, 3].

    ``within_1lsb``: for an integer file, the fraction of pixels whose every channel is within
    one code of the reference encoded and quantized the same way (a 16-bit file as the 8-bit file it
    rounds to: :func:`judged_bits`); for float data, within 1/255 in linear values.
    ``within_1lsb_interior``: the same over the pixels covered in both images
    and not next to a silhouette in either (:func:`phongref.metrics.interior`), the default
    verdict's strict test; ``within_1lsb_silhouette``: the same over the silhouette pixels
    (:func:`phongref.metrics.silhouette_band` of either image's coverage; 1 where there are none).
    With ``tolerance`` (:func:`edge_tolerance`, or a function making it, called only where some pixel
    is not close) a pixel near an edge is close when it is within one code of any value it may take.
    ``iou`` and ``coverage`` / ``coverage_test`` use what each image shows (module docstring). With ``maps``: ``error_map``, ``ssim_map``, ``flip_map``, and the
    ``close_map`` [H, W] bool behind the shares.

    ``reference_bits``: the reference was itself quantized in linear values to this many bits
    (OpenGL's 8-bit framebuffer, :attr:`phongref.backends.Backend.framebuffer_bits`): its true
    value is known to half a step, so "within one code" is within one code of every value that
    step allows (in an sRGB file one linear step near black spans several codes).
    """
    mask_c = shown(candidate, candidate.pixels, background)
    mask_r = shown(candidate, reference, background)
    m = compare(candidate.pixels, reference, mask_test=mask_c, mask_reference=mask_r, maps=maps)
    m["coverage_test"] = float(mask_c.mean())
    half = 0.5 / ((1 << reference_bits) - 1) if reference_bits else 0.0
    close = _close(candidate, reference, half)
    if callable(tolerance):  # made only where some pixel is not close (a passing image needs no rasterizer)
        tolerance = tolerance() if not close.all() else None
    if tolerance is not None and len(tolerance.pixel):
        flat = close.ravel().copy()
        hit = ~flat[tolerance.pixel]
        if hit.any():
            ok = _close_to(candidate, reference, half, tolerance.pixel[hit], tolerance.other[hit])
            flat[tolerance.pixel[hit][ok]] = True
        close = flat.reshape(close.shape)
    m["within_1lsb"] = float(np.mean(close))
    m["within_1lsb_interior"] = share(close, interior(mask_c, mask_r))
    band = silhouette_band(mask_c) | silhouette_band(mask_r)
    m["within_1lsb_silhouette"] = share(close, band) if band.any() else 1.0
    if maps:
        m["close_map"] = close
    return m


# ---- the pixels judged ----------------------------------------------------------------------------

def judged(failures, mask_test: np.ndarray, mask_reference: np.ndarray) -> np.ndarray:
    """[H, W] bool: the pixels the failed conditions judge — the interior (``within_1lsb_interior``),
    the silhouettes (``iou``, ``within_1lsb_silhouette``), every pixel (anything else: ``ssim``, a
    blank image, a bound the user added); every pixel when nothing failed."""
    names = {f.split(" ", 1)[0] for f in failures}
    h, w = mask_test.shape
    if not names or names - {"within_1lsb_interior", "iou", "within_1lsb_silhouette"}:
        return np.ones((h, w), bool)
    out = np.zeros((h, w), bool)
    if "within_1lsb_interior" in names:
        out |= interior(mask_test, mask_reference)
    if names & {"iou", "within_1lsb_silhouette"}:
        out |= silhouette_band(mask_test) | silhouette_band(mask_reference)
    return out


def squared_error(where: np.ndarray, tolerance: EdgeTolerance | None = None):
    """The mean squared difference (clamped linear values) over the pixels ``where`` [H, W] bool, as a
    function (candidate, reference) → float; a pixel near an edge (``tolerance``) counts with the
    value it may take that is nearest the candidate's. The pixels and their alternatives are
    gathered once: a search measures hundreds of tries with the same function."""
    idx = np.flatnonzero(where.ravel())
    n = len(idx)
    if n == where.size:
        idx = slice(None)  # every pixel: a view, not a gather
    pos = np.full(where.size, -1, np.int64)
    pos[idx] = np.arange(n)  # a pixel's place among those judged
    pixel = other = starts = None
    if tolerance is not None and len(tolerance.pixel):
        keep = pos[tolerance.pixel] >= 0
        order = np.argsort(pos[tolerance.pixel[keep]], kind="stable")
        pixel, other = pos[tolerance.pixel[keep]][order], tolerance.other[keep][order]
        if len(pixel):
            starts = np.flatnonzero(np.r_[True, pixel[1:] != pixel[:-1]])
        else:
            pixel = None

    seen: dict = {}  # the candidate's gathered pixels, by array (most tries share the candidate)

    def error(candidate: np.ndarray, reference: np.ndarray) -> float:
        if not n:
            return 0.0
        key = id(candidate)
        if key not in seen:
            seen.clear()
            a = np.clip(candidate.reshape(-1, 3)[idx], 0.0, 1.0).astype(np.float32)
            seen[key] = (candidate, a, a[pixel] if pixel is not None else None)
        a, a_alt = seen[key][1], seen[key][2]
        flat = reference.reshape(-1, 3)
        diff = a - np.clip(flat[idx], 0.0, 1.0)
        err = np.einsum("ij,ij->i", diff, diff)
        if pixel is not None:
            alt = a_alt - np.clip(flat[other], 0.0, 1.0)
            lowest = np.minimum.reduceat(np.einsum("ij,ij->i", alt, alt), starts)
            at = pixel[starts]
            err[at] = np.minimum(err[at], lowest)
        return float(err.sum(dtype=np.float64) / (3 * n))

    return error
