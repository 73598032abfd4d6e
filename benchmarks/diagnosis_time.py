"""Wall-clock time of one diagnosis (`phongref compare --diagnose`), with and without triples.

    .venv/bin/python benchmarks/diagnosis_time.py [SIZE [CASE ...]]      (default 256, every case)

CASE: an id below, ``three`` or ``torus`` (only those are timed).

Five injected mistakes of :mod:`phongref.mistakes`, one candidate differing in three conventions
(untagged linear values, per-pixel "Gouraud", a viewer at infinity) and the suite's ``torus-16``
in Phong shading drawn with Blinn's n·h *and* no renormalization (each fix alone makes it worse),
SIZE², each diagnosed three times (the best is printed: the first includes compiling the
alternatives' kernels), with ``TRIPLE_POOL`` as shipped and with no triples.
docs/checking-your-renderer.md quotes it. It runs against any phongref checkout on PYTHONPATH that
has ``compare_image`` and ``diagnose_image`` (to time the code before a change in the same run).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import phongref.comparison as comparison
from phongref import load_scene, render
from phongref.imageio import save_png
from phongref.mistakes import candidate, mistakes, untagged_png
from phongref.validate import DEFAULT_SUITE

CASES = ("phong_for_gouraud", "local_viewer", "gamma_2_2", "two_sided_lighting", "flat_per_fragment")
#: Where the search's TRIPLE_POOL lives (a module of the package, or the package itself before the split).
POOL = sys.modules.get("phongref.comparison.search", comparison)


def torus(size: int):
    """The suite's torus-16 (rows 16, cols 48) in Phong shading at SIZE²."""
    s = load_scene(DEFAULT_SUITE.parent / "scenes" / "torus.toml")
    o = s.objects[0]
    s = replace(s, objects=(replace(o, mesh={**o.mesh, "rows": 16, "cols": 48}),)).with_render(shading="phong")
    return replace(s, camera=replace(s.camera, width=size, height=size))


def best_time(scene, path, pool: int, runs: int = 3):
    POOL.TRIPLE_POOL = pool
    c = comparison.compare_image(scene, path)
    extra = {"tolerance": c.tolerance} if getattr(c, "tolerance", None) is not None else {}
    times, entries = [], ()
    for _ in range(runs):
        t = time.perf_counter()
        entries = comparison.diagnose_image(scene, c.candidate, c.maps["reference"], **extra)
        times.append(time.perf_counter() - t)
    return min(times), entries


def named(entries) -> str:
    if not entries:
        return "nothing listed"
    first = entries[0]
    return f"{' + '.join(first.causes)} ({'explains' if first.explains else 'does not explain'})"


def main(size: int, only=()) -> None:
    shipped = POOL.TRIPLE_POOL
    table = mistakes(size)
    print(f"phongref from {Path(comparison.__file__).parent}")
    with tempfile.TemporaryDirectory() as tmp:
        three_scene = table["phong_for_gouraud"].scene
        three = untagged_png(Path(tmp) / "three.png",
                             render(three_scene.with_render(shading="phong", viewer="infinite")))
        ring = torus(size)
        pair = save_png(render(ring.with_render(specular="blinn", renormalize=False)), Path(tmp) / "torus.png")
        for label, pool in (("with triples", shipped), ("without triples", 0)):
            times = []
            for cause in (c for c in CASES if not only or c in only):
                m = table[cause]
                t, entries = best_time(m.scene, candidate(m, Path(tmp) / f"{cause}.png"), pool)
                times.append(t)
                print(f"{label:16s} {cause:20s} {t:5.2f} s  first: {named(entries)}")
            if not only or "three" in only:
                t, entries = best_time(three_scene, three, pool)
                print(f"{label:16s} {'three causes':20s} {t:5.2f} s  first: {named(entries)}")
            if not only or "torus" in only:
                t, entries = best_time(ring, pair, pool)
                print(f"{label:16s} {'torus blinn+renorm':20s} {t:5.2f} s  first: {named(entries)}")
            if times:
                print(f"{label:16s} single causes: median {statistics.median(times):.2f} s, max {max(times):.2f} s")
    POOL.TRIPLE_POOL = shipped


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 256, tuple(sys.argv[2:]))
