"""The speed/accuracy trade, measured (``phongref bench``).

Timings are wall-clock medians of warm frames of *prepared* renderers (geometry
uploaded once: OpenGL keeps its buffers, Mitsuba its BVH, phongref its device
arrays), each frame read back to numpy; the first frame (with its JIT compile
or shader build) is reported separately. Speed is reported as ratios against
the anchors measured in the same run, never as absolute targets.
"""

from __future__ import annotations

import math
import platform
import resource
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .frontier import fastest_within, pareto, parse_budget, time_frames  # re-exported: shared with trade
from .modes import SHADINGS
from .raster import STAGES  # re-exported: the keys of ``CellResult.stage_ms`` (loads no engine)
from .scene import PRECISIONS, Camera, Light, Material, RenderSettings, Scene, SceneObject, Transform

__all__ = ["rebase_cost", "sphere_scene", "time_frames", "anchor_grid", "grid_cell", "CellResult", "STAGES", "lean_anchors",
           "kernel_history", "frame_floor", "FLOOR_NOTE", "llvm_vector_width", "cpu_clock_ghz", "machine", "startup",
           "trade_study", "pareto", "fastest_within", "scaling", "memory_probe", "parse_budget", "write_scan",
           "scan_first_image", "SCAN_TRIANGLES", "SCAN_QUICK_TRIANGLES", "SCAN_VIEW"]


def sphere_scene(subdivisions: int = 3, size: int = 512, *, shading: str = "phong", ssaa: int = 1,
                 precision: str = "single", surface: str = "sphere") -> Scene:
    """The benchmark scene: an icosphere (or a torus of ``8·2^level`` rows), Phong shading,
    one point light, pixel-centre sampling."""
    if surface == "sphere":
        mesh = {"generator": "icosphere", "subdivisions": subdivisions}
        transform = Transform()
    else:
        rows = 8 * 2 ** (subdivisions - 1)
        mesh = {"generator": "torus", "major": 1.0, "minor": 0.4, "rows": rows, "cols": 2 * rows}
        transform = Transform(rotate_deg=(35.0, 0.0, 0.0))
    return Scene(
        camera=Camera(eye=(0.0, 0.4, 3.2), fov_y=45.0, width=size, height=size),
        render=RenderSettings(shading=shading, ssaa=ssaa, precision=precision),
        lights=(Light(kind="point", position=(2.0, 2.0, 3.0), ambient=(0.15, 0.15, 0.15)),),
        objects=(SceneObject(mesh=mesh, normals="analytic", transform=transform,
                             material=Material(ambient=(0.7, 0.3, 0.3), diffuse=(0.7, 0.3, 0.3))),),
    )


#: Reference backends of phongref timed beside the lean anchors (their own columns).
REFERENCE_COLUMNS = ("pyrender", "mitsuba")
#: An anchor that draws another image is no anchor: SSIM against the raster frame it must reach.
LEAN_SSIM = 0.999


