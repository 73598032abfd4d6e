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
first, then pairs of the best singles, then triples grown greedily from the best pairs;
entries are ranked by what they explain (see :func:`diagnose_image`). An entry whose causes
are scene options or encodings says which ``phongref compare`` flags reproduce them
(:attr:`Diagnosis.reproduce`).

Coverage (for ``iou``) is what each image shows: the pixels whose value, in the
candidate's encoding and bit depth, differs from the scene's background by more than one
code (the tolerance of the verdict itself: a background one code off, or dithered, is
background). A covered pixel within one code of the background cannot be told apart in
either image and counts as uncovered in both.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from .backends import BACKENDS
from .errors import SceneError, SceneWarning
from .imageio import LoadedImage, encode, from_array, quantize, read_image
from .metrics import LSB, METRICS, RECORDED, compare, interior, share
from .scene import Scene
from .verdict import judge, verdict_line

__all__ = ["compare_image", "diagnose_image", "measure", "Comparison", "Diagnosis", "DEFAULT_THRESHOLDS", "DIAGNOSES",
           "REFERENCES", "METRICS", "RECORDED", "parse_threshold", "thresholds_with", "MIN_EXPLAINED", "UNREPRODUCIBLE",
           "PAIR_POOL", "TRIPLE_POOL", "encoding_flag"]

#: Thresholds for a renderer that is not phongref: structure, coverage, and 99 % of the interior
#: pixels within one code of the candidate's own encoding (other fill rules legitimately differ
#: at silhouettes, so those pixels are not held to it; every known convention mistake fails it).
DEFAULT_THRESHOLDS = {"ssim": 0.99, "iou": 0.99, "within_1lsb_interior": 0.99}
#: The backends a candidate can be compared against.
REFERENCES = ("raster", "pyrender", "mitsuba", "truth")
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
    "flat_per_fragment": "flat shading lit per fragment (the face normal, the model at every sample's position: "
                         "GLSL derivative normals, three.js flatShading) where the scene asks for one colour per face",
    "two_sided_lighting": "back faces lit with −n (OpenGL's two-sided lighting) where the scene lights them with n",
    "one_sided_lighting": "back faces lit with n where the scene asks for two-sided lighting (−n)",
    "local_viewer": "a viewer at the eye, v = normalize(eye − p), where the scene's is at infinity "
                    "(an orthographic camera, or render.viewer = \"infinite\")",
    "infinite_viewer": "a viewer at infinity, v = −view direction (OpenGL's fixed-function default), where the "
                       "scene's is at the eye",
    "normalized_specular": "the energy-normalized specular lobe, ·(α + 2)/(2π) for v·r or ·(α + 8)/(8π) for n·h, "
                           "as physically based engines scale it",
    "flat_for_smooth": "one colour per face (flat) where the scene asks for smooth shading (Gouraud or Phong)",
    "smooth_for_flat": "smooth shading (Gouraud or Phong) where the scene asks for flat",
    "supersampled": "an antialiased image (k×k samples a pixel, box-filtered) where the scene asks for fewer",
}
#: The ids no scene option or encoding reproduces (fix them in the image or the mesh).
UNREPRODUCIBLE = ("flipped_vertically", "bgr_order", "inverted_normals")
#: An entry is listed when its correction removes at least this fraction of the squared difference.
MIN_EXPLAINED = 0.25
#: Besides the best single cause with every other, pairs are formed among this many best singles.
PAIR_POOL = 4
#: Triples: this many best pairs, each with every single cause it does not overlap.
TRIPLE_POOL = 3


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
    if metric == "psnr" and v < 0:
        raise SceneError(f"threshold {metric}", value, "must be ≥ 0 (dB)")
    if metric != "psnr" and not 0.0 <= v <= 1.0:
        raise SceneError(f"threshold {metric}", value, "must be within [0, 1]")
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
    """[H, W] bool: pixels of ``image`` (linear) that differ from the background by more than one
    code as the candidate would store them (a background one code off, or dithered, is background)."""
    bg = np.asarray(background, dtype=np.float64).reshape(1, 1, 3)
    if candidate.bits:
        return (np.abs(_codes(image, candidate.encoding, candidate.bits) - _codes(bg, candidate.encoding, candidate.bits)) > 1).any(-1)
    return (np.abs(np.clip(image, 0.0, 1.0) - np.clip(bg, 0.0, 1.0)) > LSB + 1e-9).any(-1)


