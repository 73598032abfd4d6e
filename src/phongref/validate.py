"""The validation suite: cases from ``validation/suite.toml``, run, measured and judged.

Results are data first (:class:`CaseResult`, the JSON); :mod:`phongref.report`
renders the HTML from them.
"""

from __future__ import annotations

import copy
import fnmatch
import math
import time
import tomllib
from importlib import resources
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .errors import BackendError, SceneError
from .metrics import compare

__all__ = ["Case", "CaseResult", "load_suite", "case_scene", "run_case", "run_suite", "run_distributed", "error_result",
           "judge", "DEFAULT_SUITE", "MIN_COVERAGE"]

#: The default suite, shipped as package data (works from an installed wheel too).
DEFAULT_SUITE = Path(str(resources.files("phongref") / "validation" / "suite.toml"))
#: Both images of a comparison must cover at least this fraction of pixels (blank never passes).
MIN_COVERAGE = 0.005
MINIMA = ("ssim", "psnr", "within_1lsb", "iou")
MAXIMA = ("flip", "max_abs", "mean_abs")


@dataclass
class Case:
    """One comparison: a scene in one shading mode against one reference."""

    name: str
    scene_file: Path
    shading: str
    reference: str
    overrides: dict
    reference_overrides: dict
    threshold: dict
    reason: str
    group: str
    variant: object = None
    #: Thresholds for another renderer's image (``validate --candidates``); empty: the defaults
    #: of :data:`phongref.comparison.DEFAULT_THRESHOLDS`.
    candidate_threshold: dict = field(default_factory=dict)

    @property
    def id(self) -> str:
        return f"{self.name}/{self.shading}/{self.reference}"