@dataclass
class CellResult:
    """One cell of the speed grid: an icosphere of ``triangles`` at ``size``² (times in ms; medians
    of ``runs`` warm frames, the prepared, public and lean-anchor frames interleaved round by round).

    ``prepared_ms``: warm frame of ``phongref.prepare(scene).render()``; ``public_ms``: warm
    repeated ``phongref.render(scene)``; ``lean_ms``: the lean anchors (benchmarks/lean_anchors.py),
    ``lean_ssim`` their SSIM against the raster frame; ``reference_ms``: phongref's own reference
    backends; ``kernels_per_frame`` (compute launches: compiled kernels, reductions, prefix sums),
    ``transfers_per_frame`` (memsets and copies: mostly the one-value uploads of the frame's opaque
    constants) and ``kernel_ms`` from Dr.Jit's kernel history of one unprofiled frame;
    ``stage_ms`` / ``stage_kernels`` from one frame profiled per stage; ``lane_ops`` and
    ``floor_ms``: that frame's operations and the machine's floor for them (:func:`frame_floor`).
    """

    triangles: int
    size: int
    runs: int
    prepared_ms: float = math.nan
    public_ms: float = math.nan
    first_ms: float = math.nan
    lean_ms: dict = field(default_factory=dict)
    lean_ssim: dict = field(default_factory=dict)
    reference_ms: dict = field(default_factory=dict)
    kernels_per_frame: int = 0
    transfers_per_frame: int = 0
    kernel_ms: float = math.nan
    compiled_in_warm_frame: int = 0
    stage_ms: dict = field(default_factory=dict)
    stage_kernels: dict = field(default_factory=dict)
    lane_ops: int = 0
    floor_ms: float = math.nan
    error: str | None = None

    @property
    def fastest_lean(self) -> str | None:
        return min(self.lean_ms, key=self.lean_ms.get) if self.lean_ms else None

    @property
    def ratio(self) -> float:
        """Prepared frame / the faster lean anchor (issue 30's target: ≤ 0.3)."""
        return self.prepared_ms / self.lean_ms[self.fastest_lean] if self.lean_ms else math.nan

    @property
    def floor_ratio(self) -> float:
        """The machine's floor for the frame (:func:`frame_floor`) / the faster lean anchor."""
        return self.floor_ms / self.lean_ms[self.fastest_lean] if self.lean_ms else math.nan

    @property
    def public_ratio(self) -> float:
        """Repeated public ``render()`` / prepared frame (target ≤ 1.2)."""
        return self.public_ms / self.prepared_ms

    @property
    def lean_ok(self) -> bool:
        return bool(self.lean_ssim) and all(v >= LEAN_SSIM for v in self.lean_ssim.values())

    def as_json(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d.update(ratio=self.ratio, public_ratio=self.public_ratio, fastest_lean=self.fastest_lean,
                 lean_ok=self.lean_ok, floor_ratio=self.floor_ratio)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def lean_anchors() -> dict:
    """The lean anchor classes (name → class) of the source tree's ``benchmarks/lean_anchors.py``."""
    import importlib.util
    import sys

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "lean_anchors.py"
    if not path.is_file():
        from .errors import SceneError

        raise SceneError("bench", str(path.name), "the lean anchors live in the source tree's benchmarks/ folder: "
                         "run phongref bench from a checkout")
    module = sys.modules.get("phongref_lean_anchors")
    if module is None:
        spec = importlib.util.spec_from_file_location("phongref_lean_anchors", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
    return module.ANCHORS


def llvm_vector_width() -> tuple[int, str]:
    """The SIMD width (32-bit lanes) of the kernels Dr.Jit's LLVM backend compiles on this machine,
    and how it was found: read from the LLVM IR of one small kernel (``JitFlag.PrintIR``, which
    Dr.Jit writes to the process's standard output or error), else from the CPU's flags the
    way Dr.Jit picks it (AVX-512: 16, AVX: 8, otherwise 4)."""
    import os
    import re
    import sys
    import tempfile

    import drjit as dr
    import drjit.llvm as m

    import io

    # (whichever way it is written: to the file descriptors, or through Python's sys.stdout/stderr)
    streams = (sys.stdout, sys.stderr)
    caught = io.StringIO()
    with tempfile.TemporaryFile() as out:
        for s in streams:
            s.flush()
        saved = [os.dup(1), os.dup(2)]
        os.dup2(out.fileno(), 1)
        os.dup2(out.fileno(), 2)
        sys.stdout = sys.stderr = caught
        try:
            with dr.scoped_set_flag(dr.JitFlag.PrintIR, True):
                x = dr.arange(m.Float, 37) * dr.opaque(m.Float, 3.0) + dr.opaque(m.Float, 0.25)
                dr.eval(x)
                dr.sync_thread()
        finally:
            sys.stdout, sys.stderr = streams
            for fd, copy in zip((1, 2), saved):
                os.dup2(copy, fd)
                os.close(copy)
        out.seek(0)
        text = out.read().decode("utf-8", "replace") + caught.getvalue()
    widths = [int(w) for w in re.findall(r"<(\d+) x float>", text)]
    if widths:
        return max(widths), "LLVM IR of a Dr.Jit kernel"
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        flags = ""
    if re.search(r"\bavx512f\b", flags):
        return 16, "CPU flags (avx512f)"
    if re.search(r"\bavx\b", flags):
        return 8, "CPU flags (avx)"
    return 4, "CPU flags (no AVX)"


def cpu_clock_ghz() -> float | None:
    """The CPU clock the kernel reports (the largest ``cpu MHz`` of /proc/cpuinfo), in GHz; None
    where there is none."""
    import re

    try:
        mhz = [float(v) for v in re.findall(r"(?m)^cpu MHz\s*:\s*([0-9.]+)", Path("/proc/cpuinfo").read_text())]
    except OSError:
        return None
    return max(mhz) / 1000.0 if mhz else None


def frame_floor(history: list[dict], *, cores: int, width: int, ghz: float) -> tuple[int, float]:
    """The machine's floor for one frame whose Dr.Jit kernel history is ``history``: (lane
    operations, ms). Each compiled kernel counts its size × its IR operation count (Dr.Jit's
    ``operation_count``), each other pass (reductions, prefix sums, compressions, memsets,
    copies) one operation per element; the floor is that count ÷ (``cores`` × ``width`` SIMD
    lanes × ``ghz``): every operation one vector instruction per cycle on every core, no memory
    stalls, no launch or Python cost. An estimate, not a bound either way: a core may issue
    several vector instructions per cycle and many IR operations (broadcasts, casts) cost almost
    nothing, while gathers, scatters, 64-bit operations and divisions take several cycles (a plain
    kernel of independent FMA chains ran in 0.8× its estimate here)."""
    import drjit as dr

    ops = 0
    for k in history:
        size = int(k.get("size", 0) or 0)
        ops += size * int(k.get("operation_count", 0) or 0) if k["type"] == dr.KernelType.JIT else size
    return ops, 1000.0 * ops / (cores * width * ghz * 1e9)


def kernel_history(fn) -> list[dict]:
    """Dr.Jit's kernel history of one call of ``fn`` (every kernel it launched)."""
    import drjit as dr

    with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
        dr.kernel_history()
        fn()
        dr.sync_thread()
        return dr.kernel_history()


def grid_cell(spec: tuple) -> CellResult:
    """Measure one grid cell; ``spec`` = (subdivisions, size, runs, with_references). A pure function
    of its spec apart from the timings (it may run on a Dask worker)."""
    from .backend import kernel_counts
    from .backends import prepare, render
    from .metrics import ssim

    subdivisions, size, runs, with_references = spec
    scene = sphere_scene(subdivisions, size)
    cell = CellResult(triangles=20 * 4 ** subdivisions, size=size, runs=runs)
    t0 = time.perf_counter()
    renderer = prepare(scene)
    image = renderer.render()
    cell.first_ms = 1000 * (time.perf_counter() - t0)
    anchors = {name: cls(scene) for name, cls in lean_anchors().items()}
    try:
        for name, anchor in anchors.items():
            cell.lean_ssim[name] = float(ssim(anchor.render(), image))
        # every contender's frames interleaved, round after round: a machine shared with other
        # work slows them alike, so the ratios (not the absolute numbers) are what compares
        frames = {"prepared": renderer.render, "public": lambda: render(scene),
                  **{name: anchor.render for name, anchor in anchors.items()}}
        for f in frames.values():
            f()  # warm: the public call prepares its cached renderer here
        times: dict = {k: [] for k in frames}
        for _ in range(runs):
            for k, f in frames.items():
                t = time.perf_counter()
                f()
                times[k].append(time.perf_counter() - t)
        ms = {k: 1000 * float(np.median(v)) for k, v in times.items()}
        cell.prepared_ms, cell.public_ms = ms.pop("prepared"), ms.pop("public")
        cell.lean_ms = ms
    finally:
        for anchor in anchors.values():
            anchor.close()
    history = kernel_history(renderer.render)
    m = machine()
    if m.get("clock_ghz") and renderer.device == "llvm":  # the CPU's estimate: not for a GPU's frame
        cell.lane_ops, cell.floor_ms = frame_floor(history, cores=m["cpus"], width=m["simd_width"],
                                                   ghz=m["clock_ghz"])
    counts = kernel_counts(history)
    cell.kernels_per_frame, cell.transfers_per_frame = counts["kernels"], counts["transfers"]
    cell.kernel_ms, cell.compiled_in_warm_frame = counts["ms"], counts["compiled"]
    stages = renderer.profile()
    cell.stage_ms = {k: v["ms"] for k, v in stages.items()}
    cell.stage_kernels = {k: v["kernels"] for k, v in stages.items()}
    renderer.close()
    if with_references:
        for backend in REFERENCE_COLUMNS:
            _, warm, _ = time_frames(scene, backend, runs=runs)
            cell.reference_ms[backend] = 1000 * warm
    return cell


def _cell_error(spec: tuple, reason: str) -> CellResult:
    return CellResult(triangles=20 * 4 ** spec[0], size=spec[1], runs=spec[2], error=reason)


def anchor_grid(*, subdivisions=(3, 5, 7), sizes=(512, 1024), runs: int = 5, references: bool = True,
                scheduler: str | None = None, progress=None) -> list[CellResult]:
    """The speed grid: phongref's prepared and public frames against the lean anchors (and,
    in separate columns, phongref's own reference backends), one :class:`CellResult` per cell.

    With ``scheduler`` each cell runs as one task on a Dask cluster (timings then describe the
    worker's machine: run one worker per machine for numbers worth comparing).
    """
    specs = [(s, size, runs, references) for s in subdivisions for size in sizes]
    if scheduler:
        from .distributed import map_cases

        return map_cases(grid_cell, specs, scheduler=scheduler, on_error=_cell_error,
                         progress=(lambda i, spec, r: progress(f"grid {r.triangles} tris {r.size}² done"))
                         if progress else None)
    cells = []
    for spec in specs:
        if progress:
            progress(f"grid {20 * 4 ** spec[0]} tris {spec[1]}²")
        cells.append(grid_cell(spec))
    return cells


def startup(*, runs: int = 5, scene_file=None) -> dict:
    """Whole-process wall time of ``phongref render`` of a generator scene (median of ``runs``),
    and the ``python -X importtime`` profile of one more run: the slowest imports (cumulative µs)."""
    import subprocess
    import sys
    import tempfile
    from importlib import resources

    scene_file = scene_file or str(resources.files("phongref") / "validation" / "scenes" / "sphere.toml")
    with tempfile.TemporaryDirectory(prefix="phongref-startup") as tmp:
        cmd = [sys.executable, "-m", "phongref", "render", scene_file, "-o", str(Path(tmp) / "x.png")]
        subprocess.run(cmd, check=True, capture_output=True)  # warm the OS file cache and Dr.Jit's kernel cache
        times = []
        for _ in range(runs):
            t = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t)
        prof = subprocess.run([sys.executable, "-X", "importtime", *cmd[1:]], check=True, capture_output=True,
                              text=True).stderr
    imports = []
    for line in prof.splitlines():
        parts = line.split("|")
        if line.startswith("import time:") and len(parts) == 3 and parts[1].strip().isdigit():
            imports.append((parts[2].rstrip(), int(parts[1])))
    top = [name for name, _ in imports if not name.startswith("  ")]  # top-level imports
    cumulative = {name.strip(): us for name, us in imports}
    return {"command": "phongref render " + Path(scene_file).name + " -o x.png", "runs": runs,
            "median_s": float(np.median(times)), "min_s": float(np.min(times)),
            "imports_s": sum(cumulative[n.strip()] for n in top) / 1e6,
            "slowest_imports": sorted(({"module": n.strip(), "ms": cumulative[n.strip()] / 1000} for n in top),
                                      key=lambda d: -d["ms"])[:12]}


#: The bare start ``compare_startup`` pairs phongref compare with: Dr.Jit and numpy imported, one kernel.
BARE_START = "import drjit, numpy; drjit.llvm.Float(1.0) + 1"


def compare_startup(*, runs: int = 7, size: int = 256) -> dict:
    """Whole-process wall time of ``phongref compare`` on a passing ``size``² image of the suite's
    sphere, against a bare start (:data:`BARE_START`) measured beside it (one of each in turn),
    with and without ``PYTHONDONTWRITEBYTECODE=1``: medians of ``runs``, and their ratios.

    ``cached``: the reference from the reference cache (a fresh folder that a first call fills,
    as the second call of a user's loop finds it); ``uncached``: ``--no-cache``, the reference
    rendered (Dr.Jit's own kernel cache warm)."""
    import os
    import re
    import subprocess
    import sys
    import tempfile
    from importlib import resources

    source = (resources.files("phongref") / "validation" / "scenes" / "sphere.toml").read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory(prefix="phongref-compare-startup") as tmp:
        scene = Path(tmp) / "sphere.toml"
        scene.write_text(re.sub(r"(?m)^(width|height) = \d+", lambda m: f"{m[1]} = {size}", source), encoding="utf-8")
        image = Path(tmp) / "candidate.png"
        env = {k: v for k, v in os.environ.items() if k not in ("PHONGREF_NO_CACHE", "PYTHONDONTWRITEBYTECODE")}
        env["PHONGREF_CACHE_DIR"] = str(Path(tmp) / "cache")
        phongref = [sys.executable, "-m", "phongref"]
        subprocess.run([*phongref, "render", str(scene), "-o", str(image)], check=True, capture_output=True, env=env)
        commands = {"bare": [sys.executable, "-c", BARE_START],
                    "cached": [*phongref, "compare", str(scene), str(image)],
                    "uncached": [*phongref, "compare", "--no-cache", str(scene), str(image)]}
        rows = []
        for flag in (False, True):
            run_env = dict(env, PYTHONDONTWRITEBYTECODE="1") if flag else env
            for cmd in commands.values():  # warm the OS file cache, the reference cache and Dr.Jit's kernels
                subprocess.run(cmd, check=True, capture_output=True, env=run_env)
            times: dict = {name: [] for name in commands}
            for _ in range(runs):
                for name, cmd in commands.items():
                    t = time.perf_counter()
                    subprocess.run(cmd, check=True, capture_output=True, env=run_env)  # (compare: exit 0, it passes)
                    times[name].append(time.perf_counter() - t)
            med = {name: float(np.median(t)) for name, t in times.items()}
            rows.append({"dont_write_bytecode": flag, **{f"{k}_s": v for k, v in med.items()},
                         "cached_ratio": med["cached"] / med["bare"], "uncached_ratio": med["uncached"] / med["bare"]})
    return {"command": f"phongref compare sphere.toml ({size}²) candidate.png", "bare": BARE_START, "runs": runs,
            "size": size, "rows": rows}


def rebase_cost(*, subdivisions: int = 7, size: int = 512, runs: int = 5, offset: float = 1e6) -> dict:
    """What a camera change costs a prepared renderer with ``render.origin = "camera"`` (positions
    re-based in float64 and uploaded) against the same frame without a change and against
    ``"world"``, on an icosphere ``offset`` from the origin. Medians of warm frames, in ms."""
    from dataclasses import replace

    from .backends import prepare
    from .stress import offset_scene

    base = offset_scene(offset, size=size)
    base = replace(base, objects=(replace(base.objects[0], mesh={"generator": "icosphere",
                                                                  "subdivisions": subdivisions}),))
    out = {"triangles": 20 * 4 ** subdivisions, "size": size, "offset": offset}
    for origin in ("camera", "world"):
        scene = base.with_render(origin=origin)
        with prepare(scene) as r:
            r.render()
            still, moved = [], []
            for k in range(runs):
                t = time.perf_counter()
                r.render()
                still.append(time.perf_counter() - t)
                eye = tuple(np.add(scene.camera.eye, (0.01 * (k + 1), 0.0, 0.0)))
                t = time.perf_counter()
                r.render(camera=replace(scene.camera, eye=eye))
                moved.append(time.perf_counter() - t)
        out[f"{origin}_still_ms"] = 1000 * float(np.median(still))
        out[f"{origin}_camera_change_ms"] = 1000 * float(np.median(moved))
    return out


def trade_study(*, subdivisions=(1, 2, 3, 4, 5), ssaa=(1, 2), precisions=PRECISIONS,
                backends=("raster", "pyrender", "mitsuba"), size: int = 256, runs: int = 3,
                surfaces=("sphere", "torus"), progress=None):
    """Every setting's warm frame time and error against the exact surface (``truth``), per surface.

    ``subdivisions`` are tessellation levels: icosphere subdivisions, or a torus of
    8·2^(level−1) × 2·that quads. One code path with ``phongref trade``: each surface's
    sweep is :func:`phongref.trade.sweep` on the benchmark scene, against the truth at the
    highest SSAA asked; rows also carry ``surface`` and ``subdivisions``.
    """
    from .trade import Level, sweep

    rows = []
    order = sorted(subdivisions, reverse=True)  # finest first, as trade's levels
    for surface in surfaces:
        levels = [Level.of(sphere_scene(s, size, surface=surface)) for s in order]
        scene = sphere_scene(order[0], size, surface=surface)
        measured, _, _, _ = sweep(scene, levels, reference="truth", shadings=SHADINGS, ssaa=ssaa,
                                  precisions=precisions, backends=backends, runs=runs,
                                  progress=(lambda msg: progress(f"{surface}: {msg}")) if progress else None)
        rows += [{"surface": surface, "subdivisions": order[r["level"]], **r} for r in measured]
    return rows


def scaling(*, subdivisions=(3, 4, 5, 6, 7, 8), sizes=(256, 512, 1024, 2048), runs: int = 3, progress=None):
    """Raster time against triangles (at 512²) and against pixels (at 20 480 triangles)."""
    rows = []
    for s in subdivisions:
        if progress:
            progress(f"scaling {20 * 4 ** s} triangles")
        _, warm, _ = time_frames(sphere_scene(s, 512), "raster", runs=runs)
        rows.append({"axis": "triangles", "triangles": 20 * 4 ** s, "pixels": 512 * 512, "ms": 1000 * warm})
    for size in sizes:
        if progress:
            progress(f"scaling {size}²")
        _, warm, _ = time_frames(sphere_scene(5, size), "raster", runs=runs)
        rows.append({"axis": "pixels", "triangles": 20 * 4 ** 5, "pixels": size * size, "ms": 1000 * warm})
    return rows


def memory_probe(*, size: int = 4096, ssaa: int = 2, subdivisions: int = 8) -> dict:
    """Render one large frame and report the process's peak resident memory (ru_maxrss).

    The visibility buffer costs 8 bytes per sample (double precision: 12) over the rows the
    triangles reach; the depth pass sweeps the spans with no candidate arrays, so the peak is
    bounded by the sample count and the spans, not by triangles × pixels.
    """
    from .backends import prepare

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    scene = sphere_scene(subdivisions, size, ssaa=ssaa)
    t = time.perf_counter()
    with prepare(scene) as renderer:
        image, info = renderer.render(), renderer.info
    seconds = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"size": size, "ssaa": ssaa, "samples": (size * ssaa) ** 2, "triangles": info["triangles"],
            "fragments": info["fragments"], "seconds": seconds, "peak_rss_mib": peak / 1024,
            "peak_rss_before_mib": before / 1024, "finite": bool(np.isfinite(image).all())}


