"""The light install against the full one: what one check of a candidate image imports, its size
on disk, and its start-up time in a fresh process.

    .venv/bin/python benchmarks/light_check.py [RUNS]      (default 5)

Exports the ``cube`` pack, writes its Gouraud reference as the candidate, then times (median of
RUNS fresh processes, each of the two alternated):

- light: ``phongref validate --candidates C --pack P --only cube/gouraud`` in a process where
  Dr.Jit, Mitsuba, pyrender, PyOpenGL and trimesh cannot be imported (as when they are not
  installed: the check needs numpy, the image readers and the metrics only);
- full: ``phongref validate --candidates C --only cube/gouraud/mitsuba`` (the same check and report,
  the reference rendered by Mitsuba, as without ``--pack``), and ``phongref compare
  cube/gouraud/scene.toml C/cube/gouraud.png`` (no report; the reference rendered by phongref's
  rasterizer: Dr.Jit).

Sizes: the installed files (``importlib.metadata`` RECORDs) of the distributions each process
imported, and of every distribution in the environment (the full install). The light install is
those distributions with phongref itself. docs/checking-your-renderer.md quotes the output.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

HEAVY = ("drjit", "mitsuba", "pyrender", "OpenGL", "trimesh")
LIGHT = """
import sys, importlib.abc, json
HEAVY = %r
class NotInstalled(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HEAVY:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
if %r:
    sys.meta_path.insert(0, NotInstalled())
from phongref.cli import main
try:
    main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
print(json.dumps({"exit": code, "modules": sorted({m.split(".")[0] for m in sys.modules})}))
"""


def _size(dist) -> int:
    total = 0
    for f in dist.files or ():
        p = Path(dist.locate_file(f))
        if p.is_file():
            total += p.stat().st_size
    return total


def _dists(modules) -> set:
    owners = metadata.packages_distributions()
    return {d for m in modules for d in owners.get(m, ())}


def run(args, light: bool) -> tuple[float, dict]:
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", LIGHT % (HEAVY, light), *args], capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    return seconds, json.loads(done.stdout.strip().splitlines()[-1])


def main(runs: int = 5) -> None:
    from phongref.export import export_suite

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        export_suite(tmp / "pack", only="cube")
        (tmp / "c" / "cube").mkdir(parents=True)
        shutil.copy(tmp / "pack" / "cube" / "gouraud" / "reference.png", tmp / "c" / "cube" / "gouraud.png")
        light_args = ["validate", "--candidates", str(tmp / "c"), "--pack", str(tmp / "pack"), "--only", "cube/gouraud",
                      "--out", str(tmp / "r")]
        full_args = ["validate", "--candidates", str(tmp / "c"), "--only", "cube/gouraud/mitsuba", "--out", str(tmp / "r2")]
        compare_args = ["compare", str(tmp / "pack" / "cube" / "gouraud" / "scene.toml"),
                        str(tmp / "c" / "cube" / "gouraud.png")]
        times = {"light": [], "full": [], "compare": []}
        seen = {}
        for _ in range(runs):
            for name, args in (("light", light_args), ("full", full_args), ("compare", compare_args)):
                s, out = run(args, name == "light")
                assert out["exit"] == 0, (name, out)
                times[name].append(s)
                seen[name] = out["modules"]
    assert not set(seen["light"]) & set(HEAVY), seen["light"]
    sizes = {name: sum(_size(metadata.distribution(d)) for d in _dists(mods) | {"phongref"}) for name, mods in seen.items()}
    everything = sum(_size(d) for d in metadata.distributions())
    light_dists = sorted(_dists(seen["light"]) - {"phongref"})
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"light check (validate --pack, one case): {med['light']:.2f} s median of {runs} fresh processes; "
          f"imports {len(light_dists)} distributions: {', '.join(light_dists)}; "
          f"{sizes['light'] / 2**20:.0f} MiB installed")
    print(f"full check (validate --candidates, the reference rendered by Mitsuba): {med['full']:.2f} s; "
          f"{sizes['full'] / 2**20:.0f} MiB of distributions imported; the environment's distributions "
          f"{everything / 2**20:.0f} MiB")
    print(f"phongref compare (no report, the reference rendered by the rasterizer): {med['compare']:.2f} s; "
          f"{sizes['compare'] / 2**20:.0f} MiB of distributions imported")
    print(f"ratio light / full: time {med['light'] / med['full']:.2f}, size {sizes['light'] / everything:.2f}")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
