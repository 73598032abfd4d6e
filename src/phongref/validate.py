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
import warnings
from importlib import resources
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .errors import BackendError, SceneError, SceneWarning
from .metrics import RECORDED, compare, silhouette_band
from .modes import SHADINGS
from .verdict import KINDS, MAXIMA, MIN_COVERAGE, MINIMA, judge  # re-exported: the suite's verdicts

__all__ = ["Case", "CaseResult", "load_suite", "select", "choose", "unmatched", "case_scene", "run_case", "run_suite",
           "run_distributed", "error_result", "judge", "set_path", "parse_value", "scene_with_overrides", "plan",
           "DEFAULT_SUITE", "MIN_COVERAGE", "KINDS", "CASE_KEYS"]

#: The default suite, shipped as package data (works from an installed wheel too).
DEFAULT_SUITE = Path(str(resources.files("phongref") / "validation" / "suite.toml"))
#: The keys a ``[[cases]]`` table (and ``[defaults]``) may have; anything else is an error that lists them.
CASE_KEYS = ("name", "scene", "kind", "figure", "sweep", "overrides", "reference_overrides", "shadings", "references",
             "threshold", "thresholds", "candidate_threshold", "reason")
SUITE_KEYS = ("defaults", "cases")
SWEEP_KEYS = ("path", "values", "labels")


@dataclass(frozen=True)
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
    kind: str = "agreement"
    figures: tuple = ()
    #: Thresholds for another renderer's image (``validate --candidates``); empty: the defaults
    #: of :data:`phongref.comparison.DEFAULT_THRESHOLDS`.
    candidate_threshold: dict = field(default_factory=dict)

    @property
    def id(self) -> str:
        return f"{self.name}/{self.shading}/{self.reference}"

    def scene_overrides(self, *, reference: bool = False) -> dict:
        """The values (dotted path → value) that make this case's scene of its scene file: its
        ``overrides`` (and ``reference_overrides`` when ``reference``), then its shading."""
        return {**self.overrides, **(self.reference_overrides if reference else {}), "render.shading": self.shading}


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
    kind: str = "agreement"
    figures: tuple = ()
    passed: bool = False
    failures: list = field(default_factory=list)
    error: str | None = None
    ssim: float | None = None
    psnr: float | None = None
    flip: float | None = None
    max_abs: float | None = None
    mean_abs: float | None = None
    within_1lsb: float | None = None
    within_1lsb_interior: float | None = None
    iou: float | None = None
    within_1lsb_silhouette: float | None = None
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
    #: A candidate image's verdict line (:func:`phongref.verdict.verdict_line`), None for phongref's own cases.
    verdict: str | None = None
    #: What came from the reference cache (:mod:`phongref.cache`): ``"reference"``, ``"test"`` (the
    #: images), ``"result"`` (the whole measured case: nothing it depends on changed).
    from_cache: list = field(default_factory=list)

    @property
    def status(self) -> str:
        """``pass``, ``fail`` or ``error`` (:data:`phongref.verdict.STATUSES`)."""
        from .verdict import status

        return status(self.passed, self.error)

    def as_json(self) -> dict:
        """Every field but the images (and the :attr:`status`), with infinities spelled for JSON."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "images"}
        d["status"] = self.status
        for k, v in d.items():  # JSON has no inf
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return d


# ---- suite files -------------------------------------------------------------------

def set_path(data: dict, path: str, value) -> None:
    """Set ``value`` at a dotted ``path`` of nested TOML data (``"objects.0.mesh.subdivisions"``).

    Integers index lists; missing tables are created. Raises ``IndexError``, ``ValueError`` or
    ``TypeError`` where the path does not fit the data, saying what is there (callers name the field).
    """
    keys = path.split(".")
    if not path or any(k == "" for k in keys):
        raise ValueError(f"empty key in {path!r}")

    def index(node: list, k: str, at: str) -> int:
        """``k`` as an index of the list ``node`` (at path ``at``), or the error that says what it holds."""
        if not k.removeprefix("-").isdigit():
            raise ValueError(f"{at} is a list: expected an index, not {k!r}")
        i = int(k)
        if not -len(node) <= i < len(node):
            raise IndexError(f"{at} has {len(node)} entr{'y' if len(node) == 1 else 'ies'}"
                             + ("" if not node else " (index 0)" if len(node) == 1 else f" (0 … {len(node) - 1})"))
        return i

    node = data
    for n, k in enumerate(keys[:-1]):
        at = ".".join(keys[:n]) or "the scene"
        if isinstance(node, list):
            node = node[index(node, k, at)]
        elif isinstance(node, dict):
            node = node.setdefault(k, {})
        else:
            raise TypeError(f"{k!r} is inside a value, not a table")
    last = keys[-1]
    if isinstance(node, list):
        node[index(node, last, ".".join(keys[:-1]))] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise TypeError(f"{last!r} is inside a value, not a table")


def parse_value(text: str):
    """A command-line value as TOML would read it (``false``, ``2``, ``[0.0, 1.0]``, ``"face"``); bare words are strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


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


