"""The light install against the full one: its size on disk, and the start-up time of one check.

    .venv/bin/python benchmarks/light_check.py [RUNS]      (default 5)

Builds the light install for real: a new virtual environment with ``uv pip install`` of this source
tree *without extras* (phongref's core: numpy, the image readers, the metrics, the report, the CLI),
at the pinned versions (:func:`phongref.environment.pins`: what ``scripts/pins.py show`` prints).
Exports the ``cube`` pack, writes its Gouraud reference as the candidate, then times (median of RUNS
fresh processes, the commands alternated):

- light: ``phongref validate --candidates C --pack P --only cube/gouraud`` (with its report) in the
  light install;
- the same command in the full install (this environment: ``--extra render`` and the rest);
- full, rendering: ``phongref validate --candidates C --only cube/gouraud/mitsuba`` (the same check and
  report, the reference rendered by Mitsuba, as without ``--pack``; ``--no-cache``), and ``phongref compare
  cube/gouraud/scene.toml C/cube/gouraud.png --no-cache`` (no report; the reference rendered by
  phongref's rasterizer: Dr.Jit).

It also checks that the light install says, in one line, what a render needs (``phongref compare``
there: exit 2, ``pip install 'phongref[render]'``). Sizes are ``du`` of the two environments.
docs/checking-your-renderer.md quotes the output. Needs uv (the set-up installs it) and the package
index the set-up used (or uv's cache of it).
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _uv() -> list[str]:
    """uv: on the PATH, else the module the set-up pip-installed into the base interpreter."""
    found = shutil.which("uv")
    return [found] if found else [_base_python(), "-m", "uv"]


def _base_python() -> str:
    """The interpreter this environment was made from (a venv's python links to it)."""
    return os.path.realpath(sys.executable)


def _du(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink())


def light_install(where: Path, also: tuple[str, ...] = ()) -> Path:
    """A new environment at ``where`` with phongref's core install (no extras) at the pinned versions,
    and the distributions ``also`` (a renderer's CI: ``("pytest",)``); returns its ``bin`` folder."""
    from phongref.environment import pins

    constraints = where.parent / "pins.txt"
    constraints.write_text("".join(f"{name}=={version}\n" for name, version in pins(ROOT / "pyproject.toml").items()))
    subprocess.run([*_uv(), "venv", "-q", str(where), "--python", _base_python()], check=True)
    # --compile-bytecode: as pip does on install (uv leaves it to the first import, which writes nothing
    # where PYTHONDONTWRITEBYTECODE is set); from uv's cache alone where it holds every file, else the index
    install = [*_uv(), "pip", "install", "-q", "--compile-bytecode", "--python", str(where / "bin" / "python"),
               "-c", str(constraints), str(ROOT), *also]
    if subprocess.run([*install, "--offline"], capture_output=True).returncode != 0:
        subprocess.run(install, check=True)
    return where / "bin"


def _timed(cmd: list[str]) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=tempfile.gettempdir())
    return time.perf_counter() - t0, done


def main(runs: int = 5) -> None:
    from phongref.export import export_suite

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        light_bin = light_install(tmp / "light")
        full_bin = Path(sys.executable).parent
        export_suite(tmp / "pack", only="cube")
        (tmp / "c" / "cube").mkdir(parents=True)
        shutil.copy(tmp / "pack" / "cube" / "gouraud" / "reference.png", tmp / "c" / "cube" / "gouraud.png")
        pack_args = ["validate", "--candidates", str(tmp / "c"), "--pack", str(tmp / "pack"), "--only", "cube/gouraud",
                     "--out", str(tmp / "r")]
        commands = {
            "light": [str(light_bin / "phongref"), *pack_args],
            "full, --pack": [str(full_bin / "phongref"), *pack_args],
            "full, Mitsuba reference": [str(full_bin / "phongref"), "validate", "--candidates", str(tmp / "c"),
                                        "--only", "cube/gouraud/mitsuba", "--out", str(tmp / "r2"), "--no-cache"],
            "full, compare": [str(full_bin / "phongref"), "compare", str(tmp / "pack" / "cube" / "gouraud" / "scene.toml"),
                              str(tmp / "c" / "cube" / "gouraud.png"), "--no-cache"],
        }
        times = {name: [] for name in commands}
        for _ in range(runs):
            for name, cmd in commands.items():
                seconds, done = _timed(cmd)
                assert done.returncode == 0, (name, done.stdout, done.stderr)
                times[name].append(seconds)
        _, refused = _timed([str(light_bin / "phongref"), *commands["full, compare"][1:]])
        assert refused.returncode == 2 and "pip install 'phongref[render]'" in refused.stderr, refused.stderr
        assert "Traceback" not in refused.stderr, refused.stderr
        listed = subprocess.run([*_uv(), "pip", "list", "--python", str(light_bin / "python")], check=True,
                                capture_output=True, text=True).stdout.splitlines()[2:]
        light_size, full_size = _du(tmp / "light"), _du(Path(sys.prefix))
    med = {k: statistics.median(v) for k, v in times.items()}
    dists = sorted(line.split()[0] for line in listed if line.split()[0] != "phongref")
    print(f"light install (no extras): {len(dists)} distributions besides phongref ({', '.join(dists)}), "
          f"{light_size / 2**20:.0f} MiB; the full install (this environment) {full_size / 2**20:.0f} MiB "
          f"(ratio {light_size / full_size:.2f})")
    for name, seconds in med.items():
        print(f"{name}: {seconds:.2f} s (median of {runs} fresh processes; ratio to light {seconds / med['light']:.2f})")
    print(f"without the render extra, phongref compare exits 2: {refused.stderr.strip()}")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
