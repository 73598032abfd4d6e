"""``phongref compare``: a candidate image measured against the reference of a scene, judged, and on
request diagnosed (:func:`compare_image` → :class:`Comparison`).

Contract: :func:`compare_image` reads the candidate, renders the reference with one of
:data:`~.thresholds.REFERENCES`, measures it (:func:`~.measuring.measure`, with the edge tolerance
of a conformant GPU), judges it (:func:`phongref.verdict.judge`) and, with ``diagnose``, searches the
conventions table (:func:`~.search.search`). Every diagnosis entry that a scene option or encoding
reproduces carries the complete command that re-checks the image under those conventions
(:attr:`~.results.Diagnosis.command`): the comparison's own command (:attr:`Comparison.command`:
scene, image, ``--reference``, ``--encoding``, ``--threshold``, ``--set``) with the entry's flags
put in.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..backends import BACKENDS
from ..errors import SceneError
from ..imageio import LoadedImage, from_array, read_image
from ..metrics import RECORDED
from ..profiles import PROFILES
from ..scene import MAX_SNAP_BITS, Scene, check_number
from ..verdict import judge, verdict_line
from .measuring import EdgeTolerance, edge_tolerance, measure
from .results import Diagnosis, Tried, json_metrics
from .search import search
from .thresholds import REFERENCES, SNAP_BITS, check_thresholds, threshold_flags

__all__ = ["compare_image", "Comparison", "encoding_flag", "compare_command"]


def encoding_flag(encoding: str) -> tuple[str, ...]:
    """The ``phongref compare`` argv tokens that read a file with ``encoding``."""
    return ("--encoding", encoding)


def compare_command(scene: str, image: str, *, reference: str = "raster", encoding: str = "auto",
                    thresholds: dict | None = None, snap_bits: int = SNAP_BITS, flags=()) -> tuple[str, ...]:
    """The ``phongref compare`` argv that judges ``image`` against ``scene`` (both as a shell names them)
    as a comparison with these settings does: its reference, encoding, thresholds and snapping where they
    are not the defaults, then ``flags`` (``--profile`` and ``--set`` tokens)."""
    return (("phongref", "compare", scene, image)
            + (("--reference", reference) if reference != "raster" else ())
            + (encoding_flag(encoding) if encoding != "auto" else ()) + threshold_flags(thresholds or {})
            + (("--snap-bits", str(snap_bits)) if snap_bits != SNAP_BITS else ()) + tuple(flags))


@dataclass(frozen=True, eq=False)
class Comparison:
    """A candidate image measured against a scene's reference.

    Attributes
    ----------
    metrics : dict
        ``ssim, psnr, flip, max_abs, mean_abs, within_1lsb, within_1lsb_interior, iou,
        within_1lsb_silhouette`` (and ``coverage``, ``coverage_test``).
    thresholds : dict
        The bounds judged (metric → bound; ``{min: x}`` / ``{max: y}`` state the direction).
    failures : tuple of str
        The failed conditions; empty when the candidate passes.
    diagnosis : tuple of Diagnosis
        Best first; empty unless diagnosed.
    tried : Tried or None
        What the diagnosis tried (None unless diagnosed).
    maps : dict
        ``candidate`` and ``reference`` (linear [H, W, 3]), ``error`` and ``ssim`` ([H, W]).
    conventions : tuple of str
        The ``phongref compare`` argv tokens (``--set``, ``--encoding``) the candidate was checked
        under, when they change the scene file or the file's tags (a diagnosis's reproduce flags,
        say): the verdict says so. Empty: the scene as written, the file as tagged.
    command : tuple of str
        This comparison as a ``phongref compare`` argv (empty when the scene or the image is no file).
    reference_from_cache : bool
        Whether the reference image came from the reference cache (:mod:`phongref.cache`), not a render.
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
    command: tuple[str, ...] = ()
    tried: Tried | None = None
    tolerance: EdgeTolerance | None = field(default=None, repr=False)
    #: The sub-pixel snapping tolerated (``tolerance`` is made from it where needed).
    snap_bits: int = SNAP_BITS
    reference_from_cache: bool = False

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def verdict(self) -> str:
        """One line (:func:`phongref.verdict.verdict_line`): ``PASS``, ``FAIL: differs by known
        conventions: a + b (the failed bounds)`` when an entry of the diagnosis explains the
        difference, else ``FAIL: `` and the failed bounds."""
        return verdict_line(self.failures, self.diagnosis, under=(shlex.join(self.conventions),) if self.conventions else ())

    def with_diagnosis(self, scene: Scene) -> "Comparison":
        """This comparison with its diagnosis (:func:`~.search.search`) filled in."""
        if self.diagnosed:
            return self
        tolerance = self.tolerance or edge_tolerance(scene, bits=self.snap_bits)
        from ..cache import render as cached  # the alternatives too: a repeated diagnosis renders nothing again

        entries, tried = search(scene, self.candidate, self.maps["reference"], thresholds=self.thresholds,
                                render=cached,
                                reference_bits=BACKENDS[self.reference].framebuffer_bits, tolerance=tolerance,
                                failures=self.failures)
        entries = tuple(d.with_command(self.command) for d in entries)
        return replace(self, diagnosis=entries, diagnosed=True, tried=tried, tolerance=tolerance)

    def case_result(self, *, shading: str, seconds: float = 0.0):
        """A :class:`~phongref.validate.CaseResult` for the HTML report, the candidate labelled by its file name."""
        from ..validate import CaseResult

        m = self.metrics
        name = Path(self.scene).stem
        r = CaseResult(id=f"{name}/{shading}/{self.reference}", name=name, group="compare",
                       scene=self.scene, shading=shading, reference=self.reference, threshold=self.thresholds,
                       reason=f"{self.image} (read as {self.encoding}) against phongref's {self.reference} reference, "
                              "under the thresholds for a renderer that is not phongref"
                              + (f", checked under {shlex.join(self.conventions)}." if self.conventions else ".")
                              + (f" The diagnosis {self.tried.sentence()}." if self.tried else ""),
                       passed=self.passed, failures=list(self.failures), seconds=seconds, label=self.image,
                       diagnosis=[d.as_json() for d in self.diagnosis], verdict=self.verdict,
                       images={"test": self.maps["candidate"], "reference": self.maps["reference"],
                               "error": self.maps["error"], "ssim": self.maps["ssim"]})
        for k in RECORDED:
            setattr(r, k, m.get(k))
        return r

    def as_json(self) -> dict:
        return {"scene": self.scene, "image": self.image, "reference": self.reference, "encoding": self.encoding,
                "metrics": json_metrics(self.metrics), "thresholds": self.thresholds, "passed": self.passed,
                "failures": list(self.failures), "verdict": self.verdict, "conventions": list(self.conventions),
                "command": list(self.command), "diagnosis": [d.as_json() for d in self.diagnosis],
                "tried": self.tried.as_json() if self.tried else None, "reference_from_cache": self.reference_from_cache}


