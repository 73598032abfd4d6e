"""Checking another renderer's image against phongref's reference of a scene, and naming its mistakes.

:func:`compare_image` measures a candidate image (a file or an array) against the
reference of a scene rendered by one of phongref's backends, judges it under the
thresholds for a renderer that is not phongref (:data:`DEFAULT_THRESHOLDS`), and
on request (``diagnose=True``) tries each known convention mistake:

- in image space, by transforming the candidate (decoding it with the other
  transfer function, flipping its rows, swapping its channels);
- in the model, by rendering the reference with the mistaken convention (phongref's
  rasterizer, which the suite checks against every reference, renders these).

Each try is measured like the comparison itself; a mistake *explains* the
difference when the corrected comparison meets the thresholds. Single causes come
first, then pairs of the best singles; entries are ranked by what they explain
(see :func:`diagnose_image`).

Coverage (for ``iou``) is what each image shows: the pixels whose value, in the
candidate's encoding and bit depth, differs from the scene's background. A covered
pixel exactly as dark as the background cannot be told apart in either image and
counts as uncovered in both.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import SceneError, SceneWarning
from .imageio import LoadedImage, encode, from_array, quantize, read_image
from .metrics import LSB, compare
from .scene import Scene

__all__ = ["compare_image", "diagnose_image", "measure", "Comparison", "Diagnosis", "DEFAULT_THRESHOLDS", "DIAGNOSES",
           "REFERENCES", "METRICS", "parse_threshold", "thresholds_with", "MIN_EXPLAINED"]

#: Thresholds for a renderer that is not phongref: structure, and coverage (other fill rules
#: legitimately differ at silhouettes, so not every pixel must match).
DEFAULT_THRESHOLDS = {"ssim": 0.99, "iou": 0.99}
#: The backends a candidate can be compared against.
REFERENCES = ("raster", "pyrender", "mitsuba", "truth")
#: The metrics of a comparison (and of each diagnosis entry), in JSON order.
METRICS = ("ssim", "psnr", "flip", "max_abs", "mean_abs", "within_1lsb", "iou")
#: The diagnosis vocabulary: ``a_vs_b`` / ``a_for_b`` = the candidate did *a* where the scene asked for *b*.
DIAGNOSES = {
    "srgb_vs_linear": "values encoded with the other curve (sRGB where linear was meant, or the reverse)",
    "gamma_2_2": "a pure 2.2 power instead of the sRGB curve",
    "flipped_vertically": "rows in the other order (row 0 at the bottom, as glReadPixels returns them)",
    "bgr_order": "blue and red swapped",
    "half_pixel_offset": "sampling at pixel corners, not centres",
    "blinn_vs_phong": "Blinn's n·h where the scene asks for Phong's v·r",
    "phong_vs_blinn": "Phong's v·r where the scene asks for Blinn's n·h",
    "missing_highlight_guard": "specular not zeroed where n·l ≤ 0",
    "not_renormalized": "the interpolated normal used without renormalizing it",
    "gouraud_for_phong": "colours interpolated (Gouraud) where the scene asks for per-pixel (Phong) shading",
    "phong_for_gouraud": "per-pixel (Phong) shading where the scene asks for Gouraud",
    "flat_at_vertex": "flat colour evaluated at a corner (first or last) instead of the centroid",
    "inverted_normals": "face normals from the clockwise cross product on counter-clockwise faces (the seed's formula)",
    "inverse_square_falloff": "diffuse and specular of point lights scaled by 1/d²",
    "other_normal_weighting": "vertex normals averaged with another weighting (uniform / area / angle)",
}
#: An entry is listed when its correction removes at least this fraction of the squared difference.
MIN_EXPLAINED = 0.25
#: Besides the best single cause with every other, pairs are formed among this many best singles.
PAIR_POOL = 4


def parse_threshold(text: str) -> tuple[str, float]:
    """``"ssim=0.995"`` → ``("ssim", 0.995)``; SceneError naming the text when it is not one."""
    metric, sep, value = str(text).partition("=")
    metric = metric.strip()
    if not sep or metric not in METRICS:
        raise SceneError("threshold", text, "expected METRIC=VALUE with METRIC one of " + ", ".join(METRICS))
    try:
        v = float(value)
    except ValueError:
        raise SceneError(f"threshold {metric}", value, "expected a number") from None
    if not math.isfinite(v):
        raise SceneError(f"threshold {metric}", value, "must be finite")
    return metric, v


def thresholds_with(overrides) -> dict:
    """:data:`DEFAULT_THRESHOLDS` updated by ``overrides`` (``"METRIC=VALUE"`` texts or a dict)."""
    out = dict(DEFAULT_THRESHOLDS)
    if isinstance(overrides, dict):
        out.update(_check_thresholds(overrides))
    else:
        out.update(parse_threshold(t) for t in overrides)
    return out


def _check_thresholds(thresholds) -> dict:
    if thresholds is None:
        return dict(DEFAULT_THRESHOLDS)
    if not isinstance(thresholds, dict):
        raise SceneError("thresholds", thresholds, "expected a dict metric -> bound")
    for metric in thresholds:
        if metric not in METRICS:
            raise SceneError(f"thresholds.{metric}", thresholds[metric], "unknown metric; expected one of " + ", ".join(METRICS))
    return dict(thresholds)


# ---- measuring ------------------------------------------------------------------------

def _codes(linear: np.ndarray, encoding: str, bits: int) -> np.ndarray:
    return quantize(encode(linear, encoding), bits)


def _shown(candidate: LoadedImage, image: np.ndarray, background) -> np.ndarray:
    """[H, W] bool: pixels of ``image`` (linear) that differ from the background as the candidate would store them."""
    bg = np.asarray(background, dtype=np.float64).reshape(1, 1, 3)
    if candidate.bits:
        return (np.abs(_codes(image, candidate.encoding, candidate.bits) - _codes(bg, candidate.encoding, candidate.bits)) >= 1).any(-1)
    return (np.abs(np.clip(image, 0.0, 1.0) - np.clip(bg, 0.0, 1.0)) > 0.5 * LSB).any(-1)


def measure(candidate: LoadedImage, reference: np.ndarray, background=(0.0, 0.0, 0.0), *, maps: bool = False) -> dict:
    """Every metric of ``candidate`` against the linear ``reference`` [H, W, 3].

    ``within_1lsb``: for an integer file, the fraction of pixels whose every channel is within
    one code of the reference encoded and quantized the same way; for float data, within 1/255
    in linear values. ``iou`` and ``coverage`` / ``coverage_test`` use what each image shows
    (module docstring). With ``maps``: ``error_map``, ``ssim_map``, ``flip_map``.
    """
    mask_c = _shown(candidate, candidate.pixels, background)
    mask_r = _shown(candidate, reference, background)
    m = compare(candidate.pixels, reference, mask_test=mask_c, mask_reference=mask_r, maps=maps)
    m["coverage_test"] = float(mask_c.mean())
    if candidate.bits:
        ref_codes = _codes(reference, candidate.encoding, candidate.bits)
        m["within_1lsb"] = float(np.mean((np.abs(quantize(candidate.stored, candidate.bits) - ref_codes) <= 1).all(-1)))
    return m


def _mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean((np.clip(a, 0.0, 1.0).astype(np.float64) - np.clip(b, 0.0, 1.0)) ** 2))


def _public(m: dict) -> dict:
    return {k: m[k] for k in METRICS if k in m}


# ---- results -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Diagnosis:
    """One tried explanation: the causes, the corrected comparison's metrics, and whether it passes.

    ``explained`` is the fraction of the squared difference the correction removes;
    ``detail`` names the variant tried where a cause has several (``"first"``, ``"uniform"``, ...).
    """

    causes: tuple[str, ...]
    metrics: dict
    explains: bool
    explained: float
    detail: str = ""

    def as_json(self) -> dict:
        return {"causes": list(self.causes), "metrics": _json_metrics(self.metrics), "explains": self.explains,
                "explained": round(self.explained, 6), "detail": self.detail}


@dataclass(frozen=True, eq=False)
class Comparison:
    """A candidate image measured against a scene's reference.

    Attributes
    ----------
    metrics : dict
        ``ssim, psnr, flip, max_abs, mean_abs, within_1lsb, iou`` (and ``coverage``, ``coverage_test``).
    thresholds : dict
        The bounds judged (metric → bound; ``{min: x}`` / ``{max: y}`` state the direction).
    failures : tuple of str
        The failed conditions; empty when the candidate passes.
    diagnosis : tuple of Diagnosis
        Best first; empty unless diagnosed.
    maps : dict
        ``candidate`` and ``reference`` (linear [H, W, 3]), ``error`` and ``ssim`` ([H, W]).
    """

    scene: str
    image: str
    reference: str
    encoding: str
    bits: int | None
    metrics: dict
    thresholds: dict
    failures: tuple[str, ...]
    diagnosis: tuple[Diagnosis, ...] = ()
    maps: dict = field(default_factory=dict, repr=False)
    candidate: LoadedImage | None = field(default=None, repr=False)
    diagnosed: bool = False

    @property
    def passed(self) -> bool:
        return not self.failures

    def with_diagnosis(self, scene: Scene) -> "Comparison":
        """This comparison with its diagnosis (:func:`diagnose_image`) filled in."""
        if self.diagnosed:
            return self
        entries = diagnose_image(scene, self.candidate, self.maps["reference"], thresholds=self.thresholds)
        return replace(self, diagnosis=entries, diagnosed=True)

    def case_result(self, *, shading: str, seconds: float = 0.0):
        """A :class:`~phongref.validate.CaseResult` for the HTML report, the candidate labelled by its file name."""
        from .validate import CaseResult

        m = self.metrics
        name = Path(self.scene).stem
        r = CaseResult(id=f"{name}/{shading}/{self.reference}", name=name, group="compare",
                       scene=self.scene, shading=shading, reference=self.reference, threshold=self.thresholds,
                       reason=f"{self.image} (read as {self.encoding}) against phongref's {self.reference} reference, "
                              "under the thresholds for a renderer that is not phongref.",
                       passed=self.passed, failures=list(self.failures), seconds=seconds, label=self.image,
                       diagnosis=[d.as_json() for d in self.diagnosis],
                       images={"test": self.maps["candidate"], "reference": self.maps["reference"],
                               "error": self.maps["error"], "ssim": self.maps["ssim"]})
        for k in ("ssim", "psnr", "flip", "max_abs", "mean_abs", "within_1lsb", "iou", "coverage", "coverage_test"):
            setattr(r, k, m.get(k))
        return r

    def as_json(self) -> dict:
        return {"scene": self.scene, "image": self.image, "reference": self.reference, "encoding": self.encoding,
                "metrics": _json_metrics(self.metrics), "thresholds": self.thresholds, "passed": self.passed,
                "failures": list(self.failures), "diagnosis": [d.as_json() for d in self.diagnosis]}


def _json_metrics(m: dict) -> dict:
    out = {}
    for k in METRICS:
        v = m.get(k)
        if isinstance(v, float) and not math.isfinite(v):
            v = None if math.isnan(v) else ("inf" if v > 0 else "-inf")
        out[k] = v
    return out


# ---- the mistakes ---------------------------------------------------------------------------

@dataclass(frozen=True)
class _Fix:
    """One way to undo a mistake: on the candidate, on the reference's scene, or both (for pairs)."""

    causes: tuple[str, ...]
    detail: str
    touches: frozenset
    candidate: Callable[[LoadedImage], LoadedImage] | None = None
    scene: Callable[[Scene], Scene] | None = None
    #: Names the reference render of the model part (a pair with an image-space part shares it).
    render_key: tuple = ()

    def __add__(self, other: "_Fix") -> "_Fix":
        def chain(f, g):
            if f is None or g is None:
                return f or g
            return lambda x: g(f(x))

        return _Fix(self.causes + other.causes, "; ".join(d for d in (self.detail, other.detail) if d),
                    self.touches | other.touches, chain(self.candidate, other.candidate), chain(self.scene, other.scene),
                    self.render_key + other.render_key)


