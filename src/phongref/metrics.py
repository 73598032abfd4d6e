"""Image comparison metrics: SSIM, PSNR, FLIP, absolute errors, 1-LSB agreement (everywhere and
in the interior), coverage IoU.

Images are [H, W, 3] float arrays in linear colour, compared as they are
(clamped to [0, 1], the range every backend writes) unless a case says otherwise.
"""

from __future__ import annotations

import contextlib
import contextvars

import numpy as np

__all__ = ["compare", "ssim", "psnr", "flip", "coverage_iou", "silhouette_band", "interior", "share", "percent", "LSB", "METRICS", "RECORDED", "MEANINGS",
           "without_flip"]

#: The metrics of a comparison (and of each diagnosis entry), in JSON order.
#: ``within_1lsb_silhouette`` is measured for another renderer's image only
#: (:func:`phongref.comparison.measure`): the share of the silhouette pixels within one code.
METRICS = ("ssim", "psnr", "flip", "max_abs", "mean_abs", "within_1lsb", "within_1lsb_interior", "iou",
           "within_1lsb_silhouette")
#: What a case's record (JSON, report) keeps: the metrics and the two coverages.
RECORDED = METRICS + ("coverage", "coverage_test")
#: What each of :data:`RECORDED` measures, in a sentence (the report's glossary).
MEANINGS = {
    "ssim": "structural similarity of the two images (1 = the same structure; skimage's SSIM on the linear values)",
    "psnr": "peak signal-to-noise ratio in dB (higher = closer; infinite for identical images)",
    "flip": "NVIDIA's FLIP perceptual difference (0 = indistinguishable)",
    "max_abs": "the largest difference of any channel at any pixel (linear values, 1 = full scale)",
    "mean_abs": "the mean difference over every channel and pixel",
    "within_1lsb": "the share of all pixels whose every channel is within one 8-bit code (1/255)",
    "within_1lsb_interior": "the same share over the interior: pixels covered in both images with their 3×3 "
                            "neighbourhood covered too (the pixels no fill rule or antialiasing can move)",
    "iou": "intersection over union of the two images' covered pixels (1 = the same silhouette)",
    "within_1lsb_silhouette": "the share of the silhouette pixels (the band on both sides of the coverage edge) "
                              "within one code: measured for another renderer's image",
    "coverage": "the share of the image the reference covers",
    "coverage_test": "the share of the image the image under test covers",
}

#: One step of an 8-bit framebuffer.
LSB = 1.0 / 255.0

#: Whether :func:`compare` measures FLIP (:func:`without_flip` says it is not needed).
_FLIP = contextvars.ContextVar("phongref_measure_flip", default=True)


@contextlib.contextmanager
def without_flip(skip: bool = True):
    """Within the block (when ``skip``), :func:`compare` leaves FLIP out (``flip`` and ``flip_map``
    are None): for a caller that neither judges, prints nor records it. FLIP's evaluation costs as
    much as a whole start of Dr.Jit at 256², so ``phongref compare`` measures it only when asked for
    (a ``flip`` threshold, ``--json``, ``--out``)."""
    token = _FLIP.set(not skip)
    try:
        yield
    finally:
        _FLIP.reset(token)


def _prep(a: np.ndarray, b: np.ndarray):
    a = np.clip(np.asarray(a, dtype=np.float64), 0.0, 1.0)
    b = np.clip(np.asarray(b, dtype=np.float64), 0.0, 1.0)
    if a.shape != b.shape or a.ndim != 3:
        raise ValueError(f"images must both be [H, W, C]: {a.shape} vs {b.shape}")
    return a, b


#: SSIM's parameters (Wang et al. 2004, as scikit-image's ``structural_similarity`` takes them with
#: ``gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1``): the Gaussian
#: window's σ, its truncation (σ multiples: a radius of 5, an 11×11 window) and the constants K1, K2.
SSIM_SIGMA, SSIM_TRUNCATE, SSIM_K1, SSIM_K2 = 1.5, 3.5, 0.01, 0.03
SSIM_RADIUS = int(SSIM_TRUNCATE * SSIM_SIGMA + 0.5)


