"""The speed/accuracy trade for any scene (``phongref trade``), and the engine of ``bench``'s trade study.

Contract
--------
In: a :class:`~phongref.scene.Scene`, the settings to sweep (shading mode × SSAA × precision ×
tessellation level, and for the benchmark × backend), a reference choice and an optional budget.
Out: a :class:`TradeResult` — every setting's warm frame time and errors, the Pareto front
(warm time against FLIP), what each front step costs for what it gains, and the budget's
answer (the fastest setting meeting it), re-rendered through the public API and re-measured.

Levels (finest first): a generator object refines by its own parameter — icosphere
``subdivisions`` one step at a time, ``rows``/``cols`` (uv_sphere, torus, cylinder, cone) and
``resolution`` (implicit) halved — so each step has about ¼ of the faces; a mesh (a file or a
:class:`~phongref.meshes.Mesh`) keeps its own triangles as the finest level and coarser levels
are trimesh's quadric decimations (``fast-simplification``) to about ½, ¼, ⅛ … of its faces.
Each level's normals are derived the way the scene asks: ``uniform`` / ``area`` / ``angle`` /
``face`` from that level's triangles; ``analytic`` from the generator; ``file`` (and a Mesh's
analytic normals) carried to each decimated vertex from the nearest vertex of the original.

Reference: ``truth`` (the exact smooth surface, ``backend="truth"``) where every object has one;
otherwise ``best`` — phongref's most accurate setting: Phong, double precision, the finest level,
the highest SSAA asked — a *self-reference*, labelled so in the rows, the JSON and the report.
``auto`` picks ``truth`` when it can. The reference is rendered once, at the highest SSAA asked.

Errors per setting, against the reference image: SSIM, FLIP and max abs over the whole image,
and apart for the silhouette — the pixels where the coverage of the setting and of the reference
differ or either one's coverage has an edge (:func:`~phongref.metrics.silhouette_band`):
``max_abs_interior`` (everywhere else), ``max_abs_silhouette`` and ``silhouette_pixels`` (band
pixels off by more than 1/255). The silhouette is the outline against the background: an
occlusion edge inside the outline (a leg in front of a body) counts as interior.

Time: as ``bench`` measures it (:func:`phongref.frontier.time_frames`) — a prepared renderer,
the median of ``runs`` warm frames read back to numpy, the first frame (preparation and JIT
compilation) reported apart.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .errors import BackendError, CheckError, SceneError
from .frontier import fastest_within, parse_budget, pareto, time_frames
from .meshes import Mesh, generator_defaults
from .metrics import LSB, compare, silhouette_band
from .scene import PRECISIONS, SHADINGS, Scene, SceneObject

__all__ = ["trade", "TradeResult", "Level", "levels_of", "has_truth", "sweep", "front_steps",
           "measure_setting", "measure_item", "check_answer", "write_trade_report", "trade_json", "REFERENCES", "SILHOUETTE_TOLERANCE", "CHECK_TOLERANCE"]

REFERENCES = ("auto", "truth", "best")
#: Decimated levels down to ⅛ of the faces keep the silhouette (covered pixel count at SSAA 1)
#: of the finest level within this relative change (``tests/test_trade.py`` checks it).
SILHOUETTE_TOLERANCE = 0.02
#: The answer's re-measured SSIM, FLIP and max abs must equal the sweep's within this.
CHECK_TOLERANCE = 1e-6
#: Coarsest decimation target: no level below this many triangles.
MIN_FACES = 8

# generator -> (parameter, how one level coarsens it, its lower bound)
_COARSEN = {
    "icosphere": (("subdivisions", "minus", 0),),
    "uv_sphere": (("rows", "half", 2), ("cols", "half", 3)),
    "torus": (("rows", "half", 3), ("cols", "half", 3)),
    "cylinder": (("cols", "half", 3), ("rows", "half", 1)),
    "cone": (("cols", "half", 3), ("rows", "half", 1)),
    "implicit": (("resolution", "half", 8),),
}


# ---- levels -------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Level:
    """One tessellation level: the scene's objects as this level meshes them.

    Attributes
    ----------
    label : str
        What the level is, e.g. ``"subdivisions 3"`` or ``"1/4 of the faces"``.
    objects : tuple of SceneObject
        Replace the scene's objects (same count, same order).
    triangles : int
        Triangles of all objects at this level.
    """

    label: str
    objects: tuple[SceneObject, ...]
    triangles: int

    @classmethod
    def of(cls, scene: Scene) -> "Level":
        """The level a whole scene is (its objects as they are), labelled by its generators' parameters."""
        names = [_coarser_table(o.mesh, 0)[1] if isinstance(o.mesh, dict) else "all faces" for o in scene.objects]
        return cls(_label(names), scene.objects, _triangles(scene, scene.objects))