def _render_changes(**changes) -> Callable[[Scene], Scene]:
    return lambda s: s.with_render(**changes)


def _specular_needed(scene: Scene) -> bool:
    from .geometry import requirements

    return any(s for _, s in requirements(scene).lights)


def _normals_needed(scene: Scene) -> bool:
    from .geometry import requirements

    return requirements(scene).normals


def _positions_needed(scene: Scene) -> bool:
    from .geometry import requirements

    return requirements(scene).positions


def _with_objects(scene: Scene, fn) -> Scene:
    return replace(scene, objects=tuple(fn(i, o) for i, o in enumerate(scene.objects)))


def _inverted(scene: Scene, which: set) -> Scene:
    """``scene`` with the winding of objects ``which`` reversed (their computed normals point inwards), no culling."""
    from .geometry import object_mesh

    def flip(i, o):
        if i not in which:
            return o
        m = object_mesh(o, scene.base_dir, f"objects[{i}]")
        # the same mesh (materials, polygons) with the other winding, kept as it is (no repair)
        return replace(o, mesh=replace(m, faces=m.faces[:, [0, 2, 1]]), orient="keep")

    return _with_objects(scene, flip).with_render(cull="none")


def _fixes(scene: Scene, candidate: LoadedImage) -> list[_Fix]:
    """Every applicable correction for ``scene`` and ``candidate`` (several variants for some causes)."""
    r = scene.render
    out = []

    def add(cause, touches, detail="", **kw):
        key = (cause, detail) if "scene" in kw else ()
        out.append(_Fix((cause,), detail, frozenset(touches), render_key=key, **kw))

    # ---- image space ----
    other = "srgb" if candidate.encoding == "linear" else "linear"
    add("srgb_vs_linear", {"encoding"}, f"decoded as {other}", candidate=lambda c: c.decoded_as(other))
    if candidate.encoding != "gamma 2.2":
        add("gamma_2_2", {"encoding"}, "decoded as gamma 2.2", candidate=lambda c: c.decoded_as("gamma 2.2"))
    add("flipped_vertically", {"rows"}, candidate=lambda c: c.transformed(lambda a: a[::-1]))
    add("bgr_order", {"channels"}, candidate=lambda c: c.transformed(lambda a: a[..., ::-1]))
    # ---- the model ----
    if r.pixel_offset == 0.5:
        add("half_pixel_offset", {"pixel_offset"}, scene=_render_changes(pixel_offset=0.0))
    normals = _normals_needed(scene)
    if normals and _specular_needed(scene):
        if r.specular == "phong":
            add("blinn_vs_phong", {"specular"}, scene=_render_changes(specular="blinn"))
        else:
            add("phong_vs_blinn", {"specular"}, scene=_render_changes(specular="phong"))
        if r.highlight_guard:
            add("missing_highlight_guard", {"guard"}, scene=_render_changes(highlight_guard=False))
    if r.shading == "phong" and normals and r.renormalize:
        add("not_renormalized", {"shading"}, scene=_render_changes(renormalize=False))
    if r.shading == "phong":
        add("gouraud_for_phong", {"shading"}, scene=_render_changes(shading="gouraud"))
    if r.shading == "gouraud":
        add("phong_for_gouraud", {"shading"}, scene=_render_changes(shading="phong"))
    if r.shading == "flat" and r.flat_at == "centroid" and _positions_needed(scene):
        for corner in ("first", "last"):
            add("flat_at_vertex", {"flat_at"}, corner, scene=_render_changes(flat_at=corner))
    if normals:
        winding = {i for i, o in enumerate(scene.objects)
                   if r.shading == "flat" or o.normals in ("face", "uniform", "area", "angle")}
        if winding:
            add("inverted_normals", {"normals", "cull"}, scene=lambda s, w=frozenset(winding): _inverted(s, set(w)))
    if normals and any(L.kind == "point" and L.falloff == "none" for L in scene.lights):
        def falloff(s):
            return replace(s, lights=tuple(replace(L, falloff="inverse_square") if L.kind == "point" else L
                                           for L in s.lights))

        add("inverse_square_falloff", {"falloff"}, scene=falloff)
    if normals and r.shading in ("gouraud", "phong"):
        for w in ("uniform", "area", "angle"):
            objs = {i for i, o in enumerate(scene.objects) if o.normals not in ("face", w)}
            if objs:
                add("other_normal_weighting", {"normals"}, w,
                    scene=lambda s, w=w, objs=frozenset(objs): _with_objects(
                        s, lambda i, o: replace(o, normals=w) if i in objs else o))
    return out


