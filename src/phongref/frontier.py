"""Timing a prepared renderer, and choosing among measured settings: the Pareto front, a budget.

Contract
--------
:func:`time_frames` times a scene as ``phongref bench`` and ``phongref trade`` both do: a
prepared renderer, the first frame (preparation and JIT compilation) apart, the median of
``runs`` warm frames read back to numpy (or the renderer's own frame time where it reports
one). :func:`pareto` keeps the rows no other row beats in both time and error;
:func:`parse_budget` reads ``"SSIM=0.99"``; :func:`fastest_within` picks the fastest row
meeting a budget. Rows are dicts (``ms`` and the error metrics). Shared by
:mod:`phongref.trade` (the sweep) and :mod:`phongref.bench` (above it), owned by neither.
"""

from __future__ import annotations

import time

import numpy as np

from .errors import SceneError
from .scene import Scene

__all__ = ["time_frames", "pareto", "parse_budget", "fastest_within"]


def _renderer(scene: Scene, backend: str):
    """``render() -> image`` of one prepared backend, and its own frame time where it reports one."""
    from .backends import prepare

    r = prepare(scene, backend=backend)
    return r.render, ((lambda: r.last_seconds) if hasattr(r, "last_seconds") else None)


def time_frames(scene: Scene, backend: str, *, runs: int = 5):
    """(first-frame seconds incl. preparation, median warm-frame seconds, last image)."""
    t0 = time.perf_counter()
    render, own_time = _renderer(scene, backend)
    image = render()
    first = time.perf_counter() - t0
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        image = render()
        elapsed = time.perf_counter() - t
        times.append(own_time() if own_time else elapsed)
    return first, float(np.median(times)), image


def pareto(rows: list[dict], *, time_key: str = "ms", error_key: str = "flip") -> list[dict]:
    """The settings no other setting beats in both time and error (lower is better for both)."""
    front, best = [], np.inf
    for r in sorted(rows, key=lambda r: (r[time_key], r[error_key])):
        if r[error_key] < best:
            front.append(r)
            best = r[error_key]
    return front


def parse_budget(text: str) -> tuple[str, float]:
    """``"SSIM=0.99"`` → ("ssim", 0.99); metrics: ssim (a minimum), flip and max_abs (maxima)."""
    name, _, value = text.partition("=")
    name = name.strip().lower()
    if name not in ("ssim", "flip", "max_abs") or not value:
        raise SceneError("--budget", text, "expected SSIM=x, FLIP=x or MAX_ABS=x")
    try:
        return name, float(value)
    except ValueError:
        raise SceneError("--budget", text, "the bound must be a number") from None


def fastest_within(rows: list[dict], metric: str, bound: float) -> dict | None:
    """The fastest setting whose error meets the budget (SSIM ≥ bound, FLIP or max_abs ≤ bound)."""
    ok = [r for r in rows if (r[metric] >= bound if metric == "ssim" else r[metric] <= bound)]
    return min(ok, key=lambda r: r["ms"]) if ok else None