_MACHINE: dict = {}


def machine() -> dict:
    """Python, CPU count, Dr.Jit, architecture, the LLVM backend's SIMD width (and how it was
    found: :func:`llvm_vector_width`) and the CPU clock (:func:`cpu_clock_ghz`); measured once."""
    import os

    import drjit as dr

    if not _MACHINE:
        width, how = llvm_vector_width()
        _MACHINE.update(python=platform.python_version(), cpus=os.cpu_count(), drjit=dr.__version__,
                        machine=platform.machine(), simd_width=width, simd_width_from=how, clock_ghz=cpu_clock_ghz())
    return dict(_MACHINE)


#: How the floor beside each grid cell is derived (:func:`frame_floor`), as the report says it.
FLOOR_NOTE = ("floor = one frame's operations (each compiled kernel: lanes × its IR operation count; each "
              "reduction, prefix sum, compression, memset or copy: one per element), from Dr.Jit's kernel "
              "history, ÷ (cores × the SIMD width of Dr.Jit's LLVM kernels × the CPU clock): every operation "
              "one vector instruction per cycle on every core, no memory stalls, no launch or Python cost: an estimate, "
              "not a bound (several instructions may issue per cycle; gathers, 64-bit operations, divisions cost more)")

_FLOOR_TABLE = """<h3>The machine's floor for each cell</h3>
<p>{{ note }}; here {{ machine.cpus }} cores × {{ machine.simd_width }} lanes ({{ machine.simd_width_from }}) ×
{{ '%.2f'|format(machine.clock_ghz or 0) }} GHz.</p>
<table id="floor"><tr><th>triangles</th><th>pixels</th><th>prepared ms</th><th>prepared / faster lean</th>
<th>lane operations</th><th>floor ms</th><th>floor / faster lean</th></tr>
{% for r in grid %}{% if not r.error and r.floor_ms %}<tr><td>{{ r.triangles }}</td><td>{{ r.size }}²</td>
<td>{{ '%.1f'|format(r.prepared_ms) }}</td><td>{{ '%.2f'|format(r.ratio) }}</td><td>{{ '{:,}'.format(r.lane_ops) }}</td>
<td>{{ '%.2f'|format(r.floor_ms) }}</td><td>{{ '%.2f'|format(r.floor_ratio) }}</td></tr>{% endif %}{% endfor %}
</table>
"""

