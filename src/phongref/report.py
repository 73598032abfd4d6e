"""The HTML error report and the results JSON, rendered from :class:`~phongref.validate.CaseResult` data.

A self-contained folder: ``index.html``, ``results.json``, PNGs and per-case
inspection data (``.js``, loaded when a pixel is clicked) in ``img/``; it opens
from disk with no server. Text from scene and suite files reaches the page only
through Jinja's autoescaping.

The page: a summary first (counts per reference × shading, failing cases listed
first), the figures the suite's cases feed (``figure = "..."`` in the suite, see
:data:`FIGURES`), then the cases grouped by kind (agreement, demonstration,
accuracy), each card with its thresholds beside the measured values, then the
stress study, collapsed. Every card carries ``data-case="<case>/<shading>/<reference>"``
and ``data-status="pass|fail|error"``; the search input and status toggles
filter on them.
"""

from __future__ import annotations

import base64
import json
import re
import shlex
from pathlib import Path

import numpy as np

from .imageio import save_png, srgb_encode
from .metrics import MEANINGS, METRICS, RECORDED, percent
from .modes import SHADINGS
from .normals import WEIGHTINGS
from .profiles import PROFILES
from .verdict import KINDS, MAXIMA, MINIMA, STATUSES, case_words, judge, set_flags
from .verdict import status as status_word
from .version import __version__

__all__ = ["write_report", "write_json", "write_junit", "figure", "save_plot", "natural_key", "status",
           "FIGURES", "INSPECT_BUDGET_BYTES", "templates", "save_json"]

#: The report folder's size budget (index, images, inspection data): per-pixel inspections are
#: embedded, failing cases first, while they fit; the rest say they were left out.
INSPECT_BUDGET_BYTES = 30 * 1000 * 1000
#: Kept free for index.html and results.json when inspections are budgeted.
HTML_RESERVE_BYTES = 2 * 1000 * 1000
#: Digits each metric (:data:`phongref.metrics.METRICS`) is shown with, where not 4.
DIGITS = {"psnr": 1}


def _fmt(value, digits: int) -> str:
    if value is None:
        return ""
    if isinstance(value, float) and not np.isfinite(value):
        return "∞" if value > 0 else "−∞"
    return f"{value:.{digits}f}"


def _g(value) -> str:
    return "—" if value is None else (f"{value:g}" if isinstance(value, float) else str(value))


