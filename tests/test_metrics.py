"""Metrics: closed forms first."""

from __future__ import annotations

import numpy as np
import pytest

from phongref.metrics import LSB, compare, coverage_iou, flip, psnr, ssim


def _img(seed=0, shape=(32, 40, 3)):
    return np.random.default_rng(seed).random(shape).astype(np.float32)


def test01_identical_images():
    a = _img()
    m = compare(a, a, mask_test=a[..., 0] > 0.5, mask_reference=a[..., 0] > 0.5)
    assert m["ssim"] == pytest.approx(1.0) and m["psnr"] == float("inf") and m["flip"] == pytest.approx(0.0, abs=1e-6)
    assert m["max_abs"] == 0 and m["within_1lsb"] == 1.0 and m["iou"] == 1.0


def test02_psnr_and_lsb_closed_form():
    a = np.full((16, 16, 3), 0.5)
    b = a + 0.1
    assert psnr(a, b) == pytest.approx(20.0)
    c = a.copy()
    c[:4] += 2 * LSB
    m = compare(c, a)
    assert m["within_1lsb"] == pytest.approx(0.75) and m["max_abs"] == pytest.approx(2 * LSB)


def test03_ssim_and_flip_grow_with_error():
    a = _img(1)
    small, large = np.clip(a + 0.02, 0, 1), np.clip(a + 0.3 * _img(2), 0, 1)
    assert ssim(a, small) > ssim(a, large)
    assert flip(a, small) < flip(a, large)
    s, smap = ssim(a, large, full=True)
    assert smap.shape == a.shape[:2] and np.isclose(smap.mean(), s, atol=0.05)


def test04_iou_of_blank_masks_is_zero():
    empty = np.zeros((8, 8), bool)
    assert coverage_iou(empty, empty) == 0.0
    full = np.ones((8, 8), bool)
    half = full.copy()
    half[:4] = False
    assert coverage_iou(full, half) == 0.5


def _skimage_ssim(a, b):
    """scikit-image's SSIM with the project's parameters (what :func:`phongref.metrics.ssim` replaces)."""
    from skimage.metrics import structural_similarity

    a = np.clip(np.asarray(a, np.float64), 0, 1)
    b = np.clip(np.asarray(b, np.float64), 0, 1)
    mean, smap = structural_similarity(a, b, data_range=1.0, channel_axis=2, gaussian_weights=True, sigma=1.5,
                                       use_sample_covariance=False, full=True)
    return float(mean), smap.mean(axis=-1)


def test05_ssim_window_is_the_normalized_gaussian_reflected_at_the_border():
    from phongref.metrics import SSIM_RADIUS, ssim

    # closed form: a constant image filtered is the constant (weights sum to 1, reflection keeps it)
    a = np.full((20, 24, 3), 0.25)
    s, smap = ssim(a, a, full=True)
    assert SSIM_RADIUS == 5 and s == pytest.approx(1.0, abs=1e-12) and np.allclose(smap, 1.0)
    # an image narrower than the 11×11 window: 1 − MAE
    b = np.full((10, 30, 3), 0.5)
    assert ssim(b, b + 0.1) == pytest.approx(0.9)


def test06_ssim_equals_scikit_image_on_the_suites_images():
    """The numpy SSIM equals scikit-image's ``structural_similarity`` to 1e-6 (mean and map) on every
    scene of the suite rendered in two modes (flat against phong: real differences), and on noise."""
    from pathlib import Path

    import phongref

    scenes = sorted((Path(phongref.__file__).parent / "validation" / "scenes").glob("*.toml"))
    assert len(scenes) >= 10
    pairs = []
    for path in scenes:
        scene = phongref.load_scene(path)
        flat, phong = phongref.render(scene, shading="flat"), phongref.render(scene, shading="phong")
        assert flat.max() > 0 and not np.array_equal(flat, phong)  # real images that differ
        pairs.append((path.stem, flat, phong))
    rng = np.random.default_rng(5)
    noise = rng.random((37, 53, 3))
    pairs.append(("noise", noise, np.clip(noise + 0.2 * rng.standard_normal(noise.shape), 0, 1)))
    for name, a, b in pairs:
        mean, smap = ssim(a, b, full=True)
        ref_mean, ref_map = _skimage_ssim(a, b)
        assert abs(mean - ref_mean) <= 1e-6, name
        assert smap.shape == ref_map.shape and np.abs(smap - ref_map).max() <= 1e-6, name
        assert mean < 1.0, name  # the pair differs: the check is not blank against blank