@dataclass
class CaseResult:
    """What one case measured; the JSON record of ``phongref validate``."""

    id: str
    name: str
    group: str
    scene: str
    shading: str
    reference: str
    threshold: dict
    reason: str
    variant: object = None
    passed: bool = False
    failures: list = field(default_factory=list)
    error: str | None = None
    ssim: float | None = None
    psnr: float | None = None
    flip: float | None = None
    max_abs: float | None = None
    mean_abs: float | None = None
    within_1lsb: float | None = None
    iou: float | None = None
    coverage: float | None = None
    coverage_test: float | None = None
    silhouette_mismatch: int | None = None
    triangles: int | None = None
    seconds: float = 0.0
    images: dict = field(default_factory=dict)
    #: What the tested image is called in the report (default: phongref and the shading mode).
    label: str | None = None
    #: Diagnosis entries (:meth:`phongref.comparison.Diagnosis.as_json`) of a candidate image.
    diagnosis: list = field(default_factory=list)

    def as_json(self) -> dict:
        """Every field but the images, with infinities spelled for JSON."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "images"}
        for k, v in d.items():  # JSON has no inf
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return d


# ---- suite files -------------------------------------------------------------------

def _set_path(data: dict, path: str, value) -> None:
    keys = path.split(".")
    node = data
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node.setdefault(k, {})
    last = keys[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


def _suite_files(paths) -> list[Path]:
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.glob("suite*.toml"))
            if not found:
                raise SceneError("suite", str(p), "the folder holds no suite*.toml")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise SceneError("suite", str(p), "no such suite file or folder")
    return out


def load_suite(paths=(DEFAULT_SUITE,), *, only: str | None = None) -> list[Case]:
    """Expand suite files into cases (sweeps × shadings × references), optionally filtered by a glob."""
    cases = []
    for path in _suite_files(paths):
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise SceneError("suite", str(path), f"cannot be read ({exc})") from None
        defaults = data.get("defaults", {})
        for i, entry in enumerate(data.get("cases", [])):
            where = f"{path.name}: cases[{i}]"
            c = {**defaults, **entry}
            for key in ("name", "scene"):
                if key not in c:
                    raise SceneError(f"{where}.{key}", None, "every case needs a name and a scene")
            from .backends import BACKENDS

            for ref in c.get("references", []):
                if ref not in BACKENDS:
                    raise SceneError(f"{where}.references", ref, "expected one of " + ", ".join(BACKENDS))
            sweep = c.get("sweep")
            variants = [(c["name"], {}, None)]
            if sweep:
                labels = sweep.get("labels") or [_label(v) for v in sweep["values"]]
                variants = [(f"{c['name']}-{lab}", {sweep["path"]: v}, lab) for v, lab in zip(sweep["values"], labels)]
            for name, extra, variant in variants:
                for shading in c.get("shadings", ["flat", "gouraud", "phong"]):
                    threshold = dict(c.get("threshold", {}))
                    threshold.update(c.get("thresholds", {}).get(shading, {}))
                    for ref in c.get("references", []):
                        case = Case(name=name, scene_file=(path.parent / c["scene"]).resolve(), shading=shading,
                                    reference=ref, overrides={**c.get("overrides", {}), **extra},
                                    reference_overrides=dict(c.get("reference_overrides", {})),
                                    threshold=threshold, reason=c.get("reason", ""), group=c["name"],
                                    variant=variant, candidate_threshold=dict(c.get("candidate_threshold", {})))
                        if only is None or fnmatch.fnmatch(case.id, only) or fnmatch.fnmatch(case.name, only):
                            cases.append(case)
    return cases


def _label(v) -> str:
    if isinstance(v, list):
        return "x".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v)
    return str(v)


def _scene(case: Case, extra: dict):
    from .scene import scene_from_dict

    try:
        data = tomllib.loads(case.scene_file.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SceneError("scene file", str(case.scene_file), f"cannot be read ({exc})") from None
    data = copy.deepcopy(data)
    for path, value in {**case.overrides, **extra}.items():
        try:
            _set_path(data, path, copy.deepcopy(value))
        except (KeyError, IndexError, ValueError, TypeError):
            raise SceneError(f"override {path}", value, f"does not fit the scene {case.scene_file.name}") from None
    data.setdefault("render", {})["shading"] = case.shading
    return scene_from_dict(data, base_dir=case.scene_file.parent, name=case.scene_file.stem)


def case_scene(case: Case, *, reference: bool = False):
    """The scene of ``case`` (with the case's ``reference_overrides`` when ``reference``)."""
    return _scene(case, case.reference_overrides if reference else {})


# ---- running and judging ---------------------------------------------------------------

def judge(metrics: dict, threshold: dict) -> list[str]:
    """The failed conditions (empty when the case passes), blank images included."""
    failures = []
    if metrics.get("coverage", 1.0) < MIN_COVERAGE or metrics.get("coverage_test", 1.0) < MIN_COVERAGE:
        failures.append(f"blank: coverage {metrics.get('coverage_test', 0):.4f} / {metrics.get('coverage', 0):.4f} "
                        f"below {MIN_COVERAGE}")
    for metric, bound in threshold.items():
        value = metrics.get(metric)
        if value is None:
            failures.append(f"{metric} not measured")
            continue
        lo = bound.get("min") if isinstance(bound, dict) else (bound if metric in MINIMA else None)
        hi = bound.get("max") if isinstance(bound, dict) else (bound if metric in MAXIMA else None)
        if lo is not None and not value >= lo:
            failures.append(f"{metric} = {value:.6g} < {lo:g}")
        if hi is not None and not value <= hi:
            failures.append(f"{metric} = {value:.6g} > {hi:g}")
    return failures


def _render_pair(case: Case, raster_overrides: dict):
    """(test image, reference image, test scene, reference scene)."""
    from . import render
    from .references.opengl import seed_equivalent

    scene = _scene(case, {})
    ref_scene = _scene(case, case.reference_overrides) if case.reference_overrides else scene
    test_scene = seed_equivalent(scene) if case.reference == "pyrender-seed" else scene
    test = render(test_scene, **raster_overrides)
    reference = render(ref_scene, backend=case.reference)
    return test, reference, test_scene, ref_scene


def run_case(case: Case, *, raster_overrides: dict | None = None, keep_images: bool = False) -> CaseResult:
    """Render, measure and judge one case. Reference failures become the case's ``error``."""
    from .geometry import object_mesh
    from .references import coverage_mask

    result = CaseResult(id=case.id, name=case.name, group=case.group, scene=str(case.scene_file.name),
                        shading=case.shading, reference=case.reference, threshold=case.threshold,
                        reason=case.reason, variant=case.variant)
    t0 = time.perf_counter()
    try:
        test, ref, test_scene, ref_scene = _render_pair(case, raster_overrides or {})
        result.triangles = sum(len(object_mesh(o, test_scene.base_dir, f"objects[{i}]").faces)
                               for i, o in enumerate(test_scene.objects))
        mask_t = coverage_mask(test_scene, "raster")
        mask_r = coverage_mask(ref_scene, "raster" if case.reference == "raster" else case.reference)
        m = compare(test, ref, mask_test=mask_t, mask_reference=mask_r, maps=True)
        m["coverage_test"] = float(mask_t.mean())
        bad = m["error_map"] > 1.0 / 255.0 + 1e-9
        result.silhouette_mismatch = int(np.sum(bad & _boundary(mask_r | mask_t)))
        for k in ("ssim", "psnr", "flip", "max_abs", "mean_abs", "within_1lsb", "iou", "coverage", "coverage_test"):
            setattr(result, k, m[k])
        result.failures = judge(m, case.threshold)
        result.passed = not result.failures
        if keep_images:
            result.images = {"test": test, "reference": ref, "error": m["error_map"], "ssim": m["ssim_map"]}
    except (BackendError, SceneError) as exc:
        result.error = f"{exc.__class__.__name__}: {exc}"
        result.failures = [result.error]
    result.seconds = time.perf_counter() - t0
    return result


def _boundary(mask: np.ndarray) -> np.ndarray:
    """Pixels of ``mask`` with a 4-neighbour outside it, or outside with one inside (the silhouette band)."""
    m = np.pad(mask, 1, mode="edge")
    inner = m[1:-1, 1:-1]
    diff = (inner != m[:-2, 1:-1]) | (inner != m[2:, 1:-1]) | (inner != m[1:-1, :-2]) | (inner != m[1:-1, 2:])
    return diff


def _run_one(args):
    case, raster_overrides, keep_images = args
    return run_case(case, raster_overrides=raster_overrides, keep_images=keep_images)


def run_suite(cases, *, jobs: int = 1, scheduler: str | None = None, raster_overrides: dict | None = None,
              keep_images: bool = True, progress=None) -> list[CaseResult]:
    """Run every case; results in the order of ``cases``.

    ``jobs > 1`` runs whole cases in that many worker processes; ``scheduler`` (``tcp://host:port``
    or ``local:N``) runs them on a Dask cluster (:func:`run_distributed`). ``progress(i, case)`` is
    called as each case starts (sequentially) or finishes (with workers).
    """
    cases = list(cases)
    if scheduler:
        return run_distributed(cases, scheduler, raster_overrides=raster_overrides, keep_images=keep_images,
                               progress=(lambda i, case, result: progress(i, case)) if progress else None)
    if jobs <= 1:
        results = []
        for i, case in enumerate(cases):
            if progress is not None:
                progress(i, case)
            results.append(run_case(case, raster_overrides=raster_overrides, keep_images=keep_images))
        return results
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    results = []
    with ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn")) as pool:
        work = [(c, raster_overrides, keep_images) for c in cases]
        for i, result in enumerate(pool.map(_run_one, work)):
            if progress is not None:
                progress(i, cases[i])
            results.append(result)
    return results


def error_result(case: Case, reason: str) -> CaseResult:
    """The result of a case that could not run to the end (its ``error`` says why)."""
    result = CaseResult(id=case.id, name=case.name, group=case.group, scene=str(case.scene_file.name),
                        shading=case.shading, reference=case.reference, threshold=case.threshold,
                        reason=case.reason, variant=case.variant)
    result.error = reason
    result.failures = [reason]
    return result


def run_distributed(cases, scheduler: str, *, raster_overrides: dict | None = None, keep_images: bool = True,
                    progress=None, client=None) -> list[CaseResult]:
    """:func:`run_case` of every case as a task on a Dask cluster (see :mod:`phongref.distributed`).

    Results are in the order of ``cases`` and equal a sequential run's apart from ``seconds``;
    a case whose worker died past the retries is an :func:`error_result`.
    """
    from functools import partial

    from .distributed import map_cases

    fn = partial(run_case, raster_overrides=raster_overrides, keep_images=keep_images)
    return map_cases(fn, cases, scheduler=scheduler, on_error=error_result, progress=progress, client=client)
