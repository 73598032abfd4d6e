"""The search for the conventions that explain a difference (:func:`search`, :func:`diagnose_image`).

Contract
--------
Every row of :data:`~.conventions.CONVENTIONS` that applies to the scene is tried alone (each of its
variants; the best variant stands for the id); then **every pair** of applicable ids that touch no
setting in common (each with its best variant: the search does not skip a pair whose halves each
make things worse) — where single ids explain the difference already, every pair that holds one of
them (:attr:`~.results.Tried.explaining`); a row that cannot show alone but after another id's
change (:attr:`~.conventions.Convention.shows_with`: the ambient's attenuation after an
attenuation) is tried after each such id; then triples grown from the :data:`TRIPLE_POOL` best pairs, each with every single id
independent of both. A try corrects the candidate (image rows) and/or renders the reference under the
candidate's convention with ``render`` (default phongref's rasterizer, which the suite checks against
every reference); it is measured on the pixels the verdict judges (:func:`.measuring.judged`), near
edges with the values a GPU may give them (:func:`.measuring.edge_tolerance`).

An entry is listed when its correction removes at least :data:`MIN_EXPLAINED` of the squared
difference, a pair only when it also halves what each of its members leaves, a triple only when it
halves what its pair and each of its members leave. Best first: entries that explain (the corrected
comparison meets the thresholds) before those that do not, then by the squared difference that
remains — except that an entry whose causes hold those of another explaining entry comes after it
(parsimony: a flipped image is ``flipped_vertically``, not ``flipped_vertically + smooth_for_flat``
because that pair leaves a hair less of the rounding). :class:`~.results.Tried` records what was tried.

Cost: with N applicable ids, at most N(N − 1)/2 pairs (fewer: ids touching the same setting are not
paired), and TRIPLE_POOL·(N − 2) triples; a try that corrects only the image
renders nothing, any other one image at the candidate's size (cached by its scene change).

Before the single ids, each named profile (:data:`phongref.profiles.PROFILES`: an established
renderer's measured conventions, all at once) that changes the scene is tried: an entry when the
image passes under it (``Diagnosis.profile``; its ``detail`` lists the options the profile changes,
its ``reproduce`` is ``--profile NAME``); where one does not, it is tried on each variant of the rows
that change only the shading (:data:`SHADING_ONLY`: OpenGL's fixed function draws a Phong scene
Gouraud), an entry ``("profile NAME", ID)`` where the image passes. Where no single id explains the difference alone, such
entries come first (fewest changes first), then the individual conventions as below, so that the ids
that matter for this scene are named too; where one id explains alone, that id is named first and
the profiles follow the explaining entries (one convention is not blamed on a whole renderer).
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..backends import BACKENDS
from ..errors import SceneError, SceneWarning
from ..imageio import LoadedImage
from ..metrics import METRICS, without_flip
from ..modes import SHADINGS
from ..profiles import PROFILES, apply_profile, profile_changes
from ..scene import Scene
from ..verdict import judge
from .conventions import CONVENTIONS, Variant, facts
from .measuring import EdgeTolerance, edge_tolerance, judged, measure, shown, squared_error
from .results import Diagnosis, Tried
from .thresholds import check_thresholds

__all__ = ["search", "diagnose_image", "MIN_EXPLAINED", "TRIPLE_POOL"]

#: The rows a profile is combined with where it does not explain an image alone: those that change
#: only the shading (a renderer drawing another mode than the scene asks).
SHADING_ONLY = frozenset({"shading"})

#: An entry is listed when its correction removes at least this fraction of the squared difference.
MIN_EXPLAINED = 0.25
#: Triples: this many best pairs, each with every single cause independent of both.
TRIPLE_POOL = 3


@dataclass(frozen=True)
class _Fix:
    """One or more rows' variants applied together."""

    causes: tuple[str, ...]
    variants: tuple[Variant, ...]
    touches: frozenset

    @property
    def detail(self) -> str:
        return "; ".join(v.detail for v in self.variants if v.detail)

    @property
    def reproduce(self) -> tuple[str, ...]:
        return tuple(t for v in self.variants for t in v.reproduce)

    @property
    def scene_key(self) -> tuple:
        return tuple((c, v.detail) for c, v in zip(self.causes, self.variants) if v.scene is not None)

    def __add__(self, other: "_Fix") -> "_Fix":
        return _Fix(self.causes + other.causes, self.variants + other.variants, self.touches | other.touches)

    def candidate(self, c: LoadedImage) -> LoadedImage:
        for v in self.variants:
            if v.candidate is not None:
                c = v.candidate(c)
        return c

    def scene(self, s: Scene) -> Scene:
        for v in self.variants:
            if v.scene is not None:
                s = v.scene(s)
        return s