def measure(candidate: LoadedImage, reference: np.ndarray, background=(0.0, 0.0, 0.0), *, maps: bool = False,
            reference_bits: int | None = None) -> dict:
    """Every metric of ``candidate`` against the linear ``reference`` [H, W, 3].

    ``within_1lsb``: for an integer file, the fraction of pixels whose every channel is within
    one code of the reference encoded and quantized the same way; for float data, within 1/255
    in linear values. ``within_1lsb_interior``: the same over the pixels covered in both images
    and not next to a silhouette in either (:func:`phongref.metrics.interior`), the default
    verdict's strict test. ``iou`` and ``coverage`` / ``coverage_test`` use what each image
    shows (module docstring). With ``maps``: ``error_map``, ``ssim_map``, ``flip_map``.

    ``reference_bits``: the reference was itself quantized in linear values to this many bits
    (OpenGL's 8-bit framebuffer, :attr:`phongref.backends.Backend.framebuffer_bits`): its true
    value is known to half a step, so "within one code" is within one code of every value that
    step allows (in an sRGB file one linear step near black spans several codes).
    """
    mask_c = _shown(candidate, candidate.pixels, background)
    mask_r = _shown(candidate, reference, background)
    m = compare(candidate.pixels, reference, mask_test=mask_c, mask_reference=mask_r, maps=maps)
    m["coverage_test"] = float(mask_c.mean())
    half = 0.5 / ((1 << reference_bits) - 1) if reference_bits else 0.0
    if candidate.bits:
        codes = quantize(candidate.stored, candidate.bits)
        lo = _codes(np.clip(reference - half, 0.0, 1.0), candidate.encoding, candidate.bits)
        hi = _codes(np.clip(reference + half, 0.0, 1.0), candidate.encoding, candidate.bits)
        close = ((codes >= lo - 1) & (codes <= hi + 1)).all(-1)
    elif half:
        err = np.abs(np.clip(candidate.pixels, 0.0, 1.0) - np.clip(reference, 0.0, 1.0)).max(-1)
        close = err <= LSB + half + 1e-9
    else:
        return m
    m["within_1lsb"] = float(np.mean(close))
    m["within_1lsb_interior"] = share(close, interior(mask_c, mask_r))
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
    #: The ``phongref compare`` flags (``--encoding E``, ``--set PATH=VALUE``) that make phongref
    #: render and read the candidate under its conventions, for the causes that are scene options
    #: or encodings (row and channel order are not: they have none).
    reproduce: tuple[str, ...] = ()

    def as_json(self) -> dict:
        return {"causes": list(self.causes), "metrics": _json_metrics(self.metrics), "explains": self.explains,
                "explained": round(self.explained, 6), "detail": self.detail, "reproduce": list(self.reproduce)}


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
    conventions : tuple of str
        The ``phongref compare`` flags (``--set``, ``--encoding``) the candidate was checked
        under, when they change the scene file or the file's tags (a diagnosis's reproduce
        flags, say): the verdict says so. Empty: the scene as written, the file as tagged.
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
    conventions: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def verdict(self) -> str:
        """One line (:func:`phongref.verdict.verdict_line`): ``PASS``, ``FAIL: differs by known
        conventions: a + b (the failed bounds)`` when an entry of the diagnosis explains the
        difference, else ``FAIL: `` and the failed bounds."""
        return verdict_line(self.failures, self.diagnosis, under=self.conventions)

    def with_diagnosis(self, scene: Scene) -> "Comparison":
        """This comparison with its diagnosis (:func:`diagnose_image`) filled in."""
        if self.diagnosed:
            return self
        entries = diagnose_image(scene, self.candidate, self.maps["reference"], thresholds=self.thresholds,
                                 reference_bits=BACKENDS[self.reference].framebuffer_bits)
        return replace(self, diagnosis=entries, diagnosed=True)

    def case_result(self, *, shading: str, seconds: float = 0.0):
        """A :class:`~phongref.validate.CaseResult` for the HTML report, the candidate labelled by its file name."""
        from .validate import CaseResult

        m = self.metrics
        name = Path(self.scene).stem
        r = CaseResult(id=f"{name}/{shading}/{self.reference}", name=name, group="compare",
                       scene=self.scene, shading=shading, reference=self.reference, threshold=self.thresholds,
                       reason=f"{self.image} (read as {self.encoding}) against phongref's {self.reference} reference, "
                              "under the thresholds for a renderer that is not phongref"
                              + (f", checked under {' '.join(self.conventions)}." if self.conventions else "."),
                       passed=self.passed, failures=list(self.failures), seconds=seconds, label=self.image,
                       diagnosis=[d.as_json() for d in self.diagnosis], verdict=self.verdict,
                       images={"test": self.maps["candidate"], "reference": self.maps["reference"],
                               "error": self.maps["error"], "ssim": self.maps["ssim"]})
        for k in RECORDED:
            setattr(r, k, m.get(k))
        return r

    def as_json(self) -> dict:
        return {"scene": self.scene, "image": self.image, "reference": self.reference, "encoding": self.encoding,
                "metrics": _json_metrics(self.metrics), "thresholds": self.thresholds, "passed": self.passed,
                "failures": list(self.failures), "verdict": self.verdict, "conventions": list(self.conventions),
                "diagnosis": [d.as_json() for d in self.diagnosis]}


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
    #: The compare flags that reproduce it (:attr:`Diagnosis.reproduce`).
    reproduce: tuple = ()

    def __add__(self, other: "_Fix") -> "_Fix":
        def chain(f, g):
            if f is None or g is None:
                return f or g
            return lambda x: g(f(x))

        return _Fix(self.causes + other.causes, "; ".join(d for d in (self.detail, other.detail) if d),
                    self.touches | other.touches, chain(self.candidate, other.candidate), chain(self.scene, other.scene),
                    self.render_key + other.render_key, self.reproduce + other.reproduce)