def natural_key(text: str):
    """Sort key that orders embedded numbers by value: ``torus-8`` before ``torus-16``."""
    return [(0, int(t), "") if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", str(text)) if t]


def status(r) -> str:
    """``pass``, ``fail`` (measured, a threshold missed) or ``error`` (nothing judged): :data:`phongref.verdict.STATUSES`."""
    return status_word(r.passed, r.error)


def _colormap(values: np.ndarray, lo: float, hi: float, name: str) -> np.ndarray:
    from matplotlib import colormaps

    x = np.clip((np.asarray(values, float) - lo) / (hi - lo), 0.0, 1.0)
    return colormaps[name](x)[..., :3].astype(np.float32)


def _gradient(name: str, stops: int = 11) -> str:
    """A CSS linear-gradient of a matplotlib colormap (the colour bars)."""
    from matplotlib import colormaps

    cols = colormaps[name](np.linspace(0, 1, stops))[:, :3]
    return "linear-gradient(to right, " + ", ".join(
        "rgb({},{},{}) {:.0f}%".format(*(int(round(255 * c)) for c in col), 100 * i / (stops - 1))
        for i, col in enumerate(cols)) + ")"


def _anchor(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text)


def _bound_text(metric: str, bound) -> str:
    if isinstance(bound, dict):
        return ", ".join(f"{'≥' if d == 'min' else '≤'} {b:g}" for d, b in bound.items())
    return f"{'≥' if metric in MINIMA else '≤'} {bound:g}"


def _threshold_text(th: dict) -> str:
    return ", ".join(f"{m} {_bound_text(m, b)}" for m, b in th.items()) or "none"


def _metric_rows(r) -> list[dict]:
    """Each metric's measured value beside its threshold (if the case has one) and whether it holds."""
    rows = []
    for metric in METRICS:
        digits = DIGITS.get(metric, 4)
        value = getattr(r, metric)
        bound = r.threshold.get(metric)
        held = None
        if bound is not None and value is not None:
            held = not judge({metric: value}, {metric: bound})
        if value is None and bound is None:  # not measured for this kind of case (and not judged)
            continue
        rows.append({"metric": metric, "value": _fmt(value, digits), "bound": "" if bound is None else _bound_text(metric, bound),
                     "held": held})
    return rows


def _made_by(results) -> dict:
    """What made the images: :func:`phongref.environment.describe`, Mesa's strings left out where
    nothing was drawn here (every result judged against a pack's stored reference)."""
    from .environment import describe

    return describe(gl=any(r.reference != "pack" for r in results))


def write_json(results, path: Path, *, seconds: float, stress: dict | None = None) -> dict:

    data = {"summary": _summary(results, seconds), "environment": _made_by(results), "cases": [r.as_json() for r in results]}
    if stress is not None:
        data["stress"] = stress
    save_json(path, data)
    return data


def _case_files(r, case) -> dict:
    """What a card's ``phongref inspect`` command names: ``scene`` (the scene file, as a shell word)
    and ``sets`` (the ``--set`` tokens that make the case's scene of it: a suite case's overrides and
    shading); without ``case`` the scene is the card's own name for it (``r.scene``: relative to the
    pack's folder, or a suite scene's file name) and ``where`` says so."""
    out = {"scene": r.scene, "sets": [], "where": ""}
    if case is not None:  # a suite case: its overrides and shading over the scene file (a pack's: none)
        out["scene"], sets = case_words(case)
        out["sets"] = list(sets)
    elif r.group == "compare":  # phongref compare's own record: its scene file as it was given
        out["where"] = "with the --set flags the comparison was made with, if any"
    elif r.reference == "pack":
        out["where"] = "in the pack's folder"
    else:
        out["where"] = "in the folder of the suite's scenes, with the case's overrides as --set PATH=VALUE"
        out["sets"] = list(set_flags({"render.shading": r.shading}))
    return out


def _inspect_command(files: dict) -> tuple[str, str]:
    """The ``phongref inspect`` command of a card's pixel as the part before X Y and the part after
    (the page puts the clicked pixel between them)."""
    return "phongref inspect " + shlex.quote(files["scene"]), shlex.join(files["sets"])


def _diagnosis_commands(r) -> list[dict]:
    """Per diagnosis entry, how to check the image under its conventions: ``{"command": str,
    "whole": bool}`` — the entry's own command where it has one (``whole``: ``phongref compare``
    and the candidate's run fill it in where files name the scene and the image), else the flags
    alone, to add to ``phongref compare`` (not ``whole``; "" where none state it)."""
    return [{"command": d["command_line"], "whole": True} if d.get("command_line")
            else {"command": shlex.join(d.get("reproduce") or ()), "whole": False} for d in r.diagnosis]


def write_junit(results, path: Path, *, name: str = "phongref", report: Path | None = None) -> Path:
    """JUnit XML of the results: one ``testcase`` per comparison (``classname`` its case, dots as
    underscores, ``name``
    its shading and reference), a ``failure`` (its verdict line, the failed bounds, the diagnosis,
    what was compared — and, without a renderer, what the diagnosis could try — and the HTML
    ``report``'s card) or an ``error`` (why nothing was judged) where it did not pass — what CI
    services read."""
    import xml.etree.ElementTree as ET

    words = [status(r) for r in results]
    suite = ET.Element("testsuite", name=name, tests=str(len(results)), failures=str(words.count("fail")),
                       errors=str(words.count("error")), skipped="0",
                       time=f"{sum(r.seconds for r in results):.3f}")
    for r, word in zip(results, words):
        # (a dot in a classname is a package separator to CI viewers: real-crease-30.0 is one case)
        case = ET.SubElement(suite, "testcase", classname=r.name.replace(".", "_"), name=r.id, time=f"{r.seconds:.3f}")
        if word == "pass":
            continue
        lines = list(r.failures) + [
            f"{' + '.join(d['causes'])}: {'explains' if d['explains'] else 'does not explain'}"
            + (f" (reproduce: {shlex.join(d['reproduce'])})" if d.get("reproduce") else "") for d in r.diagnosis]
        lines += [r.reason] if r.reason else []
        lines += [f"report: {report}#{_anchor(r.id)}"] if report is not None else []
        tag = ET.SubElement(case, "error" if word == "error" else "failure",
                            message=r.verdict or "; ".join(r.failures), type=word)
        tag.text = "\n".join(lines)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(suite).write(path, encoding="utf-8", xml_declaration=True)
    return path


def _cache_text(r) -> str:
    """What of a case came from the reference cache (``CaseResult.from_cache``), as its card says it."""
    got = set(r.from_cache)
    if "result" in got:
        return "from the cache: the whole case (nothing it depends on changed)"
    parts = [word for key, word in (("reference", "the reference"), ("test", "the image under test")) if key in got]
    return "from the cache: " + " and ".join(parts) if parts else ""


def _cache_counts(results) -> dict | None:
    """How many references, images under test and whole cases came from the reference cache, of the
    cases whose reference is rendered (a pack's stored references never are: None when all are; a
    case that errored before its reference, a missing candidate say, does not count)."""
    drawn = [r for r in results if r.reference != "pack" and not (r.error and not r.from_cache)]
    if not drawn:
        return None
    return {"total": len(drawn), **{k: sum(k in r.from_cache for r in drawn) for k in ("reference", "test", "result")}}


def _summary(results, seconds: float) -> dict:
    words = [status(r) for r in results]
    return {"total": len(results), **{s: words.count(s) for s in STATUSES}, "seconds": seconds}


def _grid(results) -> dict:
    """Counts per reference × shading: ``{"shadings": [...], "rows": [{reference, cells: [{passed, total}]}]}``."""
    shadings = [s for s in SHADINGS if any(r.shading == s for r in results)]
    refs = sorted({r.reference for r in results}, key=natural_key)
    rows = []
    for ref in refs:
        cells = []
        for s in shadings:
            rs = [r for r in results if r.reference == ref and r.shading == s]
            cells.append({"passed": sum(r.passed for r in rs), "total": len(rs)})
        rows.append({"reference": ref, "cells": cells})
    return {"shadings": shadings, "rows": rows}


def _saved(path: Path, make, *inputs) -> Path | None:
    """``make(path)``, or the file it wrote before from the same ``inputs`` (arrays, records) with
    this module's code, from the reference cache: a report of unchanged cases encodes nothing again."""
    from .cache import produce

    return produce(path, {"inputs": inputs, "suffix": path.suffix}, make, code=(__name__,))


def _save_case_images(r, img_dir: Path) -> dict:
    if not r.images:
        return {}
    stem = _anchor(r.id)
    err = np.asarray(r.images["error"], float)
    scale = max(float(err.max()), 1.0 / 255.0)  # the data's own range (at least one 8-bit step)
    files = {
        "test": _saved(img_dir / f"{stem}-test.png", lambda p: save_png(r.images["test"], p, encoding="linear",
                                                                         tagged=False), r.images["test"]),
        "reference": _saved(img_dir / f"{stem}-ref.png", lambda p: save_png(r.images["reference"], p, encoding="linear",
                                                                            tagged=False), r.images["reference"]),
        "error": _saved(img_dir / f"{stem}-err.png", lambda p: save_png(_colormap(err, 0.0, scale, "magma"), p,
                                                                        encoding="linear", tagged=False), err),
    }
    if "flip" in r.images:
        files["flip"] = _saved(img_dir / f"{stem}-flip.png", lambda p: save_png(
            _colormap(r.images["flip"], 0.0, 1.0, "magma"), p, encoding="linear", tagged=False), r.images["flip"])
    out = {k: f"img/{v.name}" for k, v in files.items()}
    out["error_scale"] = scale
    h, w = np.asarray(r.images["test"]).shape[:2]
    out.update(width=w, height=h, zoom=max(1, 384 // max(w, h)))
    return out


def _b64(a: np.ndarray, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def _inspection_script(r) -> str:
    """The clicked-pixel data of one case as a script that hands it to the page.

    Both images at every pixel, so a click shows the tested image's value, the reference's and
    their difference: linear values as float32 (the values measured), and 8-bit sRGB codes as uint8
    (what an sRGB PNG of each holds — for an 8-bit sRGB candidate, its file's own codes). Where
    ``r.images["inspect"]`` is there (:func:`phongref.inspection.inspect_image`, kept for phongref's
    own failing and demonstration cases: the covered pixels and, per named term, an array [K, c]),
    the model's terms too: the triangle ids as uint32, the terms as float16 — about three
    significant digits, to keep the default report within :data:`INSPECT_BUDGET_BYTES`;
    ``phongref inspect`` prints them in full.
    """
    from .imageio import to_uint8

    test, ref = np.asarray(r.images["test"]), np.asarray(r.images["reference"])
    h, w = test.shape[:2]
    payload = {"case": r.id, "width": int(w), "height": int(h), "terms": "inspect" in r.images,
               "test": _b64(test, np.float32), "reference": _b64(ref, np.float32),
               "test_codes": _b64(to_uint8(test, srgb=True), np.uint8),
               "reference_codes": _b64(to_uint8(ref, srgb=True), np.uint8),
               "columns": [], "pixels": "", "triangles": "", "values": ""}
    if "inspect" in r.images:
        data = r.images["inspect"]
        cols = {n: np.asarray(v, np.float64).reshape(len(data["pixel"]), -1) for n, v in data["columns"].items()}
        tri = cols.pop("triangle", np.zeros((len(data["pixel"]), 1)))[:, 0]
        names = list(cols)
        values = np.concatenate([cols[n] for n in names], axis=1) if names else np.zeros((len(tri), 0))
        payload.update(columns=[[n, int(cols[n].shape[1])] for n in names], pixels=_b64(data["pixel"], np.uint32),
                       triangles=_b64(tri, np.uint32), values=_b64(values, np.float16))
    return "phongrefInspection(" + json.dumps(payload) + ");\n"


def _embedded(r) -> bool:
    """Whether a card carries its clicked-pixel data: a case that did not pass (values; phongref's
    own, the model's terms too) or a demonstration (its terms)."""
    return bool(r.images) and (status(r) != "pass" or "inspect" in r.images)


# ---- plots ----------------------------------------------------------------------------

def figure(figsize=(6.4, 4.0), ncols: int = 1):
    """(pyplot, figure, axes) on the Agg backend; ``axes`` is an array when ``ncols > 1``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, ncols, figsize=figsize, dpi=100)
    return plt, fig, ax


def save_plot(plt, fig, ax, out: Path, *, xlabel: str, ylabel: str, title: str, legend: dict | None = None) -> Path:
    """Label, grid, legend (``legend`` = its keyword arguments; ``False`` for none), save as PNG, close."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    if legend is not False:
        ax.legend(**(legend or {}))
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def templates():
    """The Jinja environment of the pages' templates (``phongref/templates``: the report, the bench
    and the trade pages): HTML escaped, a name the page is not given an error."""
    import jinja2

    return jinja2.Environment(loader=jinja2.PackageLoader("phongref", "templates"),
                              autoescape=jinja2.select_autoescape(["html", "j2"]), undefined=jinja2.StrictUndefined)


def save_json(path, data) -> Path:
    """``data`` written to ``path`` as indented JSON (its folder made): how the reports, the bench,
    the trade and the commands' ``--json`` write their files."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))
    return path


COLOURS = {"flat": "tab:blue", "gouraud": "tab:orange", "phong": "tab:green"}


def _plot_accuracy(rows, out: Path):
    rows = [r for r in rows if r.ssim is not None and r.triangles]
    if not rows:
        return None
    plt, fig, ax = figure()
    for group, style in zip(sorted({r.group for r in rows}, key=natural_key), ("o-", "s--", "^-.", "d:")):
        for shading, colour in COLOURS.items():
            pts = sorted((r.triangles, 1 - r.ssim) for r in rows if r.group == group and r.shading == shading)
            if pts:
                x, y = zip(*pts)
                ax.loglog(x, np.maximum(y, 1e-6), style, color=colour, label=f"{group} {shading}")
    return save_plot(plt, fig, ax, out, xlabel="triangles", ylabel="1 − SSIM against the exact surface",
                     title="Error against the smooth surface as tessellation refines", legend={"fontsize": 8})


def _plot_mach(rows, out: Path):
    rows = sorted((r for r in rows if r.images), key=lambda r: natural_key(r.id))
    if not rows:
        return None
    plt, fig, ax = figure()
    truth = None
    for r in rows:
        img = r.images["test"]
        row = img.shape[0] // 2
        ax.plot(img[row].mean(axis=-1), color=COLOURS.get(r.shading), label=r.shading)
        truth = r.images["reference"][row].mean(axis=-1)
    ax.plot(truth, "k--", label=f"{rows[-1].reference} (reference)")
    return save_plot(plt, fig, ax, out, xlabel="pixel column (middle row)", ylabel="intensity (mean of RGB, linear)",
                     title="Mach bands: a coarse sphere's scanline per mode")


def _plot_renormalize(rows, out: Path):
    rows = [r for r in rows if r.images]
    if not rows:
        return None
    r = rows[0]
    plt, fig, axes = figure((12, 3.3), ncols=3)
    test, ref = np.clip(r.images["test"], 0, 1), np.clip(r.images["reference"], 0, 1)
    row = test.shape[0] // 2
    axes[0].imshow(test, interpolation="nearest")
    axes[0].set_title("interpolated normal, not renormalized")
    axes[1].imshow(ref, interpolation="nearest")
    axes[1].set_title("renormalized")
    for ax in axes[:2]:
        ax.axhline(row, color="w", lw=0.5, alpha=0.6)
        ax.axis("off")
    axes[2].plot(test[row].mean(-1), label="not renormalized")
    axes[2].plot(ref[row].mean(-1), "k--", label="renormalized")
    axes[2].set_xlabel("pixel column (middle row)")
    axes[2].set_ylabel("intensity (mean of RGB)")
    axes[2].legend(fontsize=8)
    axes[2].grid(True, alpha=0.3)
    fig.suptitle(f"Must renormalize ({r.name}, {r.triangles} triangles, {r.shading})")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def _comparison_grid(rows, out: Path):
    """The seed's comparison: flat / Gouraud / Phong, and the smooth surface."""
    by_name = {}
    for r in rows:
        if r.images:
            by_name.setdefault(r.name, {})[r.shading] = r
    # the coarsest complete variant: where the three modes differ most
    complete = sorted((n for n in by_name if len(by_name[n]) == len(SHADINGS)), key=lambda n: (by_name[n]["phong"].triangles or 0,
                                                                                     natural_key(n)))
    if not complete:
        return None
    shots = by_name[complete[0]]
    plt, fig, axes = figure((12, 3.3), ncols=4)
    panels = [(s, shots[s].images["test"]) for s in SHADINGS]
    panels.append((shots["phong"].reference, shots["phong"].images["reference"]))
    for ax, (title, img) in zip(axes, panels):
        ax.imshow(np.clip(img, 0, 1), interpolation="nearest")
        ax.set_title(title)
        ax.axis("off")
    fig.suptitle(f"Comparison ({complete[0]}, {shots['phong'].triangles} triangles)")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


#: The figures a suite case may feed (``figure = "<name>"``): name → (title, plot function of its results).
FIGURES = {
    "comparison": ("Comparison of the three modes", _comparison_grid),
    "accuracy": ("Error vs tessellation per mode", _plot_accuracy),
    "mach-bands": ("Mach band scanline", _plot_mach),
    "must-renormalize": ("Must renormalize", _plot_renormalize),
}


def _plot_normals(rows, out: Path):
    if not rows:  # a report without the normal study (compare, validate --candidates)
        return None
    plt, fig, ax = figure()
    for surface, style in (("sphere", "o-"), ("torus", "s--")):
        for w in WEIGHTINGS:
            pts = [(r["triangles"], r["mean"]) for r in rows
                   if r["surface"] == surface and r["weighting"] == w and r["mean"] > 1e-9]
            if pts:
                x, y = zip(*pts)
                ax.loglog(x, y, style, label=f"{surface} / {w}")
    return save_plot(plt, fig, ax, out, xlabel="triangles", ylabel="mean angular error of vertex normals (degrees)",
                     title="Averaged vertex normals against the analytic normals", legend={"fontsize": 8})


def _stress_view(stress: dict | None):
    if not stress:
        return None, [], ""
    table = {}
    for b in stress["breaks"]:
        # offset rows split single precision by render.origin (world: the problem, camera: the remedy)
        label = b["depth"] or (f"origin = {b['origin']}" if b.get("origin") else None)
        table.setdefault((b["study"], label), {})[b["precision"]] = b["first_degraded"]
    breaks = [{"study": k[0], "depth": k[1], "single": _g(v.get("single")), "double": _g(v.get("double"))}
              for k, v in table.items()]
    rows = [{**{"depth": None, "origin": None, "within_1lsb": None, "max_abs": None, "cracks": None, "doubles": None,
                "zfight": None},
             **(r if isinstance(r, dict) else vars(r))} for r in stress["rows"]]
    degraded = [f"{b['study']}{'/' + b['depth'] if b['depth'] else ''} single at {b['single']}" for b in breaks
                if b["single"] != "—"]
    line = (f"{stress['nan_total']} NaN/Inf pixels in {stress['images']} stress images; "
            + ("single precision degrades: " + "; ".join(degraded) if degraded else "no study degrades in the range tried")
            + ("; double: " + "; ".join(f"{b['study']} at {b['double']}" for b in breaks if b["double"] != "—")
               if any(b["double"] != "—" for b in breaks) else "; double never degrades"))
    return {**stress, "rows": rows}, breaks, line


def _srgb_table() -> str:
    """The sRGB curve at the 256 8-bit codes: an SVG transfer table for the page's sRGB view."""
    return " ".join(f"{v:.5f}" for v in srgb_encode(np.arange(256) / 255.0))


def _embed_inspections(ordered, view, img_dir: Path, budget: int) -> int:
    """Write the inspection scripts in page order (failures first) while the folder stays within
    ``budget``; returns the bytes written for images and inspections."""
    used = sum(f.stat().st_size for f in img_dir.iterdir() if f.is_file())
    for r, v in zip(ordered, view):
        if not _embedded(r):
            continue
        text = _inspection_script(r)
        if used + len(text) + HTML_RESERVE_BYTES > budget:
            v["inspect_left_out"] = True
            continue
        path = img_dir / f"{_anchor(r.id)}-inspect.js"
        path.write_text(text, encoding="ascii")
        used += path.stat().st_size
        v["files"]["inspect"] = f"img/{path.name}"
    return used


def write_report(results, out_dir: Path, *, seconds: float, normal_rows=None, stress: dict | None = None,
                 budget: int = INSPECT_BUDGET_BYTES, title: str | None = None, cases=None) -> Path:
    """Write ``index.html``, ``results.json`` and images into ``out_dir``; return the HTML path.

    ``title``: what the page is (default: a phongref validation run); a comparison of another
    renderer's image says so. A case with a diagnosis shows the verdict it implies
    (:func:`phongref.verdict.verdict_line`) beside its status.

    ``cases``: the suite's :class:`~phongref.validate.Case` or the pack's
    :class:`~phongref.export.PackCase` objects the results came from (matched by id). With them a
    card's ``phongref inspect`` command (at a clicked pixel) names the scene file itself, relative to
    the current folder where it lies in it; without them it names the scene as the card does and says
    where to run it. A diagnosis entry's ``phongref compare`` command is the one its result carries
    (``phongref compare`` and :func:`phongref.export.run_candidate` name the files, alike), else its
    flags alone.

    Clicked-pixel data (both images' values at every pixel, and the model's terms where
    ``CaseResult.images["inspect"]`` holds them: ``run_case`` keeps them for failing and
    demonstration cases) is embedded for the cases that did not pass and for demonstrations, those
    that did not pass first, while the folder stays within ``budget`` bytes.
    """
    page_title = title or "phongref validation"
    from .studies import convergence_order, normal_error_study

    out_dir = Path(out_dir)
    img_dir = out_dir / "img"
    img_dir.mkdir(parents=True, exist_ok=True)
    order = {"fail": 0, "error": 1, "pass": 2}
    ordered = sorted(results, key=lambda r: (order[status(r)], natural_key(r.id)))
    by_id = {c.id: c for c in cases or ()}
    view = []
    for r in ordered:
        v = dict(vars(r))
        v.pop("images")
        paths = _case_files(r, by_id.get(r.id))
        head, tail = _inspect_command(paths)
        v.update(anchor=_anchor(r.id), files=_save_case_images(r, img_dir), threshold_text=_threshold_text(r.threshold),
                 status=status(r), metrics=_metric_rows(r), inspect_left_out=False, inspect_cmd=head,
                 inspect_tail=tail, run_where=paths["where"], scene_shown=paths["scene"], commands=_diagnosis_commands(r),
                 failures=[f for f in r.failures if f not in (r.verdict or "")], cache_text=_cache_text(r),
                 reference_label="the pack's reference" if r.reference == "pack" else r.reference)
        view.append(v)
    for f in img_dir.glob("*-inspect.js"):  # a previous report's, in the same folder
        f.unlink()
    _embed_inspections(ordered, view, img_dir, budget)
    # the cases against an established renderer (a peer, under its profile) are sections of their own
    kinds = [{"kind": k, "title": k.capitalize(), "text": None,
              "cases": [v for v in view if v["kind"] == k and v["reference"] not in PROFILES]} for k in KINDS]
    kinds += [{"kind": f"peer-{name}", "title": f"phongref ⇄ {p.renderer}",
               "text": f"phongref under `--profile {name}` against the {name} peer drawing the same scene with "
                       f"its own API: each must pass the default candidate verdict.",
               "cases": [v for v in view if v["reference"] == name]} for name, p in PROFILES.items()]
    kinds = [k for k in kinds if k["cases"]]
    if normal_rows is None:
        from .cache import entry_key, load_entry, store_entry

        key = entry_key("study", {"study": "normal_error_study"}, code=("phongref.studies",))
        normal_rows = load_entry("study", key, count=False)
        if normal_rows is None:
            normal_rows = normal_error_study()
            store_entry("study", key, normal_rows)
    plots = []
    for name, (title, fn) in FIGURES.items():
        rows = [r for r in results if name in r.figures]
        inputs = [({k: v for k, v in r.as_json().items() if k not in ("seconds", "from_cache")},
                   {k: v for k, v in r.images.items() if k != "inspect"}) for r in rows]
        path = _saved(img_dir / f"figure-{name}.png", lambda p, fn=fn, rows=rows: fn(rows, p), name,
                      inputs) if rows else None
        if path is not None:
            plots.append({"title": title, "file": f"img/{path.name}", "figure": name,
                          "cases": sorted({r.group for r in rows}, key=natural_key)})
    orders = []
    if normal_rows:
        path = _saved(img_dir / "figure-normals.png", lambda p: _plot_normals(normal_rows, p), normal_rows)
        plots.append({"title": "Normal error vs tessellation", "file": f"img/{path.name}", "figure": "normals",
                      "cases": []})
        orders = [{"surface": s, "weighting": w, "order": convergence_order(normal_rows, s, w)}
                  for s in ("sphere", "torus") for w in WEIGHTINGS]
    stress_v, stress_breaks, stress_line = _stress_view(stress)
    made_by = _made_by(results)
    html = templates().get_template("report.html.j2").render(
        results=view, kinds=kinds, failing=[v for v in view if v["status"] != "pass"], grid=_grid(results),
        counts={s: sum(v["status"] == s for v in view) for s in STATUSES},
        summary=_summary(results, seconds), cache=_cache_counts(results), where=str(Path.cwd()),
        title=page_title, percent=percent, plots=plots, normal_orders=orders, version=__version__, fmt=_fmt,
        made_by=made_by, glossary=[(k, MEANINGS[k], "higher is better" if k in MINIMA else
                                    "lower is better" if k in MAXIMA else "") for k in RECORDED],
        stress=stress_v, stress_breaks=stress_breaks, stress_line=stress_line, srgb_table=_srgb_table(),
        magma=_gradient("magma"))
    index = out_dir / "index.html"
    index.write_text(html, encoding="utf-8")
    write_json(results, out_dir / "results.json", seconds=seconds, stress=stress)
    return index
