"""Wall-clock time of one diagnosis (`phongref compare --diagnose`), with and without triples.

    .venv/bin/python benchmarks/diagnosis_time.py [SIZE]      (default 256)

Five injected mistakes of :mod:`phongref.mistakes` and one candidate differing in three
conventions (untagged linear values, per-pixel "Gouraud", a viewer at infinity), SIZE², each
diagnosed three times (the best is printed: the first includes compiling the alternatives'
kernels), with ``TRIPLE_POOL`` as shipped and with no triples. docs/checking-your-renderer.md
quotes it.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import phongref.comparison as comparison
from phongref import render
from phongref.mistakes import candidate, mistakes, untagged_png

CASES = ("phong_for_gouraud", "local_viewer", "gamma_2_2", "two_sided_lighting", "flat_per_fragment")


def best_time(scene, path, pool: int, runs: int = 3):
    comparison.TRIPLE_POOL = pool
    c = comparison.compare_image(scene, path)
    times, entries = [], ()
    for _ in range(runs):
        t = time.perf_counter()
        entries = comparison.diagnose_image(scene, c.candidate, c.maps["reference"])
        times.append(time.perf_counter() - t)
    return min(times), entries


def main(size: int) -> None:
    shipped = comparison.TRIPLE_POOL
    table = mistakes(size)
    with tempfile.TemporaryDirectory() as tmp:
        three_scene = table["phong_for_gouraud"].scene
        three = untagged_png(Path(tmp) / "three.png",
                             render(three_scene.with_render(shading="phong", viewer="infinite")))
        for label, pool in (("with triples", shipped), ("without triples", 0)):
            times = []
            for cause in CASES:
                m = table[cause]
                t, entries = best_time(m.scene, candidate(m, Path(tmp) / f"{cause}.png"), pool)
                times.append(t)
                print(f"{label:16s} {cause:20s} {t:5.2f} s  first: {' + '.join(entries[0].causes)}")
            t, entries = best_time(three_scene, three, pool)
            first = entries[0]
            print(f"{label:16s} {'three causes':20s} {t:5.2f} s  first: {' + '.join(first.causes)} "
                  f"({'explains' if first.explains else 'does not explain'})")
            print(f"{label:16s} single causes: median {statistics.median(times):.2f} s, max {max(times):.2f} s")
    comparison.TRIPLE_POOL = shipped


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 256)