def _gaussian_window(a: np.ndarray) -> np.ndarray:
    """``a`` [H, W, C] filtered over its two image axes by the normalized 1-D Gaussian of
    :data:`SSIM_SIGMA` (radius :data:`SSIM_RADIUS`), separably, with the border reflected about
    the edge (``d c b a | a b c d | d c b a``): scipy.ndimage's ``gaussian_filter(mode="reflect")``."""
    r = SSIM_RADIUS
    x = np.arange(-r, r + 1, dtype=np.float64)
    w = np.exp(-0.5 / (SSIM_SIGMA * SSIM_SIGMA) * x ** 2)
    w /= w.sum()
    h, wd = a.shape[:2]
    p = np.pad(a, ((r, r), (0, 0), (0, 0)), mode="symmetric")
    rows = w[0] * p[0:h]
    for k in range(1, 2 * r + 1):
        rows += w[k] * p[k:k + h]
    p = np.pad(rows, ((0, 0), (r, r), (0, 0)), mode="symmetric")
    out = w[0] * p[:, 0:wd]
    for k in range(1, 2 * r + 1):
        out += w[k] * p[:, k:k + wd]
    return out


def ssim(a: np.ndarray, b: np.ndarray, *, full: bool = False):
    """Mean SSIM (Wang et al. 2004: Gaussian weights σ = 1.5, data_range = 1), and the map if ``full``.

    Computed here with numpy (separable Gaussian windows, the border reflected), so a comparison
    imports no SciPy; it equals scikit-image's ``structural_similarity(a, b, data_range=1.0,
    channel_axis=2, gaussian_weights=True, sigma=1.5, use_sample_covariance=False)`` (to 1e-6,
    tests/test_metrics.py), including the mean over the map without its 5-pixel border.
    Images narrower than the 11×11 window fall back to 1 − MAE.

    Returns
    -------
    float, or (float, ndarray [H, W]) with ``full=True`` (the map averaged over channels).
    """
    a, b = _prep(a, b)
    r = SSIM_RADIUS
    if min(a.shape[:2]) < 2 * r + 1:
        value = float(1.0 - np.abs(a - b).mean())  # too small for the 11×11 window: fall back to 1 − MAE
        return (value, 1.0 - np.abs(a - b).mean(-1)) if full else value
    ux, uy = _gaussian_window(a), _gaussian_window(b)
    vx = _gaussian_window(a * a) - ux * ux
    vy = _gaussian_window(b * b) - uy * uy
    vxy = _gaussian_window(a * b) - ux * uy
    c1, c2 = SSIM_K1 ** 2, SSIM_K2 ** 2
    smap = ((2 * ux * uy + c1) * (2 * vxy + c2)) / ((ux ** 2 + uy ** 2 + c1) * (vx + vy + c2))
    mean = float(smap[r:-r, r:-r].mean(dtype=np.float64))
    return (mean, smap.mean(axis=-1)) if full else mean


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB for data range 1 (``inf`` for identical images)."""
    a, b = _prep(a, b)
    mse = float(np.mean((a - b) ** 2))
    return float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))


def flip(reference: np.ndarray, test: np.ndarray, *, full: bool = False):
    """Mean LDR FLIP error (NVIDIA ꟻLIP, linear inputs), and the [H, W] error map if ``full``."""
    import flip_evaluator

    a, b = _prep(reference, test)
    emap, mean, _ = flip_evaluator.evaluate(a.astype(np.float32), b.astype(np.float32), "LDR",
                                            inputsRGB=False, applyMagma=False)
    emap = np.asarray(emap, dtype=np.float64).reshape(a.shape[:2])
    return (float(mean), emap) if full else float(mean)


def coverage_iou(mask_a: np.ndarray, mask_b: np.ndarray) -> float:
    """Intersection over union of two coverage masks; 0 when both are empty (blank never agrees)."""
    a, b = np.asarray(mask_a, bool), np.asarray(mask_b, bool)
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def silhouette_band(mask: np.ndarray) -> np.ndarray:
    """[H, W] bool: pixels of ``mask`` with a 4-neighbour outside it, or outside with one inside.

    The band on both sides of a coverage mask's edge, where a polygonal silhouette differs
    from a smooth one and where antialiasing mixes surface and background.
    """
    m = np.pad(np.asarray(mask, bool), 1, mode="edge")
    inner = m[1:-1, 1:-1]
    return (inner != m[:-2, 1:-1]) | (inner != m[2:, 1:-1]) | (inner != m[1:-1, :-2]) | (inner != m[1:-1, 2:])


def percent(fraction: float) -> str:
    """A share as a percentage with one decimal, rounded down: 0.99996 is ``"99.9"``, never
    ``"100.0"`` unless it is all (so a share that falls short never reads as complete)."""
    import math

    return f"{math.floor(1000 * fraction + 1e-9) / 10:.1f}"


def share(close: np.ndarray, where: np.ndarray) -> float:
    """The fraction of the pixels ``where`` that are ``close`` ([H, W] bool each); 0 where there are none."""
    n = int(np.count_nonzero(where))
    return float(np.count_nonzero(close & where) / n) if n else 0.0


def interior(mask_a: np.ndarray, mask_b: np.ndarray) -> np.ndarray:
    """[H, W] bool: the pixels covered in both masks whose 3×3 neighbourhood is covered in both.

    The pixels no fill rule can disagree about: another rasterizer's tie rule or antialiasing
    moves silhouette pixels, never these. The image border counts as covered where the pixel
    beside it is (a surface that fills the frame has no silhouette there). Where no pixel is
    interior (a shape nowhere three pixels wide), the pixels covered in both.
    """
    both = np.asarray(mask_a, bool) & np.asarray(mask_b, bool)
    m = np.pad(both, 1, mode="edge")
    h, w = both.shape
    inner = np.ones_like(both)
    for dy in range(3):
        for dx in range(3):
            inner &= m[dy:dy + h, dx:dx + w]
    return inner if inner.any() else both


def compare(test: np.ndarray, reference: np.ndarray, *, mask_test=None, mask_reference=None,
            maps: bool = False) -> dict:
    """Every metric for one image pair.

    Parameters
    ----------
    test, reference : ndarray, [H, W, 3] float
    mask_test, mask_reference : ndarray, [H, W] bool, optional
        Coverage masks; with both, ``iou`` and ``coverage`` are reported.
    maps : bool
        Also return ``error_map`` (max abs error over channels), ``ssim_map`` and ``flip_map``.

    Returns
    -------
    dict
        ``ssim``, ``psnr``, ``flip`` (None under :func:`without_flip`), ``max_abs``, ``mean_abs``, ``within_1lsb`` (fraction of
        pixels whose every channel is within 1/255), and, when masks are given, ``iou``,
        ``coverage`` (covered fraction of the reference) and ``within_1lsb_interior`` (the
        same fraction over the :func:`interior` pixels; 0 where none is covered in both).
    """
    a, b = _prep(test, reference)
    err = np.abs(a - b).max(axis=-1)
    s, smap = ssim(a, b, full=True)
    f, fmap = flip(b, a, full=True) if _FLIP.get() else (None, None)
    out = {
        "ssim": s, "psnr": psnr(a, b), "flip": f,
        "max_abs": float(err.max()), "mean_abs": float(np.abs(a - b).mean()),
        "within_1lsb": float(np.mean(err <= LSB + 1e-9)),
    }
    if mask_test is not None and mask_reference is not None:
        out["iou"] = coverage_iou(mask_test, mask_reference)
        out["coverage"] = float(np.mean(mask_reference))
        out["within_1lsb_interior"] = share(err <= LSB + 1e-9, interior(mask_test, mask_reference))
    if maps:
        out.update(error_map=err, ssim_map=smap, flip_map=fmap)
    return out