def _toml(value) -> str:
    """A ``--set`` value as the CLI reads it back (TOML, bare words as strings)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, (int, float)) else str(value)


def _sets(path: str, **changes) -> tuple[str, ...]:
    return tuple(f"--set {path}{k}={_toml(v)}" for k, v in changes.items())


def _render_changes(**changes) -> dict:
    """A model fix that changes render options: the scene change and its ``--set`` flags."""
    return {"scene": lambda s: s.with_render(**changes), "reproduce": _sets("render.", **changes)}


def encoding_flag(encoding: str) -> tuple[str, ...]:
    """The ``phongref compare`` flag that reads a file with ``encoding`` (quoted when it has a space)."""
    return (f'--encoding "{encoding}"' if " " in encoding else f"--encoding {encoding}",)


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
    for other in ("linear", "srgb"):  # the other of the two, or either for a file read with another curve
        if candidate.encoding != other:
            add("srgb_vs_linear", {"encoding"}, f"decoded as {other}", candidate=lambda c, o=other: c.decoded_as(o),
                reproduce=encoding_flag(other))
    if candidate.encoding != "gamma 2.2":
        add("gamma_2_2", {"encoding"}, "decoded as gamma 2.2", candidate=lambda c: c.decoded_as("gamma 2.2"),
            reproduce=encoding_flag("gamma 2.2"))
    add("flipped_vertically", {"rows"}, candidate=lambda c: c.transformed(lambda a: a[::-1]))
    add("bgr_order", {"channels"}, candidate=lambda c: c.transformed(lambda a: a[..., ::-1]))
    # ---- the model ----
    if r.pixel_offset == 0.5:
        add("half_pixel_offset", {"pixel_offset"}, **_render_changes(pixel_offset=0.0))
    normals = _normals_needed(scene)
    if normals and _specular_needed(scene):
        if r.specular == "phong":
            add("blinn_vs_phong", {"specular"}, **_render_changes(specular="blinn"))
        else:
            add("phong_vs_blinn", {"specular"}, **_render_changes(specular="phong"))
        if r.highlight_guard:
            add("missing_highlight_guard", {"guard"}, **_render_changes(highlight_guard=False))
    if r.shading == "phong" and normals and r.renormalize:
        add("not_renormalized", {"shading"}, **_render_changes(renormalize=False))
    if r.shading == "phong":
        add("gouraud_for_phong", {"shading"}, **_render_changes(shading="gouraud"))
    if r.shading == "gouraud":
        add("phong_for_gouraud", {"shading"}, **_render_changes(shading="phong"))
    if r.shading in ("gouraud", "phong"):
        add("flat_for_smooth", {"shading"}, **_render_changes(shading="flat"))
    else:
        for smooth in ("gouraud", "phong"):
            add("smooth_for_flat", {"shading"}, smooth, **_render_changes(shading=smooth))
    for k in (2, 3, 4):  # another renderer's antialiasing (more would be lost in 8 bits at silhouettes alike)
        if k > r.ssaa:
            add("supersampled", {"ssaa"}, f"ssaa {k}", **_render_changes(ssaa=k))
    if r.shading == "flat" and r.flat_at == "centroid" and _positions_needed(scene):
        for corner in ("first", "last"):
            add("flat_at_vertex", {"flat_at"}, corner, **_render_changes(flat_at=corner))
    if r.shading == "flat" and r.flat_at != "fragment" and _positions_needed(scene):
        add("flat_per_fragment", {"flat_at"}, **_render_changes(flat_at="fragment"))
    if normals and r.cull == "none":  # back faces are seen: lit from which side?
        if r.two_sided:
            add("one_sided_lighting", {"two_sided"}, **_render_changes(two_sided=False))
        else:
            add("two_sided_lighting", {"two_sided"}, **_render_changes(two_sided=True))
    if normals and _specular_needed(scene):
        if scene.local_viewer:
            add("infinite_viewer", {"viewer"}, **_render_changes(viewer="infinite"))
        else:
            add("local_viewer", {"viewer"}, **_render_changes(viewer="local"))
        if r.specular_normalization == "none":
            add("normalized_specular", {"specular_normalization"}, **_render_changes(specular_normalization="energy"))
    if normals:
        winding = {i for i, o in enumerate(scene.objects)
                   if r.shading == "flat" or o.normals in ("face", "uniform", "area", "angle")}
        if winding:
            add("inverted_normals", {"normals", "cull"}, scene=lambda s, w=frozenset(winding): _inverted(s, set(w)))
    if normals and any(L.kind == "point" and L.falloff == "none" for L in scene.lights):
        def falloff(s):
            return replace(s, lights=tuple(replace(L, falloff="inverse_square") if L.kind == "point" else L
                                           for L in s.lights))

        add("inverse_square_falloff", {"falloff"}, scene=falloff,
            reproduce=sum((_sets(f"lights.{i}.", falloff="inverse_square") for i, L in enumerate(scene.lights)
                           if L.kind == "point" and L.falloff == "none"), ()))
    if normals and r.shading in ("gouraud", "phong"):
        for w in ("uniform", "area", "angle"):
            objs = {i for i, o in enumerate(scene.objects) if o.normals not in ("face", w)}
            if objs:
                add("other_normal_weighting", {"normals"}, w,
                    scene=lambda s, w=w, objs=frozenset(objs): _with_objects(
                        s, lambda i, o: replace(o, normals=w) if i in objs else o),
                    reproduce=sum((_sets(f"objects.{i}.", normals=w) for i in sorted(objs)), ()))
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
                   render: Callable[[Scene], np.ndarray] | None = None,
                   reference_bits: int | None = None) -> tuple[Diagnosis, ...]:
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
    reference_bits : int, optional
        The reference's own linear quantization (:func:`measure`).

    Returns
    -------
    tuple of Diagnosis
        Single causes, then pairs: the best single with each other, the :data:`PAIR_POOL`
        best singles among themselves, and each correction of the image (encoding, rows,
        channels: I of them) with every other cause; then triples: the :data:`TRIPLE_POOL` best
        pairs, each with every single cause it does not overlap. With N applicable single
        causes, at most N − 1 + 3 + I·(N − 1) pairs and 3·(N − 2) triples are tried; a pair
        with an image correction renders nothing new, any other try one image. An entry is
        listed when it removes at least :data:`MIN_EXPLAINED` of the squared difference, a pair
        only when it also halves what its best member leaves, a triple only when it halves what
        its pair and each of its members leave. Best first: entries that explain
        (the corrected comparison meets the thresholds) before those that do not, then by the
        squared difference that remains.
    """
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
    # pairs: the best single with every other, the next best among themselves, and every
    # correction of the image with every other cause (these render nothing new: a flipped image
    # can hide a convention whose correction alone makes the difference worse)
    pairs = [(singles[0], b) for b in singles[1:]] if singles else []
    pairs += [(a, b) for i, a in enumerate(singles[1:PAIR_POOL]) for b in singles[i + 2:PAIR_POOL]]
    pairs += [(a, b) for a in singles if a.fix.scene is None for b in singles if b is not a]
    tried_pairs, paired = [], set()
    for a, b in pairs:
        if a.fix.touches & b.fix.touches or frozenset((id(a), id(b))) in paired:
            continue
        paired.add(frozenset((id(a), id(b))))
        t = attempt(a.fix + b.fix)
        if t is None:
            continue
        tried_pairs.append(t)
        if t.explained >= MIN_EXPLAINED and t.mse < 0.5 * min(a.mse, b.mse):
            tries.append(t)
    # triples, greedily: the best pairs, each with every single it does not overlap; listed when
    # it halves what its pair leaves and what each of its causes leaves alone
    seen = set()
    for p in sorted(tried_pairs, key=lambda t: t.mse)[:TRIPLE_POOL]:
        for c in singles:
            causes = frozenset(p.fix.causes + c.fix.causes)
            if p.fix.touches & c.fix.touches or len(causes) < 3 or causes in seen:
                continue
            seen.add(causes)
            t = attempt(p.fix + c.fix)
            bar = min([p.mse] + [best[x].mse for x in causes])  # its pair, and each of its causes alone
            if t is not None and t.explained >= MIN_EXPLAINED and t.mse < 0.5 * bar:
                tries.append(t)
    entries = []
    for t in tries:
        m = measure(t.candidate, t.reference, scene.render.background, reference_bits=reference_bits)
        entries.append((t.mse, Diagnosis(t.fix.causes, _public(m), not judge(m, thresholds), t.explained, t.fix.detail,
                                         t.fix.reproduce)))
    entries.sort(key=lambda e: (not e[1].explains, e[0]))
    return tuple(d for _, d in entries)


