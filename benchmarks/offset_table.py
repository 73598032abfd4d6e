"""The far-from-the-origin table of docs/stability.md: render.origin = world / camera against double.

    .venv/bin/python benchmarks/offset_table.py [--size 128]

An icosphere of 1 280 triangles, its camera and point light translated by d along x; per
shading mode and setting, the fraction of pixels more than 1/255 from the scene at the origin
in double precision (``phongref.stress.offset_scene``), and the coverage IoU against it. Also
times a camera change on a prepared renderer (the re-basing cost) against a frame without one.
A measurement, not a test: it asserts nothing.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

import phongref
from phongref.metrics import LSB, coverage_iou
from phongref.references import coverage_mask
from phongref.stress import offset_scene

SETTINGS = (("single", "world"), ("single", "camera"), ("double", "world"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=128)
    args = ap.parse_args()
    print("| d | mode | " + " | ".join(f"{p}, {o}" for p, o in SETTINGS) + " |")
    print("|---:|---|" + "---:|" * len(SETTINGS))
    for d in (1e3, 1e4, 1e5, 1e6, 1e7, 1e8):
        for shading in ("flat", "gouraud", "phong"):
            base = offset_scene(0.0, size=args.size).with_render(shading=shading, precision="double")
            ref, ref_mask = phongref.render(base), coverage_mask(base, "raster")
            cells = []
            for p, o in SETTINGS:
                s = offset_scene(d, size=args.size).with_render(shading=shading, precision=p, origin=o)
                img = phongref.render(s)
                off = float(np.mean(np.abs(img - ref).max(axis=-1) > LSB + 1e-9))
                iou = coverage_iou(coverage_mask(s, "raster"), ref_mask)
                cells.append(f"{off:.4f}" + ("" if iou >= 0.999 else f" (IoU {iou:.3f})"))
            print(f"| {d:g} | {shading} | " + " | ".join(cells) + " |")
    # the cost of re-basing per frame: a camera change on a prepared renderer vs the same camera again
    scene = offset_scene(1e6, size=512).with_render(origin="camera")
    scene = replace(scene, objects=(replace(scene.objects[0], mesh={"generator": "icosphere", "subdivisions": 7}),))
    with phongref.prepare(scene) as r:
        r.render()
        same, moved = [], []
        for k in range(7):
            t = time.perf_counter(); r.render(); same.append(time.perf_counter() - t)
            cam = replace(scene.camera, eye=tuple(np.add(scene.camera.eye, (0.01 * (k + 1), 0.0, 0.0))))
            t = time.perf_counter(); r.render(camera=cam); moved.append(time.perf_counter() - t)
    print(f"\n327 680 triangles, 512²: frame {1000 * np.median(same):.1f} ms, "
          f"with a camera change (re-based positions) {1000 * np.median(moved):.1f} ms (medians of 7)")


if __name__ == "__main__":
    main()