@dataclass
class _Try:
    fix: _Fix
    candidate: LoadedImage
    reference: np.ndarray
    mse: float
    explained: float


def _public(m: dict) -> dict:
    return {k: m[k] for k in METRICS if k in m}


def search(scene: Scene, candidate: LoadedImage, reference: np.ndarray, *, thresholds: dict | None = None,
           render: Callable[[Scene], np.ndarray] | None = None, reference_bits: int | None = None,
           tolerance: EdgeTolerance | None = None, failures=None,
           image_only: bool = False) -> tuple[tuple[Diagnosis, ...], Tried]:
    """Try the known conventions (module docstring) and rank the tries by what they explain.

    Parameters
    ----------
    scene : Scene
        What the candidate should have rendered.
    candidate : LoadedImage
    reference : ndarray, [H, W, 3]
        The scene's reference (linear).
    thresholds : dict, optional
        Judge of ``explains`` (default :data:`~.thresholds.DEFAULT_THRESHOLDS`).
    render : callable, optional
        Scene → linear image, for the model's alternative conventions (default: phongref's rasterizer).
    reference_bits : int, optional
        The reference's own linear quantization (:func:`~.measuring.measure`).
    tolerance : EdgeTolerance, optional
        What a GPU's snapping may change (default: :func:`~.measuring.edge_tolerance` of ``scene``).
    failures : sequence of str, optional
        The candidate's failed conditions, when the caller has judged it already (else measured here).
    image_only : bool
        Try only the conventions of the image itself (row and channel order, encoding: variants that
        correct the candidate and render nothing), no profile, no edge allowance unless ``tolerance``
        is given: what an install without a renderer can diagnose (the light install).

    Returns
    -------
    (tuple of Diagnosis, Tried)
        The entries, best first, and what was tried.
    """
    t0 = time.perf_counter()
    thresholds = check_thresholds(thresholds)
    if render is None and not image_only:
        from ..backends import render as render_scene

        render = render_scene
    if tolerance is None and not image_only:
        tolerance = edge_tolerance(scene)
    bg = scene.render.background
    if failures is None:
        failures = judge(measure(candidate, reference, bg, reference_bits=reference_bits, tolerance=tolerance), thresholds)
    error = squared_error(judged(failures, shown(candidate, candidate.pixels, bg), shown(candidate, reference, bg)),
                          tolerance)
    base = error(candidate.pixels, reference)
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
        cand = fix.candidate(candidate)
        ref = reference
        if fix.scene_key:
            alt, plain = model(fix.scene_key, lambda: fix.scene(scene)), model((), lambda: scene)
            if cand is candidate and np.array_equal(alt, plain):
                return None  # the other convention renders this scene the same: it cannot be a cause here
            # the reference with the convention's own change (alternatives are rendered by ``render``, the
            # reference may be another backend: adding the difference keeps that backend's rounding out)
            ref = reference + (alt - plain)
        mse = error(cand.pixels, ref)
        return _Try(fix, cand, ref, mse, (1.0 - mse / base) if base > 0 else 0.0)

    f = facts(scene, candidate, render)
    offered = {row.id: row.tries(f) for row in CONVENTIONS}  # once per row (a row may estimate, rendering)

    # ---- the profiles: an established renderer's conventions at once ----
    profiled, profiles_tried = {}, []

    def profile_entry(name: str, key, make, changes, shading=None) -> bool | None:
        """Whether the image passes under profile ``name`` (``make``: its scene; ``shading``: the
        shading row and variant it is combined with, or None), None where the profile cannot state
        the scene (the rasterizer refuses it); an entry is kept where it passes."""
        try:
            alt = model(key, make)
        except SceneError:
            return None
        ref = reference + (alt - model((), lambda: scene))
        with without_flip("flip" not in thresholds):  # judged first; FLIP only for a profile that passes
            m = measure(candidate, ref, bg, reference_bits=reference_bits, tolerance=tolerance)
        if judge(m, thresholds):
            return False  # only a profile under which the image passes is named
        m = measure(candidate, ref, bg, reference_bits=reference_bits, tolerance=tolerance)
        mse = error(candidate.pixels, ref)
        detail = "; ".join(f"{path} = {json.dumps(new)}" for path, _, new in changes)  # as a scene file spells it
        causes, reproduce = (f"profile {name}",), ("--profile", name)
        if shading is not None:
            row, v = shading
            causes, reproduce = causes + (row.id,), reproduce + v.reproduce
            detail = f"{detail}; {row.states}" + (f" ({v.detail})" if v.detail else "")
        key = (name, causes[1:])  # a (profile, row) pair is named once: by its best variant
        if key not in profiled or mse < profiled[key][1]:
            profiled[key] = (len(changes) + (shading is not None), mse, Diagnosis(
                causes, _public(m), True, (1.0 - mse / base) if base > 0 else 1.0, detail, reproduce, profile=name))
        return True

    for name in PROFILES if failures and not image_only else ():  # nothing to explain: no renderer to name
        with warnings.catch_warnings():  # the tried scenes are phongref's constructions (see model)
            warnings.simplefilter("ignore", SceneWarning)
            changes = profile_changes(scene, name)
            if not changes:
                continue
            alone = profile_entry(name, ("profile", name), lambda: apply_profile(scene, name), changes)
            if alone is None:
                continue
            profiles_tried.append(name)
            if alone:
                continue
            # a renderer drawing another shading mode than the scene asks (OpenGL's fixed function has no
            # per-pixel shading: its image of a Phong scene is Gouraud): the profile on each variant of a row
            # that changes the mode to one the renderer draws (its backend honours it)
            modes = BACKENDS[name].honoured("render.shading") if name in BACKENDS else SHADINGS
            for row in (r for r in CONVENTIONS if r.touches == SHADING_ONLY):
                for v in offered[row.id]:
                    if v.scene is None or v.candidate is not None or not v.reproduce:
                        continue
                    shaded = v.scene(scene)
                    if shaded.render.shading == scene.render.shading or shaded.render.shading not in modes:
                        continue
                    profile_entry(name, ("profile", name, row.id, v.detail), lambda: apply_profile(shaded, name),
                                  profile_changes(shaded, name), (row, v))
    # ---- single ids: every variant; the best stands for the id ----
    variants: dict = {}
    inapplicable, not_tried = [], []
    usable = {k: tuple(v for v in vs if v.scene is None) if image_only else vs for k, vs in offered.items()}
    for row in CONVENTIONS:
        tries = [t for t in (attempt(_Fix((row.id,), (v,), row.touches)) for v in usable[row.id]) if t is not None]
        if tries:
            variants[row.id] = sorted(tries, key=lambda t: t.mse)
        elif offered[row.id] and not usable[row.id]:
            not_tried.append(row.id)  # it would render: nothing here to render with
        else:
            inapplicable.append(row.id)
    best = {cause: ts[0] for cause, ts in variants.items()}
    singles = sorted(best.values(), key=lambda t: t.mse)
    tries = [t for t in singles if t.explained >= MIN_EXPLAINED]
    measured: dict = {}

    def entry(t: _Try) -> Diagnosis:
        if id(t) not in measured:
            m = measure(t.candidate, t.reference, bg, reference_bits=reference_bits, tolerance=tolerance)
            measured[id(t)] = (t, Diagnosis(t.fix.causes, _public(m), not judge(m, thresholds), t.explained,
                                            t.fix.detail, t.fix.reproduce))
        return measured[id(t)][1]

    # ---- every pair of independent ids, each with the variant that did best alone; where single ids
    # explain already, only the pairs that hold one of them (a pair can still explain better) ----
    ids = [t.fix.causes[0] for t in singles]
    explaining = {t.fix.causes[0] for t in tries if entry(t).explains}
    tried_pairs, dependent, n_pairs = [], 0, 0
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            if best[a].fix.touches & best[b].fix.touches:
                dependent += 1
                continue
            if explaining and not {a, b} & explaining:
                continue
            n_pairs += 1
            t = attempt(best[a].fix + best[b].fix)
            if t is None:
                continue
            tried_pairs.append(t)
            if t.explained >= MIN_EXPLAINED and t.mse < 0.5 * min(best[a].mse, best[b].mse):
                tries.append(t)
    # ---- rows that show only after another's change (shows_with): tried after each such id ----
    partnered = 0
    for row in CONVENTIONS:
        if row.id in best or not row.shows_with:
            continue
        for v in usable[row.id]:
            for partner in (p for p in row.shows_with if p in best):
                partnered += 1
                t = attempt(best[partner].fix + _Fix((row.id,), (v,), row.touches))
                if t is None:
                    continue
                tried_pairs.append(t)
                if t.explained >= MIN_EXPLAINED and t.mse < 0.5 * best[partner].mse:
                    tries.append(t)
    # ---- triples, grown from the best pairs ----
    seen, triples = set(), []
    for p in sorted(tried_pairs, key=lambda t: t.mse)[:TRIPLE_POOL]:
        for c in singles:
            causes = frozenset(p.fix.causes + c.fix.causes)
            if p.fix.touches & c.fix.touches or len(causes) < 3 or causes in seen:
                continue
            seen.add(causes)
            triples.append(p.fix.causes + c.fix.causes)
            t = attempt(p.fix + c.fix)
            bar = min([p.mse] + [best[x].mse for x in causes if x in best])  # its pair, and each of its causes alone
            if t is not None and t.explained >= MIN_EXPLAINED and t.mse < 0.5 * bar:
                tries.append(t)
    # explaining entries first; among them, one whose causes hold another explaining entry's comes after
    # it (the smaller set explains already: its extra cause is not shown to be there), then by what is left
    ranked = [(t.mse, entry(t)) for t in tries]
    alone = [frozenset(d.causes) for _, d in ranked if d.explains]
    entries = [d for _, d in sorted(ranked, key=lambda e: (not e[1].explains,
                                                          any(a < frozenset(e[1].causes) for a in alone), e[0]))]
    # a profile with a shading row is not named where that row explains alone (a renderer is not blamed
    # for one convention); fewest changes first, then what is left
    profiled = [d for n, mse, d in sorted(profiled.values(), key=lambda p: (p[0], p[1]))
                if not (len(d.causes) > 1 and d.causes[1] in explaining)]
    if any(e.explains and len(e.causes) == 1 for e in entries):  # one convention explains: no renderer is blamed first
        at = sum(e.explains for e in entries)
        entries = entries[:at] + profiled + entries[at:]
    else:  # several conventions at once: a renderer's image, its name first, then its conventions one by one
        entries = profiled + entries
    tried = Tried(tuple(ids), tuple(inapplicable), n_pairs, dependent, tuple(triples), time.perf_counter() - t0,
                  tuple(sorted(explaining)), partnered, tuple(profiles_tried), tuple(not_tried))
    return tuple(entries), tried


def diagnose_image(scene: Scene, candidate: LoadedImage, reference: np.ndarray, **kw) -> tuple[Diagnosis, ...]:
    """The entries of :func:`search` (same parameters), best first."""
    return search(scene, candidate, reference, **kw)[0]