def _strict(table, where: str, allowed) -> None:
    if not isinstance(table, dict):
        raise SceneError(where, table, "expected a table")
    for key in table:
        if key not in allowed:
            raise SceneError(f"{where}.{key}", table[key], "unknown key; allowed: " + ", ".join(allowed))


def _patterns(only) -> list[str] | None:
    """``only`` as a list of globs: a string, or several; comma lists split (``"a*,b*"``)."""
    if only is None:
        return None
    items = [only] if isinstance(only, str) else list(only)
    out = [p.strip() for item in items for p in str(item).split(",") if p.strip()]
    return out or None


def select(cases, only) -> list[Case]:
    """The cases whose id, name or group (the suite entry a sweep's cases come from: ``sphere`` for
    ``sphere-3``) matches any of the globs in ``only`` (the union; ``None`` keeps all)."""
    pats = _patterns(only)
    if pats is None:
        return list(cases)
    return [c for c in cases
            if any(fnmatch.fnmatch(c.id, p) or fnmatch.fnmatch(c.name, p) or (c.group and fnmatch.fnmatch(c.group, p))
                   for p in pats)]


def choose(cases, only, what: str, empty: SceneError, *, warn: bool = True) -> list:
    """The cases of ``cases`` that ``--only`` keeps (:func:`select` with the globs ``only``: their
    union), never none: the one place a run, an export or a pack picks its cases.

    Raises ``empty`` (the error of what gave the cases: a suite, a pack) where ``cases`` itself
    is empty, whatever the globs (none of them is to blame), and :func:`unmatched` where ``only``
    matches none of them (``what``: the kind of case wanted, as that error names it). A glob that
    matches none while others do (a typo in a comma list, say) is one :class:`SceneWarning` each
    (``warn``; off where the same globs were chosen by already).
    """
    if not cases:
        raise empty
    chosen = select(cases, only)
    if not chosen:
        raise unmatched(cases, only, what)
    for pattern in (_patterns(only) or ()) if warn else ():
        if not select(cases, pattern):
            warnings.warn(SceneWarning(f"--only {pattern!r} matches no {what}; the others chose "
                                       f"{len(chosen)} case{'s' if len(chosen) != 1 else ''}"), stacklevel=2)
    return chosen


def unmatched(cases, only, what: str = "case") -> SceneError:
    """The error for globs ``only`` that match none of ``cases`` (or, with ``what``, none of the kind
    wanted): it says how ``--only`` reads and names the cases there are."""
    names = sorted({c.name for c in cases})
    shown = ", ".join(names[:12]) + (f", … ({len(names)} in all)" if len(names) > 12 else "")
    return SceneError("--only", ",".join(_patterns(only) or ()), f"matches no {what} (--only takes globs of case "
                      f"ids, names or suite entries, several comma-separated or repeated: 'cube,sphere*'; the cases here: {shown})")


def _check_case(c: dict, where: str) -> None:
    from .backends import BACKENDS
    from .report import FIGURES
    from .modes import MODES

    for key in ("name", "scene"):
        if key not in c:
            raise SceneError(f"{where}.{key}", None, "every case needs a name and a scene")
    if c.get("kind", "agreement") not in KINDS:
        raise SceneError(f"{where}.kind", c["kind"], "expected one of " + ", ".join(KINDS))
    for name in _figures(c):
        if name not in FIGURES:
            raise SceneError(f"{where}.figure", name, "expected one of " + ", ".join(FIGURES))
    for ref in c.get("references", []):
        if ref not in BACKENDS:
            raise SceneError(f"{where}.references", ref, "expected one of " + ", ".join(BACKENDS))
    for shading in c.get("shadings", []):
        if shading not in MODES:
            raise SceneError(f"{where}.shadings", shading, "expected one of " + ", ".join(MODES))
    for shading in c.get("thresholds", {}):
        if shading not in MODES:
            raise SceneError(f"{where}.thresholds.{shading}", c["thresholds"][shading],
                             "per-mode thresholds are keyed by " + ", ".join(MODES))
    for metric, bound in {**c.get("threshold", {}), **c.get("candidate_threshold", {}),
                          **{k: v for t in c.get("thresholds", {}).values() for k, v in t.items()}}.items():
        if metric not in MINIMA + MAXIMA:
            raise SceneError(f"{where}.threshold.{metric}", bound, "expected one of " + ", ".join(MINIMA + MAXIMA))
    if "sweep" in c:
        sweep = c["sweep"]
        _strict(sweep, f"{where}.sweep", SWEEP_KEYS)
        if "path" not in sweep or not sweep.get("values"):
            raise SceneError(f"{where}.sweep", sweep, "a sweep needs a path and a non-empty list of values")
        if "labels" in sweep and len(sweep["labels"]) != len(sweep["values"]):
            raise SceneError(f"{where}.sweep.labels", sweep["labels"], "one label per value")