# ---- the comparison ---------------------------------------------------------------------------

def _candidate(image, encoding: str) -> LoadedImage:
    if isinstance(image, LoadedImage):
        return image if encoding == "auto" else image.decoded_as(encoding)
    if isinstance(image, (str, Path)):
        return read_image(image, encoding=encoding)
    return from_array(image, encoding=encoding)  # auto: integer codes sRGB, floats linear (imageio.auto_encoding)


def compare_image(scene, image, *, reference: str = "raster", thresholds: dict | None = None,
                  diagnose: bool = False, encoding: str = "auto") -> Comparison:
    """Compare an image from another renderer with phongref's reference of ``scene``.

    Parameters
    ----------
    scene : Scene or path
        The scene the candidate rendered (a TOML path is loaded).
    image : path, ndarray [H, W, 3] or LoadedImage
        The candidate: a PNG / EXR / ``.npy`` file (read with ``encoding``, see
        :func:`phongref.imageio.read_image`), or an array: float values are linear, uint8 / uint16 codes
        sRGB under ``encoding="auto"`` (as an untagged PNG: :func:`phongref.imageio.auto_encoding`).
    reference : str
        The backend that renders the reference: one of :data:`REFERENCES`.
    thresholds : dict, optional
        metric → bound (default :data:`DEFAULT_THRESHOLDS`: ``ssim ≥ 0.99``, ``iou ≥ 0.99``, ``within_1lsb_interior ≥ 0.99``).
    diagnose : bool
        Also try the known mistakes (:func:`diagnose_image`).

    Raises
    ------
    SceneError
        A bad scene, image, reference or threshold; an image whose size is not the scene's.
    """
    from .cache import render
    from .loader import load_scene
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
    m = measure(cand, ref, scene.render.background, maps=True, reference_bits=BACKENDS[reference].framebuffer_bits)
    failures = tuple(judge(m, thresholds))
    entries = (diagnose_image(scene, cand, ref, thresholds=thresholds,
                              reference_bits=BACKENDS[reference].framebuffer_bits) if diagnose else ())
    maps = {"candidate": cand.pixels, "reference": ref, "error": m["error_map"], "ssim": m["ssim_map"]}
    return Comparison(scene=name or scene.name, image=cand.source, reference=reference, encoding=cand.encoding, bits=cand.bits,
                      metrics={k: v for k, v in m.items() if not k.endswith("_map")}, thresholds=thresholds,
                      failures=failures, diagnosis=entries, maps=maps, candidate=cand, diagnosed=diagnose)