# ---- diagnosing -----------------------------------------------------------------------------

@dataclass
class _Try:
    fix: _Fix
    candidate: LoadedImage
    reference: np.ndarray
    mse: float
    explained: float


def diagnose_image(scene: Scene, candidate: LoadedImage, reference: np.ndarray, *, thresholds: dict | None = None,
                   render: Callable[[Scene], np.ndarray] | None = None) -> tuple[Diagnosis, ...]:
    """Try each known mistake (:data:`DIAGNOSES`) and rank the tries by how much of the difference they explain.

    Parameters
    ----------
    scene : Scene
        What the candidate should have rendered.
    candidate : LoadedImage
    reference : ndarray, [H, W, 3]
        The scene's reference (linear).
    thresholds : dict, optional
        Judge of ``explains`` (default :data:`DEFAULT_THRESHOLDS`).
    render : callable, optional
        Scene → linear image, for the model's alternative conventions (default: phongref's rasterizer).

    Returns
    -------
    tuple of Diagnosis
        Single causes, then pairs: the best single with each other, and the :data:`PAIR_POOL`
        best singles among themselves. An entry is listed when it removes at least
        :data:`MIN_EXPLAINED` of the squared difference, a pair only when it also halves what
        its best member leaves. Best first: entries that explain
        (the corrected comparison meets the thresholds) before those that do not, then by the
        squared difference that remains.
    """
    from .verdict import judge

    thresholds = _check_thresholds(thresholds)
    if render is None:
        from .backends import render as render_scene

        render = render_scene
    base = _mse(candidate.pixels, reference)
    renders: dict = {}

    def model(key, make: Callable[[], Scene]) -> np.ndarray:
        if key not in renders:
            # the alternatives are phongref's own constructions (an inverted winding, say): what
            # they would warn about is the mistake being tried, not the user's input
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SceneWarning)
                renders[key] = render(make())
        return renders[key]

    def attempt(fix: _Fix) -> _Try | None:
        cand = fix.candidate(candidate) if fix.candidate else candidate
        ref = reference
        if fix.scene is not None:
            alt, plain = model(fix.render_key, lambda: fix.scene(scene)), model(("unchanged",), lambda: scene)
            if fix.candidate is None and np.array_equal(alt, plain):
                return None  # the other convention renders this scene the same: it cannot be a cause here
            # the reference with the convention's own change (alternatives are rendered by ``render``, the
            # reference may be another backend: adding the difference keeps that backend's rounding out)
            ref = reference + (alt - plain)
        mse = _mse(cand.pixels, ref)
        return _Try(fix, cand, ref, mse, (1.0 - mse / base) if base > 0 else 0.0)

    best: dict = {}
    for fix in _fixes(scene, candidate):
        t = attempt(fix)
        if t is None:
            continue
        cause = fix.causes[0]
        if cause not in best or t.mse < best[cause].mse:
            best[cause] = t
    singles = sorted(best.values(), key=lambda t: t.mse)
    tries = [t for t in singles if t.explained >= MIN_EXPLAINED]
    # pairs: the best single with every other, and the next best among themselves
    pairs = [(singles[0], b) for b in singles[1:]] if singles else []
    pairs += [(a, b) for i, a in enumerate(singles[1:PAIR_POOL]) for b in singles[i + 2:PAIR_POOL]]
    for a, b in pairs:
        if a.fix.touches & b.fix.touches:
            continue
        t = attempt(a.fix + b.fix)
        if t is not None and t.explained >= MIN_EXPLAINED and t.mse < 0.5 * min(a.mse, b.mse):
            tries.append(t)
    entries = []
    for t in tries:
        m = measure(t.candidate, t.reference, scene.render.background)
        entries.append((t.mse, Diagnosis(t.fix.causes, _public(m), not judge(m, thresholds), t.explained, t.fix.detail)))
    entries.sort(key=lambda e: (not e[1].explains, e[0]))
    return tuple(d for _, d in entries)