#: The page's sections a run may leave out (``--scan-only``, ``--scan-triangles 0``, no ``--budget``),
#: as the page is given them then: empty.
_LEFT_OUT = {"grid": [], "scan": None, "startup": None, "budget": None, "memory": None}


def write_bench_report(data: dict, out_dir) -> Path:
    """``index.html`` (tables and plots) and ``bench.json`` into ``out_dir``."""
    from .report import COLOURS, figure, save_json, save_plot, templates

    out = Path(out_dir)
    (out / "img").mkdir(parents=True, exist_ok=True)
    plots = []
    trade = data.get("trade") or []
    fronts = {}
    for surface in sorted({r["surface"] for r in trade}):
        rows = [r for r in trade if r["surface"] == surface]
        fronts[surface] = pareto(rows)
        plt, fig, ax = figure((7, 4.5))
        for backend, marker in (("raster", "o"), ("pyrender", "s"), ("mitsuba", "^")):
            for shading, colour in COLOURS.items():
                pts = [(r["ms"], r["flip"]) for r in rows if r["backend"] == backend and r["shading"] == shading]
                if pts:
                    x, y = zip(*pts)
                    ax.scatter(x, y, marker=marker, color=colour, alpha=0.6, label=f"{backend} {shading}")
        ax.plot([r["ms"] for r in fronts[surface]], [r["flip"] for r in fronts[surface]], "k-", lw=1.5,
                label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        save_plot(plt, fig, ax, out / "img" / f"pareto-{surface}.png", xlabel="warm frame time (ms)",
                  ylabel=f"FLIP against the exact {surface}", title=f"Speed against accuracy ({surface}): every setting",
                  legend={"fontsize": 6, "ncol": 3})
        plots.append({"title": f"Pareto front, {surface}", "file": f"img/pareto-{surface}.png"})
    scal = data.get("scaling") or []
    for axis, key, label in (("triangles", "triangles", "triangles (512²)"), ("pixels", "pixels", "pixels (20 480 triangles)")):
        pts = [(r[key], r["ms"]) for r in scal if r["axis"] == axis]
        if pts:
            plt, fig, ax = figure((5, 3.6))
            x, y = zip(*pts)
            ax.loglog(x, y, "o-")
            save_plot(plt, fig, ax, out / "img" / f"scaling-{axis}.png", xlabel=label,
                      ylabel="raster warm frame (ms)", title=f"Cost against {axis}", legend=False)
            plots.append({"title": f"Cost against {axis}", "file": f"img/scaling-{axis}.png"})
    env = templates()
    written, data = data, {**_LEFT_OUT, **data}  # bench.json holds the run as measured
    grid = data.get("grid") or []
    lean = sorted({n for r in grid for n in (r.get("lean_ms") or {})})
    html = env.get_template("bench.html.j2").render(data=data, plots=plots, fronts=fronts, lean=lean,
                                                    references=REFERENCE_COLUMNS, stages=STAGES, lean_ssim=LEAN_SSIM)
    if any(r.get("floor_ms") for r in grid):  # the floor beside each cell's ratio (FLOOR_NOTE)
        floor = env.from_string(_FLOOR_TABLE).render(grid=grid, machine=data.get("machine") or {}, note=FLOOR_NOTE)
        html = html.replace("</body>", floor + "</body>", 1)
    (out / "index.html").write_text(html, encoding="utf-8")
    save_json(out / "bench.json", written)
    return out / "index.html"


# ---- scan-sized meshes: from file to first image ----------------------------------------------

#: The scan case's full size: 2 · 1024 · 2560 triangles, a closed torus grid (100 MB of binary PLY).
SCAN_TRIANGLES = 5_242_880
#: Its size under ``phongref bench --quick``.
SCAN_QUICK_TRIANGLES = 262_144

#: The scan case's view (both sides render it): the torus from above and in front, 1024².
SCAN_VIEW = {"eye": (0.0, 1.5, 3.2), "target": (0.0, 0.0, 0.0), "fov_y": 45.0, "near": 0.1, "far": 100.0}


def write_scan(stem: Path, triangles: int = SCAN_TRIANGLES, formats=("ply", "obj")) -> dict:
    """A closed torus grid of about ``triangles`` triangles (rows × 2.5·rows quads, vectorized)
    written as ``stem.ply`` (binary little-endian, float x y z, uchar/int faces) and ``stem.obj``
    (``v x y z``, ``f a b c``), no normals: what a scanner or a remesher writes. Returns
    {format: path} and the counts."""
    rows = max(3, int(round(math.sqrt(triangles / 5.0))))
    cols = max(3, triangles // (2 * rows))
    u = np.arange(cols) / cols * 2 * np.pi
    v = np.arange(rows) / rows * 2 * np.pi
    U, W = np.meshgrid(u, v)
    ring = 1.0 + 0.35 * np.cos(W)
    P = np.stack([ring * np.sin(U), 0.35 * np.sin(W), ring * np.cos(U)], axis=-1).reshape(-1, 3).astype(np.float32)
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a, b = i * cols + j, i * cols + (j + 1) % cols
    c, d = ((i + 1) % rows) * cols + (j + 1) % cols, ((i + 1) % rows) * cols + j
    F = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], 2).reshape(-1, 3)
    out = {"triangles": len(F), "vertices": len(P)}
    if "ply" in formats:
        head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(P)}\nproperty float x\nproperty float y\n"
                f"property float z\nelement face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
        faces = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", (3,))])
        faces["n"], faces["i"] = 3, F
        path = stem.with_suffix(".ply")
        with open(path, "wb") as f:
            f.write(head.encode("ascii"))
            f.write(P.astype("<f4").tobytes())
            f.write(faces.tobytes())
        out["ply"] = path
    if "obj" in formats:
        path = stem.with_suffix(".obj")
        with open(path, "w") as f:
            step = 1 << 18  # in slices: the text of one slice at a time
            for k in range(0, len(P), step):
                part = P[k:k + step]
                f.write(("v %.9g %.9g %.9g\n" * len(part)) % tuple(part.astype(float).ravel()))
            for k in range(0, len(F), step):
                part = F[k:k + step] + 1
                f.write(("f %d %d %d\n" * len(part)) % tuple(part.ravel()))
        out["obj"] = path
    return out


