"""The conventions table: every convention the diagnosis knows, one row each, defined once.

Contract
--------
:data:`CONVENTIONS` holds one :class:`Convention` per diagnosis id (``a_vs_b`` / ``a_for_b``:
the candidate did *a* where the scene asked for *b*): what it means, the scene option and value
(or the image correction) that states it, which of the comparison's settings it touches (two
conventions touching none in common are independent: the search pairs them), how the diagnosis
tries it on a scene (:attr:`Convention.tries` → :class:`Variant` s, each a change of the candidate
and/or of the reference's scene with the ``phongref compare`` argv tokens that reproduce it), and how
to make the mistake on purpose (:attr:`Convention.asks`, :attr:`Convention.made`,
:attr:`Convention.makes`, :attr:`Convention.stores`: what :mod:`phongref.mistakes` renders for the
tests, the docs' pictures and table).

Everything else reads the rows: :data:`DIAGNOSES` (id → meaning), :data:`UNREPRODUCIBLE`, the search
(:mod:`.search`), the mistakes made on purpose, the CLI's help, the tests' vocabulary and the docs
table (``scripts/diagnosis_pictures.py``). Adding a convention is one row here, plus its
implementation in the model (a scene option) where it is one.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..imageio import LoadedImage
from ..modes import MODES
from ..normals import WEIGHTINGS
from ..scene import PROVOKING, Scene
from ..verdict import set_flags

__all__ = ["Convention", "Variant", "Facts", "CONVENTIONS", "BY_ID", "DIAGNOSES", "UNREPRODUCIBLE", "facts",
           "untagged_png", "estimate_attenuation", "COMMON_ATTENUATIONS"]


# ---- the parts of a row ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Variant:
    """One way the diagnosis tries a convention: ``candidate`` (the image read another way) and/or
    ``scene`` (the reference rendered under the candidate's convention); ``reproduce``: the
    ``phongref compare`` argv tokens (``"--set", "render.specular=blinn"``) that state it (empty: no
    option or encoding can); ``detail`` names the variant where a convention has several."""

    detail: str = ""
    candidate: Callable[[LoadedImage], LoadedImage] | None = None
    scene: Callable[[Scene], Scene] | None = None
    reproduce: tuple[str, ...] = ()


@dataclass(frozen=True)
class Facts:
    """What a scene needs, computed once for every row's ``tries``."""

    scene: Scene
    candidate: LoadedImage | None
    normals: bool
    specular: bool
    positions: bool
    #: The search's renderer (scene → linear image), for rows that estimate a parameter (attenuation).
    render: Callable[[Scene], np.ndarray] | None = None

    @property
    def r(self):
        return self.scene.render


def facts(scene: Scene, candidate: LoadedImage | None = None, render=None) -> Facts:
    """The :class:`Facts` of ``scene`` (and the candidate, for the rows that read its encoding or
    estimate from it; ``render`` for those that estimate)."""
    from ..geometry import requirements

    needs = requirements(scene)
    return Facts(scene, candidate, bool(needs.normals), any(s for _, s in needs.lights), bool(needs.positions), render)


@dataclass(frozen=True)
class Convention:
    """One row of the conventions table.

    Attributes
    ----------
    id, meaning : str
        The diagnosis id and what the candidate did.
    states : str
        The scene option and value, or the image correction, that states the convention.
    touches : frozenset of str
        The settings it changes; conventions that share none are independent (tried in pairs).
    tries : callable
        :class:`Facts` → tuple of :class:`Variant` (empty: it cannot show in this scene).
    asks : dict
        The scene asked for when the mistake is made on purpose (:func:`phongref.mistakes.demo_scene`
        keywords).
    made : str
        The detail of the variant that makes it on purpose (where it is not there, or "": the first).
    makes : callable, optional
        Where it is not the variant's own change: the scene the mistaken renderer draws, ``scene →
        scene``, or None where the scene gives the mistake nothing to change.
    stores : callable, optional
        How the mistaken renderer stored the image, (path, linear image) → path (None: a tagged sRGB
        PNG); a row that stores drew the scene itself.
    reproducible : bool
        Whether a scene option or encoding states it (row and channel order, inverted normals: no).
    shows_with : tuple of str
        Ids whose change it needs to show at all (the ambient's attenuation needs an attenuation):
        where it cannot show alone, the search still tries it after each of them, as a pair.
    """

    id: str
    meaning: str
    states: str
    touches: frozenset
    tries: Callable[[Facts], tuple]
    asks: dict = field(default_factory=dict)
    made: str = ""
    makes: Callable[[Scene], Scene] | None = None
    stores: Callable[[Path, np.ndarray], Path] | None = None
    reproducible: bool = True
    shows_with: tuple[str, ...] = ()

    @property
    def correct_where(self) -> str:
        """Where a mistake no scene option reproduces is corrected: where the image is written (the
        mistake is in how it is stored: :attr:`stores`), else in the renderer or the mesh."""
        return "where your renderer writes the image" if self.stores is not None else "in the renderer or the mesh"

    def mistake(self, scene: Scene) -> Scene | None:
        """The scene a renderer making this mistake draws when asked for ``scene``: ``scene`` itself
        where the mistake is in how it stores the image (:attr:`stores`), the row's :attr:`makes`, else
        its variant :attr:`made` (the first where that one does not apply); None where the scene gives
        the mistake nothing to change (no variant: Blinn asked for, so no ``blinn_vs_phong``)."""
        if self.stores is not None:
            return scene
        if self.makes is not None:
            return self.makes(scene)
        variants = self.tries(facts(scene))
        v = next((v for v in variants if v.detail == self.made), None) or (variants[0] if variants else None)
        return None if v is None or v.scene is None else v.scene(scene)


# ---- building blocks of the rows --------------------------------------------------------------

def _render(detail: str = "", **changes) -> Variant:
    """The reference rendered with other render options."""
    return Variant(detail, scene=lambda s: s.with_render(**changes), reproduce=set_flags({f"render.{k}": v for k, v in changes.items()}))


def _decode(encoding: str) -> Variant:
    return Variant(f"decoded as {encoding}", candidate=lambda c: c.decoded_as(encoding),
                   reproduce=("--encoding", encoding))


def _image(fn) -> Variant:
    return Variant(candidate=lambda c: c.transformed(fn))


def _when(test: Callable[[Facts], bool], *variants: Variant) -> Callable[[Facts], tuple]:
    return lambda f: variants if test(f) else ()


def _lit(f: Facts) -> bool:
    return f.normals and f.specular


def _with_objects(scene: Scene, fn) -> Scene:
    return replace(scene, objects=tuple(fn(i, o) for i, o in enumerate(scene.objects)))


def _inverted(scene: Scene, which: frozenset | None = None, *, carried: bool = False) -> Scene:
    """``scene`` with the winding of objects ``which`` (None: every object) reversed, so the normals
    computed from it (flat shading's too) point inwards, drawn without culling so the same triangles
    show; with ``carried`` the normals the mesh carries (a file's, a generator's exact ones) negated
    too. The mesh is kept as it is otherwise (materials, polygons; no repair)."""
    from ..geometry import object_mesh

    def flip(i, o):
        if which is not None and i not in which:
            return o
        m = object_mesh(o, scene.base_dir, f"objects[{i}]")
        negated = {"name": "inverted", "normals": None if m.normals is None else -m.normals,
                   "analytic": None if m.analytic is None else -m.analytic} if carried else {}
        return replace(o, mesh=replace(m, faces=m.faces[:, [0, 2, 1]], **negated), orient="keep")

    return _with_objects(scene, flip).with_render(cull="none")


def _inverted_normals(scene: Scene) -> Scene:
    """The mistake made on purpose (the seed's cross product): every object's winding reversed and
    the normals it carries negated."""
    return _inverted(scene, carried=True)


def _tries_inverted(f: Facts) -> tuple:
    if not f.normals:
        return ()
    which = frozenset(i for i, o in enumerate(f.scene.objects)
                      if f.r.shading == "flat" or o.normals in ("face", *WEIGHTINGS))
    return (Variant(scene=lambda s: _inverted(s, which)),) if which else ()


def _tries_falloff(f: Facts) -> tuple:
    lights = _unattenuated(f)
    if not (f.normals and lights):
        return ()

    def change(s):
        return replace(s, lights=tuple(replace(L, falloff="inverse_square") if i in lights else L
                                       for i, L in enumerate(s.lights)))

    return (Variant(scene=change, reproduce=set_flags({f"lights.{i}.falloff": "inverse_square" for i in lights})),)


def _tries_weighting(f: Facts) -> tuple:
    if not (f.normals and MODES[f.r.shading].vertex_normals):
        return ()
    out = []
    for w in WEIGHTINGS:
        objs = frozenset(i for i, o in enumerate(f.scene.objects) if o.normals not in ("face", w))
        if objs:
            out.append(Variant(w, scene=lambda s, w=w, objs=objs: _with_objects(
                s, lambda i, o: replace(o, normals=w) if i in objs else o),
                reproduce=set_flags({f"objects.{i}.normals": w for i in sorted(objs)})))
    return tuple(out)


# ---- attenuation: the common ones, and an estimate ----------------------------------------------

#: Attenuation coefficients (kc, kl, kq) renderers commonly use: 1/d, OpenGL tutorials' tables for a
#: range of 50, 20 and 7 units, and 1/(1 + d²).
COMMON_ATTENUATIONS = ((0.0, 1.0, 0.0), (1.0, 0.09, 0.032), (1.0, 0.22, 0.2), (1.0, 0.7, 1.8), (1.0, 0.0, 1.0))


def _unattenuated(f: Facts) -> list[int]:
    return [i for i, L in enumerate(f.scene.lights) if L.kind == "point" and L.attenuation_factors is None]


def _attenuated(lights, k) -> Callable[[Scene], Scene]:
    return lambda s: replace(s, lights=tuple(replace(L, attenuation=tuple(k)) if i in lights else L
                                             for i, L in enumerate(s.lights)))


def _attenuation_variant(lights, k, detail) -> Variant:
    value = "[" + ", ".join(f"{c:.6g}" for c in k) + "]"  # an estimate, to 6 digits: what a user types
    return Variant(detail, scene=_attenuated(lights, k),
                   reproduce=tuple(t for i in lights for t in ("--set", f"lights.{i}.attenuation={value}")))


def _attenuation_data(scene: Scene, candidate: LoadedImage, render):
    """(X [K, 3] = (1, d, d²), 1/s [K], weights [K]) over the pixels that show the one point light
    (:func:`estimate_attenuation`); None where there is no such light or too few pixels."""
    lights = [i for i, L in enumerate(scene.lights) if L.kind == "point" and L.attenuation_factors is None]
    if len(lights) != 1 or len(scene.lights) != 1:
        return None
    raw = scene.with_render(clamp=False)
    dark = replace(raw, lights=tuple(replace(L, diffuse=(0.0,) * 3, specular=(0.0,) * 3) for L in raw.lights))
    A, plain, by_d = render(dark), render(raw), render(_attenuated(lights, (0.0, 1.0, 0.0))(raw))
    R, Rd = plain - A, by_d - A
    c = candidate.pixels.astype(np.float64)
    ok = (R > 0.05) & (Rd > 1e-6) & (c > 2.0 / 255) & (c < 253.0 / 255) & (A < 0.9)
    if ok.sum() < 20:
        return None
    d = (R / np.where(ok, Rd, 1.0))[ok]
    inv = (R / np.maximum(c - A, 1e-6))[ok]
    return np.stack([np.ones_like(d), d, d * d], 1), inv, R[ok]  # brighter terms are measured more finely


def _residual(data, k) -> float:
    X, inv, w = data
    return float(np.sum(((X @ np.asarray(k, dtype=np.float64) - inv) * w) ** 2))


def estimate_attenuation(scene: Scene, candidate: LoadedImage, render, data=None) -> tuple[float, float, float] | None:
    """(kc, kl, kq) ≥ 0 that best explain ``candidate`` as ``scene`` with its one point light attenuated
    (None where the scene has not exactly one such light, or too few pixels show it).

    Three renders, unclamped: the ambient alone (A: the light's diffuse and specular off), the scene
    (A + R) and the scene attenuated by 1/d (A + R/d), give per pixel the light's own term R and its
    distance d; the candidate's term over R is the factor s = 1/(kc + kl·d + kq·d²), so 1/s is fitted
    by least squares, linear in (kc, kl, kq), over the pixels where R is bright and the candidate is
    not clipped (every subset of the coefficients tried, the best with none negative kept), to three
    significant digits. Over the narrow range of distances one object spans the three are nearly
    interchangeable: the estimate reproduces the image, not necessarily the renderer's own numbers.
    """
    data = data or _attenuation_data(scene, candidate, render)
    if data is None:
        return None
    X, inv, w = data
    best = None
    for cols in ((0,), (1,), (2,), (0, 1), (0, 2), (1, 2), (0, 1, 2)):
        k, *_ = np.linalg.lstsq(X[:, cols] * w[:, None], inv * w, rcond=None)
        if (k < 0).any():
            continue
        full = np.zeros(3)
        full[list(cols)] = k
        res = _residual(data, full)
        if best is None or res < best[0]:
            best = (res, full)
    if best is None or not best[1].any():
        return None
    return tuple(float(f"{x:.3g}") for x in best[1])


def _tries_attenuation(f: Facts) -> tuple:
    lights = _unattenuated(f)
    if not (f.normals and lights):
        return ()
    out = [_attenuation_variant(lights, k, "kc, kl, kq = " + ", ".join(f"{c:g}" for c in k)) for k in COMMON_ATTENUATIONS]
    data = _attenuation_data(f.scene, f.candidate, f.render) if f.candidate is not None and f.render else None
    k = estimate_attenuation(f.scene, f.candidate, f.render, data) if data is not None else None
    # the estimate only where no common one fits the data about as well (within twice its residual)
    if k is not None and min(_residual(data, c) for c in COMMON_ATTENUATIONS) > 2.0 * _residual(data, k):
        out.append(_attenuation_variant(lights, k, "estimated kc, kl, kq = " + ", ".join(f"{c:g}" for c in k)))
    return tuple(out)


def _tries_attenuated_ambient(f: Facts) -> tuple:
    # every point light not attenuating its ambient: without an attenuation it shows only after one (shows_with)
    lights = [i for i, L in enumerate(f.scene.lights) if L.kind == "point" and not L.attenuate_ambient]
    if not (lights and f.normals):
        return ()

    def change(s):
        return replace(s, lights=tuple(replace(L, attenuate_ambient=True) if i in lights else L
                                       for i, L in enumerate(s.lights)))

    return (Variant(scene=change, reproduce=set_flags({f"lights.{i}.attenuate_ambient": True for i in lights})),)


def _tries_flat_vertex_normal(f: Facts) -> tuple:
    if not (f.normals and f.r.shading == "flat" and f.r.flat_normal == "face"):
        return ()
    if f.r.flat_at in PROVOKING:
        return (_render(flat_normal="vertex"),)
    if f.r.flat_at == "centroid":  # GL_FLAT: the last vertex, lit with its own normal
        return (_render("last", flat_at="last", flat_normal="vertex"), _render("first", flat_at="first", flat_normal="vertex"))
    return ()


def _tries_flat_per_fragment(f: Facts) -> tuple:
    if not (f.r.shading == "flat" and f.r.flat_at != "fragment" and f.positions):
        return ()
    if f.r.flat_normal == "vertex":  # per fragment is with the face normal (a vertex's needs a provoking vertex)
        return (_render(flat_at="fragment", flat_normal="face"),)
    return (_render(flat_at="fragment"),)


def _makes_attenuation(scene: Scene) -> Scene | None:
    """The mistake made on purpose: every point light attenuated as no common table does (the
    diagnosis must estimate it); None where the row has nothing to try (no unattenuated point light)."""
    if not _tries_attenuation(facts(scene)):
        return None
    return _attenuated([i for i, L in enumerate(scene.lights) if L.kind == "point"], (0.5, 0.3, 0.1))(scene)


def untagged_png(path, stored: np.ndarray) -> Path:
    """What most renderers write: 8-bit values with no colour tag (its folder made where missing)."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.round(np.clip(stored, 0, 1) * 255).astype(np.uint8)).save(path)
    return path


def _store(fn):
    """A tagged sRGB PNG of the image rearranged by ``fn``."""
    def store(path, img):
        from ..imageio import save_png

        return save_png(fn(img), path)

    return store


def _untagged_gamma(path, img):
    from ..imageio import encode

    return untagged_png(path, encode(img, "gamma 2.2"))


#: An open cylinder seen from above, back faces drawn: its inside shows through the top.
OPEN = {"mesh": {"generator": "cylinder", "radius": 0.7, "height": 1.2, "cols": 16}, "normals": "analytic",
        "cull": "none", "camera": {"eye": (0.0, 2.2, 2.4)}}
#: The demo's view under a parallel projection.
ORTHOGRAPHIC = {"camera": {"projection": "orthographic", "ortho_height": 2.4}}


def _row(id, meaning, states, touches, tries, **kw) -> Convention:
    return Convention(id, meaning, states, frozenset(touches), tries, **kw)


# ---- the table ------------------------------------------------------------------------------------

CONVENTIONS: tuple[Convention, ...] = (
    # ---- the image: how the file was written ----
    _row("srgb_vs_linear", "values encoded with the other curve (sRGB where linear was meant, or the reverse)",
         "--encoding linear | srgb", {"encoding"},
         lambda f: tuple(_decode(o) for o in ("linear", "srgb") if f.candidate is None or f.candidate.encoding != o),
         stores=untagged_png),
    _row("gamma_2_2", "a pure 2.2 power instead of the sRGB curve", '--encoding "gamma 2.2"', {"encoding"},
         lambda f: (_decode("gamma 2.2"),) if f.candidate is None or f.candidate.encoding != "gamma 2.2" else (),
         stores=_untagged_gamma),
    _row("flipped_vertically", "rows in the other order (row 0 at the bottom, as glReadPixels returns them)",
         "the image's rows reversed (no option)", {"rows"}, lambda f: (_image(lambda a: a[::-1]),),
         stores=_store(lambda a: a[::-1]), reproducible=False),
    _row("bgr_order", "blue and red swapped", "the image's channels reversed (no option)", {"channels"},
         lambda f: (_image(lambda a: a[..., ::-1]),), stores=_store(lambda a: a[..., ::-1]), reproducible=False),
    # ---- the model: render options ----
    _row("half_pixel_offset", "sampling at pixel corners, not centres", "render.pixel_offset = 0.0", {"pixel_offset"},
         _when(lambda f: f.r.pixel_offset == 0.5, _render(pixel_offset=0.0))),
    _row("blinn_vs_phong", "Blinn's n·h where the scene asks for Phong's v·r", 'render.specular = "blinn"', {"specular"},
         _when(lambda f: _lit(f) and f.r.specular == "phong", _render(specular="blinn"))),
    _row("phong_vs_blinn", "Phong's v·r where the scene asks for Blinn's n·h", 'render.specular = "phong"', {"specular"},
         _when(lambda f: _lit(f) and f.r.specular == "blinn", _render(specular="phong")), asks={"specular": "blinn"}),
    _row("missing_highlight_guard", "specular not zeroed where n·l ≤ 0", "render.highlight_guard = false", {"guard"},
         _when(lambda f: _lit(f) and f.r.highlight_guard, _render(highlight_guard=False)),
         asks={"light": (0.0, 3.0, -2.0)}),
    _row("not_renormalized", "the interpolated normal used without renormalizing it", "render.renormalize = false",
         {"shading"}, _when(lambda f: f.r.shading == "phong" and f.normals and f.r.renormalize,
                            _render(renormalize=False))),
    _row("gouraud_for_phong", "colours interpolated (Gouraud) where the scene asks for per-pixel (Phong) shading",
         'render.shading = "gouraud"', {"shading"}, _when(lambda f: f.r.shading == "phong", _render(shading="gouraud"))),
    _row("phong_for_gouraud", "per-pixel (Phong) shading where the scene asks for Gouraud", 'render.shading = "phong"',
         {"shading"}, _when(lambda f: f.r.shading == "gouraud", _render(shading="phong")), asks={"shading": "gouraud"}),
    _row("flat_at_vertex", "flat colour evaluated at a corner (first or last) instead of the centroid",
         'render.flat_at = "first" | "last"', {"flat_at"},
         _when(lambda f: f.r.shading == "flat" and f.r.flat_at == "centroid" and f.positions,
               _render("first", flat_at="first"), _render("last", flat_at="last")),
         asks={"shading": "flat"}, made="last"),
    _row("inverted_normals", "face normals from the clockwise cross product on counter-clockwise faces (the seed's formula)",
         "the mesh's winding reversed (no option)", {"normals", "cull"}, _tries_inverted, makes=_inverted_normals,
         reproducible=False),
    _row("inverse_square_falloff", "diffuse and specular of point lights scaled by 1/d²",
         'lights[i].falloff = "inverse_square"', {"falloff"}, _tries_falloff),
    _row("other_normal_weighting", "vertex normals averaged with another weighting (uniform / area / angle)",
         'objects[i].normals = "uniform" | "area" | "angle"', {"normals"}, _tries_weighting,
         asks={"mesh": {"generator": "torus", "rows": 6, "cols": 10}}, made="uniform"),
    _row("flat_per_fragment", "flat shading lit per fragment (the face normal, the model at every sample's position: "
                              "GLSL derivative normals, three.js flatShading) where the scene asks for one colour per face",
         'render.flat_at = "fragment"', {"flat_at"}, _tries_flat_per_fragment, asks={"shading": "flat"}),
    _row("two_sided_lighting", "back faces lit with −n (OpenGL's two-sided lighting) where the scene lights them with n",
         "render.two_sided = true", {"two_sided"},
         _when(lambda f: f.normals and f.r.cull == "none" and not f.r.two_sided, _render(two_sided=True)), asks=OPEN),
    _row("one_sided_lighting", "back faces lit with n where the scene asks for two-sided lighting (−n)",
         "render.two_sided = false", {"two_sided"},
         _when(lambda f: f.normals and f.r.cull == "none" and f.r.two_sided, _render(two_sided=False)),
         asks={**OPEN, "two_sided": True}),
    _row("local_viewer", "a viewer at the eye, v = normalize(eye − p), where the scene's is at infinity "
                         "(an orthographic camera, or render.viewer = \"infinite\")", 'render.viewer = "local"', {"viewer"},
         _when(lambda f: _lit(f) and not f.scene.local_viewer, _render(viewer="local")), asks=ORTHOGRAPHIC),
    _row("infinite_viewer", "a viewer at infinity, v = −view direction (OpenGL's fixed-function default), where the "
                            "scene's is at the eye", 'render.viewer = "infinite"', {"viewer"},
         _when(lambda f: _lit(f) and f.scene.local_viewer, _render(viewer="infinite"))),
    _row("normalized_specular", "the energy-normalized specular lobe, ·(α + 2)/(2π) for v·r or ·(α + 8)/(8π) for n·h, "
                                "as physically based engines scale it", 'render.specular_normalization = "energy"',
         {"specular_normalization"},
         _when(lambda f: _lit(f) and f.r.specular_normalization == "none", _render(specular_normalization="energy"))),
    _row("flat_for_smooth", "one colour per face (flat) where the scene asks for smooth shading (Gouraud or Phong)",
         'render.shading = "flat"', {"shading"},
         _when(lambda f: MODES[f.r.shading].vertex_normals, _render(shading="flat"))),
    _row("smooth_for_flat", "smooth shading (Gouraud or Phong) where the scene asks for flat",
         'render.shading = "gouraud" | "phong"', {"shading"},
         _when(lambda f: f.r.shading == "flat", _render("gouraud", shading="gouraud"), _render("phong", shading="phong")),
         asks={"shading": "flat"}, made="phong"),
    _row("supersampled", "an antialiased image (k×k samples a pixel, box-filtered) where the scene asks for fewer",
         "render.ssaa = 2 | 3 | 4", {"ssaa"},
         # another renderer's antialiasing (more would be lost in 8 bits at silhouettes alike)
         lambda f: tuple(_render(f"ssaa {k}", ssaa=k) for k in (2, 3, 4) if k > f.r.ssaa), made="ssaa 3"),
    # ---- issue 27: OpenGL's fixed function and physically based engines' "Phong" ----
    _row("vertex_clamp", "each Gouraud vertex colour clamped to [0, 1] before interpolating (OpenGL's fixed function) "
                         "where the scene clamps each pixel after it", 'render.gouraud_clamp = "vertex"', {"gouraud_clamp"},
         _when(lambda f: f.r.shading == "gouraud" and f.r.gouraud_clamp == "pixel" and f.r.clamp,
               _render(gouraud_clamp="vertex")),
         asks={"shading": "gouraud", "lighting": {"diffuse": (1.3, 1.2, 1.1), "specular": (1.0,) * 3}}),
    _row("attenuation", "point lights attenuated by 1/(kc + kl·d + kq·d²) (OpenGL, VTK): a common (kc, kl, kq), "
                        "or the estimated one", "lights[i].attenuation = [kc, kl, kq]", {"falloff"}, _tries_attenuation,
         makes=_makes_attenuation),
    _row("attenuated_ambient", "the light's ambient term attenuated with its diffuse and specular (OpenGL's fixed "
                               "function) where the scene leaves it unattenuated", "lights[i].attenuate_ambient = true",
         {"attenuate_ambient"}, _tries_attenuated_ambient, asks={"lighting": {"attenuation": (1.0, 0.0, 0.2)}},
         shows_with=("attenuation", "inverse_square_falloff")),
    _row("flat_vertex_normal", "flat shading lit with the provoking vertex's own normal (GL_FLAT) where the scene "
                               "lights each face with its face normal", 'render.flat_normal = "vertex"',
         {"flat_normal", "flat_at"}, _tries_flat_vertex_normal, asks={"shading": "flat", "flat_at": "last"}),
    _row("specular_times_nl", "the specular term multiplied by max(0, n·l) (physically based engines)",
         "render.specular_nl = true", {"specular_nl"},
         _when(lambda f: _lit(f) and not f.r.specular_nl, _render(specular_nl=True))),
    _row("schlick_fresnel", "Schlick's Fresnel F = Rs + (1 − Rs)(1 − v·h)^5 in place of Rs (physically based engines)",
         'render.fresnel = "schlick"', {"fresnel"},
         _when(lambda f: _lit(f) and f.r.fresnel == "none", _render(fresnel="schlick")),
         asks={"material": {"specular": (0.1,) * 3}, "light": (1.5, 2.5, -1.0)}),  # a weak specular, lit from behind
    _row("brdf_normalized_specular", "the specular lobe scaled by (α + 2)/8 (three.js's BRDF_BlinnPhong with its "
                                     "π-scaled light intensity)", 'render.specular_normalization = "brdf"',
         {"specular_normalization"},
         _when(lambda f: _lit(f) and f.r.specular_normalization == "none", _render(specular_normalization="brdf"))),
)

#: id → row.
BY_ID = {c.id: c for c in CONVENTIONS}
#: The diagnosis vocabulary: id → what the candidate did (``a_vs_b`` / ``a_for_b``: *a* where the scene asked for *b*).
DIAGNOSES = {c.id: c.meaning for c in CONVENTIONS}
#: The ids no scene option or encoding reproduces (fix them where each row says: :attr:`Convention.correct_where`).
UNREPRODUCIBLE = tuple(c.id for c in CONVENTIONS if not c.reproducible)