def _candidate(image, encoding: str) -> LoadedImage:
    if isinstance(image, LoadedImage):
        return image if encoding == "auto" else image.decoded_as(encoding)
    if isinstance(image, (str, Path)):
        return read_image(image, encoding=encoding)
    return from_array(image, encoding=encoding)  # auto: integer codes sRGB, floats linear (imageio.auto_encoding)


def compare_image(scene, image, *, reference: str = "raster", thresholds: dict | None = None,
                  diagnose: bool = False, encoding: str = "auto", sets=(), profile: str | None = None,
                  snap_bits: int = SNAP_BITS, scene_file=None) -> Comparison:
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
        The backend that renders the reference: one of :data:`~.thresholds.REFERENCES`.
    thresholds : dict, optional
        metric → bound (default :data:`~.thresholds.DEFAULT_THRESHOLDS`).
    diagnose : bool
        Also search the conventions table (:func:`~.search.search`).
    sets : sequence of str
        The ``PATH=VALUE`` changes already applied to ``scene`` (``phongref compare --set``): recorded
        in :attr:`Comparison.conventions` and the commands, not applied again.
    profile : str, optional
        The renderer profile already applied to ``scene`` (``--profile NAME``), recorded alike.
    snap_bits : int
        The sub-pixel snapping tolerated at edges (default :data:`~.thresholds.SNAP_BITS`; 0: none).
    scene_file : path, optional
        The file ``scene`` was loaded from, when a Scene is given (for the commands).

    Raises
    ------
    SceneError
        A bad scene, image, reference or threshold; an image whose size is not the scene's.
    """
    from ..cache import lookup
    from ..loader import load_scene
    name = None
    if not isinstance(scene, Scene):
        name, scene = str(scene), load_scene(scene)
        scene_file = scene_file or name
    if reference not in REFERENCES:
        raise SceneError("reference", reference, "expected one of " + ", ".join(repr(r) for r in REFERENCES))
    thresholds = check_thresholds(thresholds)
    snap_bits = check_number("snap_bits", snap_bits, lo=0, hi=MAX_SNAP_BITS, integer=True)  # as render.snap_bits
    cand = _candidate(image, encoding)
    cam = scene.camera
    h, w = cand.pixels.shape[:2]
    if (w, h) != (cam.width, cam.height):
        raise SceneError("image", f"{cand.source}: {w}×{h}",
                         f"the scene renders {cam.width}×{cam.height} (camera.width × camera.height)")
    try:
        ref, hit = lookup(scene, backend=reference)
    except SceneError as err:  # a reference refusing a value the profile set (not the user's --set): say so
        key = err.field.partition(".")[2] if err.field.startswith("render.") else None
        given = {s.partition("=")[0].strip() for s in sets}
        put = PROFILES[profile].render if profile in PROFILES else {}
        if key not in put or put[key] != err.value or err.field in given:
            raise
        raise SceneError(err.field, err.value, f"{err.reason} (--profile {profile} sets it: a profile's "
                         "conventions are drawn by phongref's rasterizer, --reference raster)") from None
    bits = BACKENDS[reference].framebuffer_bits
    made: dict = {}

    def tolerance() -> EdgeTolerance:  # the edges, only where a pixel is not close (they take a rasterization)
        if "edges" not in made:
            made["edges"] = edge_tolerance(scene, bits=snap_bits)
        return made["edges"]

    m = measure(cand, ref, scene.render.background, maps=True, reference_bits=bits, tolerance=tolerance)
    failures = tuple(judge(m, thresholds))
    set_tokens = (("--profile", profile) if profile else ()) + tuple(t for s in sets for t in ("--set", s))
    conventions = set_tokens + (encoding_flag(encoding) if encoding != "auto" else ())
    command = ()
    if scene_file is not None and isinstance(image, (str, Path)):
        command = compare_command(str(scene_file), str(image), reference=reference, encoding=encoding,
                                  thresholds=thresholds, snap_bits=snap_bits, flags=set_tokens)
    maps = {"candidate": cand.pixels, "reference": ref, "error": m["error_map"], "ssim": m["ssim_map"],
            "close": m["close_map"]}
    c = Comparison(scene=name or str(scene_file or scene.name), image=cand.source, reference=reference,
                   encoding=cand.encoding, bits=cand.bits,
                   metrics={k: v for k, v in m.items() if not k.endswith("_map")}, thresholds=thresholds,
                   failures=failures, maps=maps, candidate=cand, conventions=conventions, command=command,
                   tolerance=made.get("edges"), snap_bits=snap_bits, reference_from_cache=hit)
    return c.with_diagnosis(scene) if diagnose else c
