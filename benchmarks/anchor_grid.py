"""Reproduce the speed grid: phongref's prepared and public frames against the lean anchors.

    .venv/bin/python benchmarks/anchor_grid.py [--runs N] [--no-references] [--json FILE]

Icospheres of 1 280, 20 480 and 327 680 triangles at 512² and 1024², Phong shading, one point
light, pixel-centre sampling, image read back to numpy. Every renderer is prepared once; the
numbers are medians of warm frames. ``ratio`` is phongref's prepared frame / the faster lean
anchor (benchmarks/lean_anchors.py) measured in the same run, ``floor`` the machine's floor for
the frame's kernels (``phongref.bench.frame_floor``) and ``floor/ln`` it / the faster lean
anchor, ``public/prep`` the repeated
public ``phongref.render(scene)`` / the prepared frame. phongref's own reference backends are
timed in separate columns. This is a benchmark, not a test: it asserts nothing.
"""

from __future__ import annotations

import argparse
import json

import os

from phongref.bench import FLOOR_NOTE, anchor_grid, machine


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--no-references", action="store_true", help="skip phongref's own reference backends")
    parser.add_argument("--json")
    args = parser.parse_args()
    cells = anchor_grid(runs=args.runs, references=not args.no_references)
    print(f"{'triangles':>10} {'pixels':>7} {'prepared':>9} {'public':>7} {'lean-GL':>8} {'lean-Mi':>8} "
          f"{'ratio':>6} {'floor':>6} {'floor/ln':>8} {'pub/prep':>8} {'kernels':>7} {'GL(ref)':>8} {'Mi(ref)':>8}")
    for c in cells:
        ref = [f"{c.reference_ms[b]:>8.1f}" if b in c.reference_ms else f"{'–':>8}" for b in ("pyrender", "mitsuba")]
        print(f"{c.triangles:>10} {c.size:>6}² {c.prepared_ms:>9.1f} {c.public_ms:>7.1f} "
              f"{c.lean_ms['lean-pyrender']:>8.1f} {c.lean_ms['lean-mitsuba']:>8.1f} {c.ratio:>6.2f} "
              f"{c.floor_ms:>6.2f} {c.floor_ratio:>8.2f} {c.public_ratio:>8.2f} {c.kernels_per_frame:>7} "
              f"{' '.join(ref)}")
    m = machine()
    clock = f"{m['clock_ghz']:.2f} GHz" if m.get("clock_ghz") else "a clock /proc/cpuinfo does not report (no floor)"
    print(f"floor (ms): {FLOOR_NOTE}; here {m['cpus']} cores × {m['simd_width']} lanes ({m['simd_width_from']}) × "
          f"{clock}. Load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}.")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine(), "grid": [c.as_json() for c in cells]}, f, indent=1)


if __name__ == "__main__":
    main()
