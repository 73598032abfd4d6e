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
