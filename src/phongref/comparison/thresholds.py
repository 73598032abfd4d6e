"""The verdict for a renderer that is not phongref: its thresholds, the references it can be judged
against, and what a conformant GPU may do that it tolerates.

Contract: plain data and pure functions. :data:`DEFAULT_THRESHOLDS` is the default verdict
(:func:`phongref.verdict.judge` applies it); :func:`thresholds_with` / :func:`parse_threshold`
read a user's changes and refuse a bad one with one :class:`~phongref.errors.SceneError`;
:data:`SNAP_BITS` and :func:`snap_tolerance` state how far a GPU may move an edge.
"""

from __future__ import annotations

import math

from ..errors import SceneError
from ..metrics import METRICS

__all__ = ["DEFAULT_THRESHOLDS", "REFERENCES", "SNAP_BITS", "snap_tolerance", "parse_threshold", "thresholds_with",
           "check_thresholds", "threshold_flags"]

#: Thresholds for a renderer that is not phongref: structure, coverage, 99 % of the interior pixels
#: within one code of the candidate's own encoding (other fill rules legitimately differ at
#: silhouettes, so those pixels are not held to it; every known convention fails it), and 80 % of
#: the silhouette pixels within one code (a tie rule moves a few of them, Mitsuba's BSDFs at grazing
#: angles about 10 %; antialiasing changes most, whatever the object's size: 53-73 % at 96² and at
#: 512² for 2-4 samples a side).
DEFAULT_THRESHOLDS = {"ssim": 0.99, "iou": 0.99, "within_1lsb_interior": 0.99, "within_1lsb_silhouette": 0.8}
#: The backends a candidate can be compared against.
REFERENCES = ("raster", "pyrender", "mitsuba", "truth")
#: The sub-pixel precision a conformant GPU snaps window coordinates to, at least (Vulkan requires
#: 4 bits; Direct3D 8): the verdict tolerates what that snapping may do (:func:`snap_tolerance`).
SNAP_BITS = 4


def snap_tolerance(bits: int = SNAP_BITS) -> float:
    """How far (pixels) snapping window coordinates to a grid of 2^-bits pixel may move an edge.

    Rounding moves each vertex by at most half a step, 2^-(bits+1) pixel, per axis: at most
    2^-(bits+1)·√2 pixel in all, and every point of an edge (a convex combination of its two
    vertices) by no more. 4 bits: 0.0442 px; 8 bits: 0.0028 px; 0 bits (no snapping): 0.
    """
    return 0.0 if bits <= 0 else 2.0 ** -(bits + 1) * math.sqrt(2.0)


def parse_threshold(text: str) -> tuple[str, float]:
    """``"ssim=0.995"`` → ``("ssim", 0.995)``; SceneError naming the text when it is not one."""
    metric, sep, value = str(text).partition("=")
    metric = metric.strip()
    if not sep or metric not in METRICS:
        raise SceneError("threshold", text, "expected METRIC=VALUE with METRIC one of " + ", ".join(METRICS))
    try:
        v = float(value)
    except ValueError:
        raise SceneError(f"threshold {metric}", value, "expected a number") from None
    if not math.isfinite(v):
        raise SceneError(f"threshold {metric}", value, "must be finite")
    if metric == "psnr" and v < 0:
        raise SceneError(f"threshold {metric}", value, "must be ≥ 0 (dB)")
    if metric != "psnr" and not 0.0 <= v <= 1.0:
        raise SceneError(f"threshold {metric}", value, "must be within [0, 1]")
    return metric, v


def thresholds_with(overrides) -> dict:
    """:data:`DEFAULT_THRESHOLDS` updated by ``overrides`` (``"METRIC=VALUE"`` texts or a dict)."""
    out = dict(DEFAULT_THRESHOLDS)
    if isinstance(overrides, dict):
        out.update(check_thresholds(overrides))
    else:
        out.update(parse_threshold(t) for t in overrides)
    return out


def check_thresholds(thresholds) -> dict:
    """``thresholds`` (metric → bound) checked; None: :data:`DEFAULT_THRESHOLDS`."""
    if thresholds is None:
        return dict(DEFAULT_THRESHOLDS)
    if not isinstance(thresholds, dict):
        raise SceneError("thresholds", thresholds, "expected a dict metric -> bound")
    for metric in thresholds:
        if metric not in METRICS:
            raise SceneError(f"thresholds.{metric}", thresholds[metric], "unknown metric; expected one of " + ", ".join(METRICS))
    return dict(thresholds)


def threshold_flags(thresholds: dict) -> tuple[str, ...]:
    """The ``phongref compare`` argv tokens (``--threshold METRIC=VALUE``) that set ``thresholds``
    where they differ from the defaults (a bound with a direction, ``{min: x}``, has no flag)."""
    out = []
    for metric, bound in thresholds.items():
        if isinstance(bound, (int, float)) and DEFAULT_THRESHOLDS.get(metric) != bound:
            out += ["--threshold", f"{metric}={bound:g}"]
    return tuple(out)