def _figures(c: dict) -> tuple:
    """The suite's ``figure`` key: one name or a list of names."""
    f = c.get("figure", ())
    return (f,) if isinstance(f, str) else tuple(f)


def load_suite(paths=(DEFAULT_SUITE,), *, only=None) -> list[Case]:
    """Expand suite files into cases (sweeps × shadings × references).

    The parser is strict: unknown keys are a :class:`SceneError` naming the allowed ones.
    ``only`` keeps the cases whose id, name or suite entry matches any of its globs (a string, a list, or
    comma-separated lists: the union).
    """
    cases = []
    for path in _suite_files(paths):
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise SceneError("suite", str(path), f"cannot be read ({exc})") from None
        _strict(data, path.name, SUITE_KEYS)
        defaults = data.get("defaults", {})
        _strict(defaults, f"{path.name}: defaults", CASE_KEYS)
        for i, entry in enumerate(data.get("cases", [])):
            where = f"{path.name}: cases[{i}]"
            _strict(entry, where, CASE_KEYS)
            c = {**defaults, **entry}
            _check_case(c, where)
            sweep = c.get("sweep")
            variants = [(c["name"], {}, None)]
            if sweep:
                labels = sweep.get("labels") or [_label(v) for v in sweep["values"]]
                variants = [(f"{c['name']}-{lab}", {sweep["path"]: v}, lab) for v, lab in zip(sweep["values"], labels)]
            for name, extra, variant in variants:
                for shading in c.get("shadings", list(SHADINGS)):
                    threshold = dict(c.get("threshold", {}))
                    threshold.update(c.get("thresholds", {}).get(shading, {}))
                    for ref in c.get("references", []):
                        cases.append(Case(name=name, scene_file=(path.parent / c["scene"]).resolve(), shading=shading,
                                          reference=ref, overrides={**c.get("overrides", {}), **extra},
                                          reference_overrides=dict(c.get("reference_overrides", {})),
                                          threshold=threshold, reason=c.get("reason", ""), group=c["name"],
                                          variant=variant, kind=c.get("kind", "agreement"), figures=_figures(c),
                                          candidate_threshold=dict(c.get("candidate_threshold", {}))))
    return select(cases, only)


def plan(cases, *, stress: bool, suites=()) -> str:
    """What a run will do, said before it starts: cases per kind and reference, and the stress study."""
    from collections import Counter

    kinds = Counter(c.kind for c in cases)
    refs = Counter(c.reference for c in cases)
    names = ", ".join(Path(s).name for s in suites)
    return (f"running {len(cases)} cases from {names or 'the suite'} "
            f"({', '.join(f'{n} {k}' for k, n in kinds.items())}; "
            f"references: {', '.join(f'{r} {n}' for r, n in refs.items())}); "
            + ("then the stress study (quick: offsets, scales, depth ranges, extremes; --no-stress skips it)"
               if stress else "no stress study (--stress adds it)"))


def _label(v) -> str:
    if isinstance(v, list):
        return "x".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v)
    return str(v)


def scene_with_overrides(path, overrides: dict, *, what: str = "override", profile: str | None = None):
    """Load the scene file ``path`` with values set at dotted paths (``{"render.renormalize": False}``).

    The suite's ``overrides`` and the CLI's ``--set PATH=VALUE`` both come here. A path that does
    not fit the scene's data is a :class:`SceneError` naming ``what`` and the path; the scene
    parser then checks the result as strictly as any scene file (an unknown key names the allowed ones).
    ``profile``: an established renderer's conventions (:func:`~phongref.profiles.put_profile`) over
    the file's values first, under the overrides (``--profile`` with ``--set``: ``--set`` wins).
    """
    from .loader import read_scene_data, scene_from_dict

    path = Path(path)
    data = read_scene_data(path)
    if profile is not None:
        from .profiles import put_profile

        data = put_profile(data, profile, later=overrides)
    for key, value in overrides.items():
        try:
            set_path(data, key, copy.deepcopy(value))
        except (IndexError, ValueError, TypeError) as exc:  # set_path's, each saying what is there
            why = exc.args[0] if exc.args and isinstance(exc.args[0], str) else ""
            raise SceneError(f"{what} {key}", value, f"does not fit the scene {path.name}"
                             + (f": {why}" if why else "")) from None
    return scene_from_dict(data, base_dir=path.parent, name=path.stem)