# ---- the comparison ---------------------------------------------------------------------------

def _candidate(image, encoding: str) -> LoadedImage:
    if isinstance(image, LoadedImage):
        return image if encoding == "auto" else image.decoded_as(encoding)
    if isinstance(image, (str, Path)):
        return read_image(image, encoding=encoding)
    return from_array(image, encoding="linear" if encoding == "auto" else encoding)


def compare_image(scene, image, *, reference: str = "raster", thresholds: dict | None = None,
                  diagnose: bool = False, encoding: str = "auto") -> Comparison:
    """Compare an image from another renderer with phongref's reference of ``scene``.

    Parameters
    ----------
    scene : Scene or path
        The scene the candidate rendered (a TOML path is loaded).
    image : path, ndarray [H, W, 3] or LoadedImage
        The candidate: a PNG / EXR / ``.npy`` file (read with ``encoding``, see
        :func:`phongref.imageio.read_image`) or linear float values.
    reference : str
        The backend that renders the reference: one of :data:`REFERENCES`.
    thresholds : dict, optional
        metric → bound (default :data:`DEFAULT_THRESHOLDS`: ``ssim ≥ 0.99``, ``iou ≥ 0.99``).
    diagnose : bool
        Also try the known mistakes (:func:`diagnose_image`).

    Raises
    ------
    SceneError
        A bad scene, image, reference or threshold; an image whose size is not the scene's.
    """
    from .backends import render
    from .loader import load_scene
    from .verdict import judge

    name = None
    if not isinstance(scene, Scene):
        name, scene = str(scene), load_scene(scene)
    if reference not in REFERENCES:
        raise SceneError("reference", reference, "expected one of " + ", ".join(repr(r) for r in REFERENCES))
    thresholds = _check_thresholds(thresholds)
    cand = _candidate(image, encoding)
    cam = scene.camera
    h, w = cand.pixels.shape[:2]
    if (w, h) != (cam.width, cam.height):
        raise SceneError("image", f"{cand.source}: {w}×{h}",
                         f"the scene renders {cam.width}×{cam.height} (camera.width × camera.height)")
    ref = render(scene, backend=reference)
    m = measure(cand, ref, scene.render.background, maps=True)
    failures = tuple(judge(m, thresholds))
    entries = diagnose_image(scene, cand, ref, thresholds=thresholds) if diagnose else ()
    maps = {"candidate": cand.pixels, "reference": ref, "error": m["error_map"], "ssim": m["ssim_map"]}
    return Comparison(scene=name or scene.name, image=cand.source, reference=reference, encoding=cand.encoding, bits=cand.bits,
                      metrics={k: v for k, v in m.items() if not k.endswith("_map")}, thresholds=thresholds,
                      failures=failures, diagnosis=entries, maps=maps, candidate=cand, diagnosed=diagnose)
