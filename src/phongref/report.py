"""The HTML error report and the results JSON, rendered from :class:`~phongref.validate.CaseResult` data.

A self-contained folder: ``index.html``, ``results.json`` and PNGs in
``img/``; it opens from disk with no server. Text from scene and suite files
reaches the page only through Jinja's autoescaping.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from .imageio import save_png

__all__ = ["write_report", "write_json", "figure", "save_plot"]


def _fmt(value, digits: int) -> str:
    if value is None:
        return ""
    if isinstance(value, float) and not np.isfinite(value):
        return "∞" if value > 0 else "−∞"
    return f"{value:.{digits}f}"


def _g(value) -> str:
    return "—" if value is None else (f"{value:g}" if isinstance(value, float) else str(value))


def _colormap(values: np.ndarray, lo: float, hi: float, name: str) -> np.ndarray:
    from matplotlib import colormaps

    x = np.clip((np.asarray(values, float) - lo) / (hi - lo), 0.0, 1.0)
    return colormaps[name](x)[..., :3].astype(np.float32)


def _anchor(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text)


def _threshold_text(th: dict) -> str:
    from .validate import MINIMA

    parts = []
    for metric, bound in th.items():
        if isinstance(bound, dict):
            parts += [f"{metric} {'≥' if d == 'min' else '≤'} {b:g}" for d, b in bound.items()]
        else:
            parts.append(f"{metric} {'≥' if metric in MINIMA else '≤'} {bound:g}")
    return ", ".join(parts) or "none"


def write_json(results, path: Path, *, seconds: float, stress: dict | None = None) -> dict:
    data = {"summary": _summary(results, seconds), "cases": [r.as_json() for r in results]}
    if stress is not None:
        data["stress"] = stress
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))
    return data


def _summary(results, seconds: float) -> dict:
    return {"total": len(results), "passed": sum(r.passed for r in results),
            "failed": sum(not r.passed and not r.error for r in results),
            "errors": sum(bool(r.error) for r in results), "seconds": seconds}


def _save_case_images(r, img_dir: Path) -> dict:
    if not r.images:
        return {}
    stem = _anchor(r.id)
    files = {
        "test": save_png(r.images["test"], img_dir / f"{stem}-test.png", encoding="linear", tagged=False),
        "reference": save_png(r.images["reference"], img_dir / f"{stem}-ref.png", encoding="linear", tagged=False),
        "error": save_png(_colormap(r.images["error"], 0.0, 8 / 255, "magma"), img_dir / f"{stem}-err.png", encoding="linear", tagged=False),
        "ssim": save_png(_colormap(r.images["ssim"], 0.0, 1.0, "viridis"), img_dir / f"{stem}-ssim.png", encoding="linear", tagged=False),
    }
    return {k: f"img/{v.name}" for k, v in files.items()}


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


def _plot_accuracy(results, out: Path):
    rows = [r for r in results if r.group.endswith("-accuracy") and r.ssim is not None and r.triangles]
    if not rows:
        return None
    plt, fig, ax = figure()
    for group, style in (("sphere-accuracy", "o-"), ("torus-accuracy", "s--")):
        for shading, colour in (("flat", "tab:blue"), ("gouraud", "tab:orange"), ("phong", "tab:green")):
            pts = sorted((r.triangles, 1 - r.ssim) for r in rows if r.group == group and r.shading == shading)
            if pts:
                x, y = zip(*pts)
                ax.loglog(x, np.maximum(y, 1e-6), style, color=colour, label=f"{group.split('-')[0]} {shading}")
    return save_plot(plt, fig, ax, out, xlabel="triangles", ylabel="1 − SSIM against the exact surface",
                 title="Error against the smooth surface as tessellation refines", legend={"fontsize": 8})


def _plot_mach(results, out: Path):
    rows = [r for r in results if r.group == "mach-bands" and r.images]
    if not rows:
        return None
    plt, fig, ax = figure()
    truth = None
    for r in rows:
        img = r.images["test"]
        row = img.shape[0] // 2
        ax.plot(img[row].mean(axis=-1), label=r.shading)
        truth = r.images["reference"][row].mean(axis=-1)
    ax.plot(truth, "k--", label="exact sphere (truth)")
    return save_plot(plt, fig, ax, out, xlabel="pixel column (middle row)", ylabel="intensity (mean of RGB, linear)",
                 title="Mach bands: a coarse sphere's scanline per mode")


def _plot_normals(rows, out: Path):
    if not rows:  # a report without the normal study (compare, validate --candidates)
        return None
    plt, fig, ax = figure()
    for surface, style in (("sphere", "o-"), ("torus", "s--")):
        for w in ("uniform", "area", "angle"):
            pts = [(r["triangles"], r["mean"]) for r in rows
                   if r["surface"] == surface and r["weighting"] == w and r["mean"] > 1e-9]
            if pts:
                x, y = zip(*pts)
                ax.loglog(x, y, style, label=f"{surface} / {w}")
    return save_plot(plt, fig, ax, out, xlabel="triangles", ylabel="mean angular error of vertex normals (degrees)",
                 title="Averaged vertex normals against the analytic normals", legend={"fontsize": 8})


def _comparison_grid(results, out: Path):
    """The seed's comparison: flat / Gouraud / Phong, and the smooth surface."""
    rows = {r.shading: r for r in results if r.name == "sphere-accuracy-2" and r.images}
    if len(rows) < 3:
        return None
    plt, fig, axes = figure((12, 3.3), ncols=4)
    panels = [(s, rows[s].images["test"]) for s in ("flat", "gouraud", "phong")]
    panels.append(("exact sphere", rows["phong"].images["reference"]))
    for ax, (title, img) in zip(axes, panels):
        ax.imshow(np.clip(img, 0, 1), interpolation="nearest")
        ax.set_title(title)
        ax.axis("off")
    fig.suptitle("Comparison (icosphere, 320 triangles)")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def write_report(results, out_dir: Path, *, seconds: float, normal_rows=None, stress: dict | None = None) -> Path:
    """Write ``index.html``, ``results.json`` and images into ``out_dir``; return the HTML path."""
    import jinja2

    from . import __version__
    from .studies import convergence_order, normal_error_study

    out_dir = Path(out_dir)
    img_dir = out_dir / "img"
    img_dir.mkdir(parents=True, exist_ok=True)
    ordered = sorted(results, key=lambda r: (r.passed, r.error is None, r.id))
    view = []
    for r in ordered:
        v = dict(vars(r))
        v.update(anchor=_anchor(r.id), files=_save_case_images(r, img_dir), threshold_text=_threshold_text(r.threshold))
        view.append(v)
    normal_rows = normal_error_study() if normal_rows is None else normal_rows
    plots = []
    for title, fn, arg in (("Comparison of the three modes", _comparison_grid, results),
                           ("Error vs tessellation per mode", _plot_accuracy, results),
                           ("Mach band scanline", _plot_mach, results),
                           ("Normal error vs tessellation", _plot_normals, normal_rows)):
        path = fn(arg, img_dir / (_anchor(title.lower()) + ".png"))
        if path is not None:
            plots.append({"title": title, "file": f"img/{path.name}"})
    orders = [{"surface": s, "weighting": w, "order": convergence_order(normal_rows, s, w)}
              for s in ("sphere", "torus") for w in ("uniform", "area", "angle")] if normal_rows else []
    stress_breaks = []
    if stress:
        table = {}
        for b in stress["breaks"]:
            # offset rows split single precision by render.origin (world: the problem, camera: the remedy)
            label = b["depth"] or (f"origin = {b['origin']}" if b.get("origin") else None)
            table.setdefault((b["study"], label), {})[b["precision"]] = b["first_degraded"]
        stress_breaks = [{"study": k[0], "depth": k[1], "single": _g(v.get("single")), "double": _g(v.get("double"))}
                         for k, v in table.items()]
        stress = {**stress, "rows": [{**{"depth": None, "within_1lsb": None, "max_abs": None, "cracks": None,
                                         "doubles": None, "zfight": None}, **r} for r in stress["rows"]]}
    env = jinja2.Environment(loader=jinja2.PackageLoader("phongref", "templates"),
                             autoescape=jinja2.select_autoescape(["html", "j2"]), undefined=jinja2.StrictUndefined)
    html = env.get_template("report.html.j2").render(
        results=view, summary=_summary(results, seconds), plots=plots, normal_orders=orders,
        version=__version__, fmt=_fmt, stress=stress, stress_breaks=stress_breaks)
    index = out_dir / "index.html"
    index.write_text(html, encoding="utf-8")
    write_json(results, out_dir / "results.json", seconds=seconds, stress=stress)
    return index