def case_scene(case: Case, *, reference: bool = False):
    """The scene of ``case`` (with the case's ``reference_overrides`` when ``reference``)."""
    return scene_with_overrides(case.scene_file, case.scene_overrides(reference=reference))


# ---- running and judging ---------------------------------------------------------------

def _case_scenes(case: Case):
    """(test scene, reference scene)."""
    from .references.opengl import seed_equivalent

    scene = case_scene(case)
    ref_scene = case_scene(case, reference=True) if case.reference_overrides else scene
    test_scene = seed_equivalent(scene) if case.reference == "pyrender-seed" else scene
    return test_scene, ref_scene


def _result_key(case: Case, test_scene, ref_scene, keep_images: bool) -> str:
    """The key of a case's measured result: the case, both images' keys, and the code that measures
    and judges it (this module and what it imports)."""
    from dataclasses import asdict

    from .cache import entry_key, image_key

    return entry_key("case", {"case": {k: v for k, v in asdict(case).items() if k != "scene_file"},
                              "test": image_key(test_scene, "raster"), "reference": image_key(ref_scene, case.reference),
                              "keep_images": keep_images}, code=(__name__,))


def _from_cache(stored: dict, result: CaseResult) -> CaseResult:
    for f in fields(CaseResult):
        if f.name in stored:
            setattr(result, f.name, tuple(stored[f.name]) if f.name == "figures" else stored[f.name])
    return result


def run_case(case: Case, *, raster_overrides: dict | None = None, keep_images: bool = False) -> CaseResult:
    """Render, measure and judge one case. Reference failures become the case's ``error``.

    Through the reference cache (:mod:`phongref.cache`): a case whose images and phongref's code
    are unchanged is its stored result (``from_cache`` holds ``"result"``); otherwise each image
    that is unchanged comes from the cache (``"reference"``, ``"test"``) and the case is measured again.
    """
    from .cache import coverage_mask, load_entry, lookup, store_entry
    from .geometry import object_mesh

    result = CaseResult(id=case.id, name=case.name, group=case.group, scene=str(case.scene_file.name),
                        shading=case.shading, reference=case.reference, threshold=case.threshold,
                        reason=case.reason, variant=case.variant, kind=case.kind, figures=case.figures)
    t0 = time.perf_counter()
    try:
        test_scene, ref_scene = _case_scenes(case)
        drawn = test_scene.with_render(**(raster_overrides or {}))  # the image under test
        key = _result_key(case, drawn, ref_scene, keep_images)
        stored = load_entry("case", key)
        if stored is not None:
            result = _from_cache(stored, result)
            result.from_cache = ["result", "test", "reference"]
            result.seconds = time.perf_counter() - t0
            return result
        test, test_hit = lookup(drawn, backend="raster")
        ref, ref_hit = lookup(ref_scene, backend=case.reference)
        result.from_cache = [name for name, hit in (("test", test_hit), ("reference", ref_hit)) if hit]
        result.triangles = sum(len(object_mesh(o, test_scene.base_dir, f"objects[{i}]").faces)
                               for i, o in enumerate(test_scene.objects))
        mask_t, _ = coverage_mask(test_scene, "raster")
        mask_r, _ = coverage_mask(ref_scene, "raster" if case.reference == "raster" else case.reference)
        m = compare(test, ref, mask_test=mask_t, mask_reference=mask_r, maps=True)
        m["coverage_test"] = float(mask_t.mean())
        bad = m["error_map"] > 1.0 / 255.0 + 1e-9
        result.silhouette_mismatch = int(np.sum(bad & silhouette_band(mask_r | mask_t)))
        for k in RECORDED:
            setattr(result, k, m.get(k))  # within_1lsb_silhouette: candidates only (comparison.measure)
        result.failures = judge(m, case.threshold)
        result.passed = not result.failures
        if keep_images:
            result.images = {"test": test, "reference": ref, "error": m["error_map"], "ssim": m["ssim_map"],
                             "flip": m["flip_map"]}
            if case.kind == "demonstration" or not result.passed:  # the report's per-pixel terms
                from .inspection import inspect_image

                result.images["inspect"] = inspect_image(drawn)
        store_entry("case", key, {f.name: getattr(result, f.name) for f in fields(CaseResult)
                                  if f.name not in ("seconds", "from_cache")})
    except (BackendError, SceneError) as exc:
        result.error = f"{exc.__class__.__name__}: {exc}"
        result.failures = [result.error]
    result.seconds = time.perf_counter() - t0
    return result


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