#: The phongref side: fresh process, import to the first image in memory (load_scene + render).
_SCAN_PHONGREF = r"""
import json, resource, sys, time
t0 = time.perf_counter()
import phongref
from phongref.progress import timings
from phongref import scene_from_dict
t1 = time.perf_counter()
path, size, view = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
scene = scene_from_dict({"camera": {"width": size, "height": size, **view},
                         "lights": [{"kind": "directional", "direction": [-0.4, -1.0, -0.6], "ambient": [0.1] * 3}],
                         "objects": [{"mesh": path}]})
t2 = time.perf_counter()
image = phongref.render(scene)
t3 = time.perf_counter()
steps = {}
for name, s in timings():
    steps[name] = steps.get(name, 0.0) + s
print(json.dumps({"import_s": t1 - t0, "load_scene_s": t2 - t1, "render_s": t3 - t2, "total_s": t3 - t0,
                  "steps": steps, "covered": float((image.max(axis=2) > 0).mean()),
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

#: The anchor: the leanest honest trimesh.load + pyrender OSMesa first frame of the same file
#: (no processing, trimesh's vertex normals, one primitive, pyrender's stock shader).
_SCAN_ANCHOR = r"""
import json, os, resource, sys, time
t0 = time.perf_counter()
os.environ["PYOPENGL_PLATFORM"] = "osmesa"
import numpy as np
if not hasattr(np, "infty"):  # pyrender still uses np.infty (removed in numpy 2)
    np.infty = np.inf