def _label(names) -> str:
    """A level's label from its objects' (``"subdivisions 3"``, ``"1/4 of the faces"``), each named once."""
    return "; ".join(dict.fromkeys(names))


def _triangles(scene: Scene, objects) -> int:
    from .geometry import object_mesh

    return sum(len(object_mesh(o, scene.base_dir, f"objects[{i}]").faces) for i, o in enumerate(objects))


def _coarser_table(table: dict, steps: int) -> tuple[dict, str, bool]:
    """The generator table ``steps`` levels coarser (bounded below), its label, and whether it is
    coarser than at ``steps − 1``; a generator with no refining parameter stays as it is."""
    rules = _COARSEN.get(table.get("generator"))
    if not rules:
        return table, table.get("generator", "mesh"), False
    params = {**generator_defaults("cylinder" if table["generator"] == "cone" else table["generator"]), **table}
    out, changed = dict(table), False
    for key, how, lo in rules:
        value = int(params[key])
        at = lambda k: max(value - k if how == "minus" else value // 2 ** k, lo)  # noqa: E731
        changed |= steps > 0 and at(steps) != at(steps - 1)
        out[key] = at(steps)
    return out, ", ".join(f"{key} {out[key]}" for key, _, _ in rules), changed


def _nearest(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Per target point, the index of the nearest source point."""
    from scipy.spatial import cKDTree

    return cKDTree(source).query(target)[1]


def _decimate(mesh: Mesh, faces: int) -> Mesh:
    """Quadric decimation of ``mesh`` to about ``faces`` triangles (trimesh + fast-simplification).

    What the mesh carries per vertex (file or analytic normals) comes from the nearest original
    vertex; per face (the file's material) from the original face with the nearest centroid.
    """
    import trimesh

    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    small = tm.simplify_quadric_decimation(face_count=faces)
    V = np.asarray(small.vertices, dtype=np.float64)
    F = np.asarray(small.faces, dtype=np.int64)
    near = _nearest(mesh.vertices, V)
    face_material = None
    if mesh.face_material is not None:
        face_material = mesh.face_material[_nearest(mesh.vertices[mesh.faces].mean(1), V[F].mean(1))]
    return Mesh(V, F, normals=None if mesh.normals is None else mesh.normals[near],
                analytic=None if mesh.analytic is None else mesh.analytic[near], name=f"{mesh.name}@{faces}",
                materials=mesh.materials, face_material=face_material, mtl=mesh.mtl)


def levels_of(scene: Scene, n: int) -> tuple[Level, ...]:
    """Up to ``n`` tessellation levels of ``scene``, finest (the scene's own meshes) first.

    Generator objects coarsen by their own parameters, mesh objects by quadric decimation to
    about 1/2^i of their faces; objects with nothing to coarsen (a cube, a plane) stay as they
    are. A level no object changes is not repeated, so fewer than ``n`` may come back.
    """
    from .geometry import object_mesh

    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 12:
        raise SceneError("levels", n, "expected a whole number of levels from 1 to 12")
    meshes = [object_mesh(o, scene.base_dir, f"objects[{i}]") for i, o in enumerate(scene.objects)]
    names = [_coarser_table(o.mesh, 0)[1] if isinstance(o.mesh, dict) else "all faces" for o in scene.objects]
    levels = [Level(_label(names), scene.objects, sum(len(m.faces) for m in meshes))]
    for step in range(1, n):
        objects, changed = [], False
        for j, (obj, mesh, before) in enumerate(zip(scene.objects, meshes, levels[-1].objects)):
            if isinstance(obj.mesh, dict):
                table, label, coarser = _coarser_table(obj.mesh, step)
                coarse = replace(obj, mesh=table) if coarser else before
            else:
                target = len(mesh.faces) // 2 ** step
                coarser = target >= MIN_FACES
                coarse = replace(obj, mesh=_decimate(mesh, target)) if coarser else before
                label = f"1/{2 ** step} of the faces"
            objects.append(coarse)  # an object that cannot coarsen further stays at its coarsest
            if coarser:
                names[j], changed = label, True
        if not changed:
            break
        objects = tuple(objects)
        levels.append(Level(_label(names), objects, _triangles(scene, objects)))
    return tuple(levels)


# ---- the reference ----------------------------------------------------------------------------

def has_truth(scene: Scene) -> bool:
    """Whether every object of ``scene`` has an exact surface ``backend="truth"`` renders."""
    from .references.truth import check_supported

    try:
        check_supported(scene)
    except SceneError:
        return False
    return True


def _reference(scene: Scene, levels, reference: str, ssaa_max: int):
    """(kind, description dict, reference scene, backend)."""
    if reference not in REFERENCES:
        raise SceneError("reference", reference, "expected one of " + ", ".join(map(repr, REFERENCES)))
    truth = has_truth(scene)
    if reference == "truth" and not truth:
        raise SceneError("reference", "truth", "not every object has an exact surface (truth renders spheres "
                         "and one torus); use 'best'")
    kind = "truth" if reference == "truth" or (reference == "auto" and truth) else "best"
    if kind == "truth":
        ref_scene = scene.with_render(ssaa=ssaa_max, precision="single")  # truth solves in its own precision
        return kind, {"kind": "truth", "self_reference": False, "backend": "truth", "ssaa": ssaa_max,
                      "label": f"the exact smooth surface (ray-cast, per-pixel Phong), SSAA {ssaa_max}",
                      "note": "ground truth"}, \
            ref_scene, "truth"
    ref_scene = replace(scene, objects=levels[0].objects).with_render(shading="phong", precision="double",
                                                                       ssaa=ssaa_max)
    return kind, {"kind": "best", "self_reference": True, "backend": "raster", "shading": "phong",
                  "precision": "double", "ssaa": ssaa_max, "level": 0, "level_label": levels[0].label,
                  "label": f"phongref's most accurate setting (Phong, double, the finest level, SSAA {ssaa_max})",
                  "note": "self-reference, not ground truth"}, ref_scene, "raster"


# ---- errors -------------------------------------------------------------------------------------

def _errors(image: np.ndarray, reference: np.ndarray, mask: np.ndarray, mask_ref: np.ndarray) -> dict:
    """SSIM, FLIP and max abs, with the silhouette's pixels apart (see the module docstring)."""
    m = compare(image, reference, maps=True)
    band = silhouette_band(mask) | silhouette_band(mask_ref) | (mask != mask_ref)
    err = m["error_map"]
    return {"ssim": m["ssim"], "flip": m["flip"], "max_abs": m["max_abs"],
            "max_abs_interior": float(err[~band].max()) if (~band).any() else 0.0,
            "max_abs_silhouette": float(err[band].max()) if band.any() else 0.0,
            "silhouette_pixels": int(np.sum(band & (err > LSB + 1e-9))),
            "coverage_mismatch": int(np.sum(mask != mask_ref))}


# ---- the sweep ----------------------------------------------------------------------------------

def _choices(name: str, values, allowed) -> tuple:
    values = tuple(values)
    if not values:
        raise SceneError(name, values, "sweep at least one value")
    for v in values:
        if v not in allowed:
            raise SceneError(name, v, "expected one of " + ", ".join(map(repr, allowed)))
    return tuple(dict.fromkeys(values))


def _ssaa_values(values) -> tuple[int, ...]:
    values = tuple(values)
    if not values:
        raise SceneError("ssaa", values, "sweep at least one value")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= 16:
            raise SceneError("ssaa", v, "expected whole numbers from 1 to 16")
    return tuple(dict.fromkeys(int(v) for v in values))


def sweep(scene: Scene, levels, *, reference: str = "auto", shadings=SHADINGS, ssaa=(1, 2),
          precisions=PRECISIONS, backends=("raster",), runs: int = 3, progress=None, scheduler: str | None = None):
    """Time and measure every setting; the engine of :func:`trade` and of ``bench.trade_study``.

    Returns
    -------
    (rows, reference, levels_info, context)
        ``rows``: one dict per setting (``backend``, ``shading``, ``level``, ``level_label``,
        ``triangles``, ``ssaa``, ``precision``, ``ms``, ``first_ms``, the errors, ``is_reference``);
        ``reference``: what it was measured against; ``levels_info``: per level its label,
        triangles, covered fraction and silhouette area change against the finest level;
        ``context``: what :func:`check_answer` needs (reference image and masks).

    With ``scheduler`` (``local:N`` or ``tcp://host:port``), each setting is one task on a Dask
    cluster (:func:`phongref.distributed.map_cases`), timed on the worker that runs it.
    """
    import warnings

    from .backends import render
    from .errors import SceneWarning
    from .references import coverage_mask
    from .verdict import MIN_COVERAGE

    shadings = _choices("shadings", shadings, SHADINGS)
    precisions = _choices("precisions", precisions, PRECISIONS)
    ssaa = _ssaa_values(ssaa)
    backends = _choices("backends", backends, ("raster", "pyrender", "mitsuba"))
    levels = tuple(levels)
    if not levels:
        raise SceneError("levels", levels, "sweep at least one level")
    if scheduler is not None:
        from .distributed import parse_scheduler

        parse_scheduler(scheduler)  # a bad address fails before anything is rendered
    kind, ref_info, ref_scene, ref_backend = _reference(scene, levels, reference, max(ssaa))
    if progress:
        progress(f"reference: {ref_info['label']}")
    ref_mask = coverage_mask(ref_scene, ref_backend)
    if not ref_mask.any():  # a blank reference would let every setting "meet" every budget
        raise SceneError("camera", scene.camera.eye, "the reference covers no pixel: nothing in view to measure")
    if ref_mask.mean() < MIN_COVERAGE:
        warnings.warn(f"the scene covers {ref_mask.mean():.2%} of the pixels: errors measure very little",
                      SceneWarning, stacklevel=2)
    ref_image = render(ref_scene, backend=ref_backend)
    masks = {}

    def level_scene(i: int) -> Scene:
        return replace(scene, objects=levels[i].objects)

    def mask_of(i: int, backend: str) -> np.ndarray:
        if (i, backend) not in masks:
            masks[(i, backend)] = coverage_mask(level_scene(i), backend)
        return masks[(i, backend)]

    levels_info = []
    finest = float(mask_of(0, "raster").sum())
    for i, lv in enumerate(levels):
        covered = float(mask_of(i, "raster").sum())
        levels_info.append({"level": i, "label": lv.label, "triangles": lv.triangles,
                            "coverage": covered / ref_mask.size,
                            "silhouette_area_change": covered / finest - 1.0 if finest else 0.0})
    settings = [(backend, shading, i, k, precision) for backend in backends for shading in shadings
                for i in range(len(levels)) for k in ssaa
                for precision in (precisions if backend == "raster" else ("single",))]
    items = [(level_scene(i).with_render(shading=shading, ssaa=k, precision=precision), backend, runs, ref_image,
              mask_of(i, backend), ref_mask) for backend, shading, i, k, precision in settings]
    if scheduler is None:
        measured = []
        for (backend, shading, i, k, precision), item in zip(settings, items):
            if progress:
                progress(f"trade {backend} {shading} {levels[i].label} ssaa {k} {precision}")
            measured.append(measure_item(item))
    else:
        from .distributed import map_cases

        say = (lambda j, item, result: progress(f"trade {j + 1}/{len(items)} done")) if progress else None
        measured = map_cases(measure_item, items, scheduler=scheduler, on_error=_setting_failed, progress=say)
        failed = [(s, m["error"]) for s, m in zip(settings, measured) if "error" in m]
        if failed:
            raise BackendError(f"{len(failed)} settings failed on the cluster, e.g. {failed[0][0]}: {failed[0][1]}")
    rows = []
    for (backend, shading, i, k, precision), m in zip(settings, measured):
        rows.append({"backend": backend, "shading": shading, "level": i, "level_label": levels[i].label,
                     "triangles": levels[i].triangles, "ssaa": k, "precision": precision, **m,
                     "is_reference": kind == "best" and (backend, shading, i, k, precision)
                     == ("raster", "phong", 0, max(ssaa), "double")})
    context = {"scene": scene, "levels": levels, "ref_image": ref_image, "ref_mask": ref_mask, "mask_of": mask_of}
    return rows, ref_info, levels_info, context


def measure_setting(scene: Scene, backend: str, *, runs: int, reference: np.ndarray, mask: np.ndarray,
                    mask_reference: np.ndarray) -> dict:
    """One setting: ``ms`` and ``first_ms`` (timed as bench times), and its errors against ``reference``."""
    first, warm, image = time_frames(scene, backend, runs=runs)
    return {"ms": 1000 * warm, "first_ms": 1000 * first, **_errors(image, reference, mask, mask_reference)}


def measure_item(item: tuple) -> dict:
    """:func:`measure_setting` of one ``(scene, backend, runs, reference, mask, mask_reference)`` (a cluster task)."""
    scene, backend, runs, reference, mask, mask_reference = item
    return measure_setting(scene, backend, runs=runs, reference=reference, mask=mask, mask_reference=mask_reference)


def _setting_failed(item: tuple, reason: str) -> dict:
    return {"error": reason}


def front_steps(front: list[dict], *, error_key: str = "flip") -> list[dict]:
    """Per front point (fastest first), what the next point costs in time for what it gains in error."""
    steps = []
    for cur, nxt in zip(front, front[1:]):
        gain = cur[error_key] - nxt[error_key]
        cost = nxt["ms"] - cur["ms"]
        # None where a ratio has no finite value (the self-reference's error is 0)
        steps.append({"ms_more": cost, "time_ratio": nxt["ms"] / cur["ms"] if cur["ms"] else None,
                      f"{error_key}_less": gain,
                      "error_ratio": cur[error_key] / nxt[error_key] if nxt[error_key] else None,
                      "ms_per_error": cost / gain if gain else None})
    return steps + [None] * min(1, len(front))


def check_answer(answer: dict, context: dict) -> dict:
    """Render the answer once more through the public API and re-measure it; a mismatch raises CheckError."""
    from .backends import render

    scene = replace(context["scene"], objects=context["levels"][answer["level"]].objects)
    image = render(scene, backend=answer["backend"], shading=answer["shading"], ssaa=answer["ssaa"],
                   precision=answer["precision"])
    again = _errors(image, context["ref_image"], context["mask_of"](answer["level"], answer["backend"]),
                    context["ref_mask"])
    diffs = {k: abs(again[k] - answer[k]) for k in ("ssim", "flip", "max_abs")}
    if max(diffs.values()) > CHECK_TOLERANCE:
        raise CheckError(f"the answer ({_describe(answer)}) re-rendered through phongref.render measures "
                         + ", ".join(f"{k} {again[k]:.6g} (sweep: {answer[k]:.6g})" for k in diffs))
    return {"ssim": again["ssim"], "flip": again["flip"], "max_abs": again["max_abs"],
            "max_difference": max(diffs.values()), "tolerance": CHECK_TOLERANCE, "matched": True}


def _describe(row: dict) -> str:
    return (f"{row['backend']} {row['shading']}, {row['level_label']} ({row['triangles']} triangles), "
            f"SSAA {row['ssaa']}, {row['precision']}")


# ---- the public entry ---------------------------------------------------------------------------

@dataclass(frozen=True)
class TradeResult:
    """What :func:`trade` measured.

    Attributes
    ----------
    scene : str
        The scene's name.
    reference : dict
        ``kind`` ("truth" | "best"), ``self_reference`` (True for "best": not ground truth),
        ``label`` and the reference setting.
    levels : tuple of dict
        Per level: ``label``, ``triangles``, ``coverage``, ``silhouette_area_change``.
    rows : tuple of dict
        Every setting (see :func:`sweep`).
    front : tuple of dict
        The rows no other row beats in both warm time and FLIP, fastest first.
    steps : tuple
        Per front point, what the next one costs (``ms_more``, ``time_ratio``) for what it gains
        (``flip_less``, ``error_ratio``, ``ms_per_error``); None for the last.
    budget : tuple or None
        (metric, bound).
    answer : dict or None
        The fastest row meeting the budget (None when none does or no budget was given).
    check : dict or None
        The answer re-rendered through ``phongref.render`` and re-measured.
    runs : int
        Warm frames per timing.
    """

    scene: str
    reference: dict
    levels: tuple
    rows: tuple
    front: tuple
    steps: tuple
    budget: tuple | None
    answer: dict | None
    check: dict | None
    runs: int

    def as_json(self) -> dict:
        return {"scene": self.scene, "reference": self.reference, "levels": list(self.levels),
                "rows": list(self.rows), "front": [{**r, "next": s} for r, s in zip(self.front, self.steps)],
                "budget": None if self.budget is None else {"metric": self.budget[0], "bound": self.budget[1]},
                "answer": self.answer, "check": self.check, "runs": self.runs}


def trade(scene: Scene, *, budget=None, reference: str = "auto", shadings=SHADINGS, ssaa=(1, 2),
          precisions=PRECISIONS, levels=3, backends=("raster",), runs: int = 3, progress=None,
          scheduler: str | None = None) -> TradeResult:
    """Which shading mode, tessellation, SSAA and precision is fastest for ``scene`` within a budget.

    Parameters
    ----------
    scene : Scene
    budget : str or (str, float), optional
        ``"SSIM=0.99"``, ``"FLIP=0.05"`` or ``"MAX_ABS=0.1"`` (SSIM a minimum, the others maxima).
    reference : {"auto", "truth", "best"}
        What errors are measured against (see the module docstring); "best" is a self-reference.
    shadings, ssaa, precisions : sequences
        The values swept.
    levels : int or sequence of Level
        How many tessellation levels (see :func:`levels_of`), or the levels themselves.
    backends : sequence of str
        Renderers timed ("raster"; "pyrender" and "mitsuba" in single precision only).
    runs : int
        Warm frames per timing.
    scheduler : str, optional
        ``local:N`` or ``tcp://host:port``: measure the settings on a Dask cluster.

    Returns
    -------
    TradeResult
    """
    if not isinstance(scene, Scene):
        raise SceneError("scene", type(scene).__name__, "expected a phongref.Scene (see load_scene)")
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise SceneError("runs", runs, "expected a whole number ≥ 1")
    if budget is not None and isinstance(budget, str):
        budget = parse_budget(budget)
    elif budget is not None:
        budget = parse_budget(f"{budget[0]}={budget[1]}")
    level_list = levels_of(scene, levels) if isinstance(levels, (int, np.integer)) else tuple(levels)
    rows, ref_info, levels_info, context = sweep(scene, level_list, reference=reference, shadings=shadings,
                                                 ssaa=ssaa, precisions=precisions, backends=backends, runs=runs,
                                                 progress=progress, scheduler=scheduler)
    front = pareto(rows)
    answer = fastest_within(rows, *budget) if budget else None
    check = check_answer(answer, context) if answer else None
    return TradeResult(scene=scene.name, reference=ref_info, levels=tuple(levels_info), rows=tuple(rows),
                       front=tuple(front), steps=tuple(front_steps(front)), budget=budget, answer=answer,
                       check=check, runs=runs)


# ---- the page -------------------------------------------------------------------------------------

_MARKERS = {"single": "o", "double": "s"}


def _plot(result: TradeResult, out: Path) -> Path:
    from .report import COLOURS, figure, save_plot

    rows = result.rows
    positive = [r["flip"] for r in rows if r["flip"] > 0]
    floor = min(positive) / 3 if positive else 1e-6
    plt, fig, ax = figure((7, 4.5))
    for shading, colour in COLOURS.items():
        for precision, marker in _MARKERS.items():
            pts = [(r["ms"], max(r["flip"], floor)) for r in rows if r["shading"] == shading
                   and r["precision"] == precision]
            if pts:
                x, y = zip(*pts)
                ax.scatter(x, y, marker=marker, color=colour, alpha=0.65, label=f"{shading}, {precision}")
    ax.plot([r["ms"] for r in result.front], [max(r["flip"], floor) for r in result.front], "k-", lw=1.4,
            label="Pareto front")
    if result.answer:
        ax.scatter([result.answer["ms"]], [max(result.answer["flip"], floor)], marker="*", s=220,
                   facecolor="none", edgecolor="crimson", lw=1.6, label="budget's answer", zorder=5)
    if any(r["flip"] == 0 for r in rows):
        ax.axhline(floor, ls=":", color="grey", lw=1, label="error 0 (the reference itself), drawn here")
    ax.set_xscale("log")
    ax.set_yscale("log")
    against = ("phongref's best setting (self-reference)" if result.reference["self_reference"]
               else "the exact surface")
    return save_plot(plt, fig, ax, out, xlabel="warm frame time (ms)", ylabel=f"FLIP against {against}",
                     title=f"{result.scene}: speed against accuracy", legend={"fontsize": 7, "ncol": 2})


def trade_json(result: TradeResult, machine: dict | None = None) -> dict:
    """The trade's JSON record (``trade.json``, ``phongref trade --json``): the result and the machine."""
    return {**result.as_json(), "machine": machine or {}}


def write_trade_report(result: TradeResult, out_dir, *, machine: dict | None = None) -> Path:
    """``index.html`` (the plot, the front with its steps, the answer, every row) and ``trade.json``."""
    from .report import save_json, templates

    out = Path(out_dir)
    (out / "img").mkdir(parents=True, exist_ok=True)
    _plot(result, out / "img" / "trade.png")
    html = templates().get_template("trade.html.j2").render(r=result, front=list(zip(result.front, result.steps)),
                                                    machine=machine or {}, plot="img/trade.png")
    (out / "index.html").write_text(html, encoding="utf-8")
    save_json(out / "trade.json", trade_json(result, machine))
    return out / "index.html"
