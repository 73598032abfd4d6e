"""Reproduce the speed grid of issue 7: phongref's rasterizer against its two anchors.

    .venv/bin/python benchmarks/anchor_grid.py [--runs N] [--json FILE]

Icospheres of 1 280, 20 480 and 327 680 triangles at 512² and 1024², Phong shading, one point
light, pixel-centre sampling, image read back to numpy. Each renderer is prepared once
(OpenGL keeps its buffers, Mitsuba its BVH, phongref its device arrays); the numbers are
medians of warm frames, and `ratio` is phongref / the faster anchor measured in the same run.
This is a benchmark, not a test: it asserts nothing.
"""

from __future__ import annotations

import argparse
import json

from phongref.bench import anchor_grid, machine


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = anchor_grid(runs=args.runs)
    print(f"{'triangles':>10} {'pixels':>7} {'raster':>8} {'pyrender':>9} {'mitsuba':>8} {'ratio':>6}")
    for r in rows:
        print(f"{r['triangles']:>10} {r['size']:>6}² {r['raster_ms']:>7.1f} {r['pyrender_ms']:>9.1f} "
              f"{r['mitsuba_ms']:>8.1f} {r['ratio']:>6.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine(), "grid": rows}, f, indent=1)


if __name__ == "__main__":
    main()