import trimesh, pyrender
t1 = time.perf_counter()
path, size, pose, view = sys.argv[1], int(sys.argv[2]), np.array(json.loads(sys.argv[3])), json.loads(sys.argv[4])
tm = trimesh.load(path, process=False, force="mesh")
t2 = time.perf_counter()
prim = pyrender.Primitive(positions=tm.vertices, normals=tm.vertex_normals, indices=tm.faces)
scene = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 1.0], ambient_light=[0.1, 0.1, 0.1])
scene.add(pyrender.Mesh([prim]))
scene.add(pyrender.PerspectiveCamera(yfov=np.radians(view["fov_y"]), znear=view["near"], zfar=view["far"],
                                     aspectRatio=1.0), pose=pose)
scene.add(pyrender.DirectionalLight(intensity=3.0), pose=pose)
renderer = pyrender.OffscreenRenderer(size, size)
colour, _ = renderer.render(scene)
t3 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "load_s": t2 - t1, "frame_s": t3 - t2, "total_s": t3 - t0,
                  "covered": float((colour.max(axis=2) > 0).mean()),
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _child(code: str, *args) -> dict:
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "PHONGREF_PROGRESS": "0"}
    run = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, env=env)
    if run.returncode != 0:
        raise RuntimeError(f"the timed process failed ({run.returncode}): {run.stderr.strip()[-2000:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def scan_first_image(triangles: int = SCAN_TRIANGLES, *, size: int = 1024, formats=("ply", "obj"), runs: int = 1,
                     progress=None) -> dict:
    """Import to first image of a scan-sized mesh file, phongref against trimesh + pyrender.

    The mesh (:func:`write_scan`) goes to a temporary folder, read once so both sides find it in
    the OS file cache; one small untimed phongref run warms Dr.Jit's kernel cache (a user's
    second scan finds it warm too). Then per format and run, each side in a fresh process,
    side by side: phongref ``scene_from_dict`` + ``render`` (with its steps: read, checks,
    assembly, upload; first frame = the render's rest), and the anchor ``trimesh.load`` +
    a pyrender OSMesa first frame. Ratios are phongref / anchor of the medians; peak memory
    is each process's maximum resident set.
    """
    import json
    import tempfile

    from .camera import view_matrix

    cam = Camera(width=size, height=size, **SCAN_VIEW)
    pose = np.linalg.inv(view_matrix(cam)).tolist()
    view = {k: list(v) if isinstance(v, tuple) else v for k, v in SCAN_VIEW.items()}
    out = {"size": size, "runs": runs, "rows": []}
    with tempfile.TemporaryDirectory(prefix="phongref-scan") as tmp:
        if progress:
            progress(f"writing a {triangles}-triangle mesh")
        files = write_scan(Path(tmp) / "scan", triangles, formats)
        warm = write_scan(Path(tmp) / "warm", 20_000, ("ply",))
        _child(_SCAN_PHONGREF, warm["ply"], size, json.dumps(view))
        out.update(triangles=files["triangles"], vertices=files["vertices"])
        for fmt in formats:
            path = files[fmt]
            path.read_bytes()  # into the OS file cache
            ours, theirs = [], []
            for k in range(runs):
                if progress:
                    progress(f"{fmt}: run {k + 1} of {runs}")
                ours.append(_child(_SCAN_PHONGREF, path, size, json.dumps(view)))
                theirs.append(_child(_SCAN_ANCHOR, path, size, json.dumps(pose), json.dumps(view)))
            med = lambda rows, key: float(np.median([r[key] for r in rows]))  # noqa: E731
            steps = {name: float(np.median([r["steps"].get(name, 0.0) for r in ours]))
                     for name in ("read", "checks", "assembly", "upload")}
            first_frame = med(ours, "render_s") - steps["assembly"] - steps["upload"]
            row = {"format": fmt, "megabytes": path.stat().st_size / 1e6,
                   "phongref": {"total_s": med(ours, "total_s"), "import_s": med(ours, "import_s"),
                                "load_scene_s": med(ours, "load_scene_s"), "render_s": med(ours, "render_s"),
                                **{f"{n}_s": s for n, s in steps.items()}, "first_frame_s": first_frame,
                                "peak_rss_mib": med(ours, "peak_rss_mib"), "covered": med(ours, "covered")},
                   "anchor": {"total_s": med(theirs, "total_s"), "import_s": med(theirs, "import_s"),
                              "load_s": med(theirs, "load_s"), "frame_s": med(theirs, "frame_s"),
                              "peak_rss_mib": med(theirs, "peak_rss_mib"), "covered": med(theirs, "covered")}}
            row["time_ratio"] = row["phongref"]["total_s"] / row["anchor"]["total_s"]
            row["memory_ratio"] = row["phongref"]["peak_rss_mib"] / row["anchor"]["peak_rss_mib"]
            out["rows"].append(row)
    return out
