"""The ``phongref`` command line. The only place errors become exit codes:

0 success · 1 a validation case failed · 2 usage or input error.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .errors import PlatformError, SceneError, SceneWarning
from .modes import SHADINGS as SHADING_NAMES
from .scene import PRECISIONS as PRECISION_NAMES  # the nouns: loaded with the profiles' choice anyway
from .version import __version__

class _LiveChoice(click.Choice):
    """A choice read when used: from a registry (a backend registered later is offered too), or from
    a module the command line does not load before then."""

    def __init__(self, names):
        self._names = names
        super().__init__([])

    @property
    def choices(self):
        return tuple(self._names())

    @choices.setter
    def choices(self, value):
        pass


def _backend_names():
    from .backends import BACKENDS

    return list(BACKENDS)


def _names(module: str, name: str):
    """A :class:`_LiveChoice` source: ``phongref.<module>.<name>``, imported when the choice is used."""
    def read():
        from importlib import import_module

        return getattr(import_module(f".{module}", __package__), name)

    return read


class _LiveHelp(click.Option):
    """An option whose help is written when shown, from the constants it states (``help_from``: a
    function returning the text; what it imports is loaded then, not with the command line)."""

    def __init__(self, *args, help_from, **kwargs):
        super().__init__(*args, **kwargs)
        self._help_from = help_from

    def get_help_record(self, ctx):
        self.help = self._help_from()
        return super().get_help_record(ctx)


def _threshold_help():
    from .comparison import DEFAULT_THRESHOLDS

    defaults = ", ".join(f"{metric}={bound}" for metric, bound in DEFAULT_THRESHOLDS.items())
    return f"Override a threshold (default {defaults}); repeatable."


def _snap_bits_help():
    from .comparison import SNAP_BITS

    return (f"The sub-pixel snapping of window coordinates tolerated at edges, as a GPU's bits "
            f"(default {SNAP_BITS}, comparison.SNAP_BITS: a conformant GPU's least; 0 tolerates nothing).")


SHADINGS = click.Choice(SHADING_NAMES)
PRECISIONS = click.Choice(PRECISION_NAMES)
BACKEND_CHOICE = _LiveChoice(_backend_names)
#: Triples of conventions the "no known convention explains it" line names (the rest are counted).
TRIPLES_SHOWN = 3


class _Group(click.Group):
    """Turn library errors into one line on stderr and exit status 2; print each scene warning
    once, on one line."""

    def invoke(self, ctx):
        import warnings

        seen = set()

        def show(message, category, *args, **kwargs):
            if issubclass(category, SceneWarning):
                if str(message) not in seen:
                    seen.add(str(message))
                    click.echo(f"phongref: warning: {message}", err=True)
            else:
                default_show(message, category, *args, **kwargs)

        default_show = warnings.showwarning
        with warnings.catch_warnings():
            warnings.simplefilter("always", SceneWarning)
            warnings.showwarning = show
            try:
                return super().invoke(ctx)
            except (SceneError, PlatformError) as exc:
                click.echo(f"phongref: error: {exc}", err=True)
                sys.exit(2)
            except ImportError as exc:  # a library of an extra this install lacks: one line naming the extra
                from .environment import missing_extra

                missing = missing_extra(exc)
                if missing is None:
                    raise
                click.echo(f"phongref: error: {missing}", err=True)
                sys.exit(2)
            except click.UsageError as exc:  # a bad option value: the same one line as bad input
                click.echo(f"phongref: error: {exc.format_message()}", err=True)
                sys.exit(2)


def _print_version(ctx, _param, value):
    if not value or ctx.resilient_parsing:
        return
    from .environment import text, versions

    click.echo(text(versions()))
    ctx.exit()


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_print_version,
              help="Show phongref's version and those of the libraries that draw and judge, then exit.")
def main():
    """phongref — reference renderer and validation suite for flat, Gouraud and Phong shading."""


def _keep_profile(ctx, param, value):
    ctx.meta["phongref.profile"] = value
    return value


def _set_option(f):
    """``--set PATH=VALUE`` (repeatable): a value at a dotted path of the scene file, as the suite's overrides;
    ``--profile NAME``: every value of a renderer's profile (phongref.profiles) over the file's."""
    from .profiles import PROFILES

    f = click.option("--profile", type=click.Choice(list(PROFILES)), expose_value=False, callback=_keep_profile,
                     help="Render with the conventions of an established renderer (see `phongref profile-show "
                          "NAME`); --set wins over it.")(f)
    return click.option("--set", "sets", multiple=True, metavar="PATH=VALUE",
                        help="Set a scene value at a dotted path (repeatable), e.g. render.renormalize=false, "
                             "objects.0.normals=face, objects.0.mesh.subdivisions=1.")(f)


def _load(scene_file: Path, sets):
    """The scene file with its ``--profile`` and ``--set`` values applied."""
    from .loader import load_scene

    ctx = click.get_current_context(silent=True)
    profile = ctx.meta.get("phongref.profile") if ctx is not None else None
    if not sets and not profile:
        return load_scene(scene_file)
    from .validate import parse_value, scene_with_overrides

    overrides = {}
    for item in sets:
        path, eq, value = item.partition("=")
        if not eq or not path.strip():
            raise SceneError("--set", item, "expected PATH=VALUE, e.g. render.renormalize=false")
        overrides[path.strip()] = parse_value(value.strip())
    return scene_with_overrides(scene_file, overrides, what="--set", profile=profile)


def _no_cache_option(f):
    """``--no-cache``: render every reference (and read no stored result) for this command."""
    return click.option("--no-cache", is_flag=True,
                        help="Render every image again: neither read nor write the reference cache "
                             "(phongref cache info: where it is).")(f)


def _shading_list(text: str) -> tuple:
    from .modes import MODES

    names = tuple(s.strip() for s in text.split(",") if s.strip())
    for s in names:
        if s not in MODES:
            raise SceneError("--shadings", s, "expected a comma list of " + ", ".join(MODES))
    return names


@main.command()
@click.argument("scene_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="PNG file to write (8-bit, clamped; sRGB-encoded and tagged unless --linear).")
@click.option("--shading", type=SHADINGS, help="Override [render].shading.")
@click.option("--ssaa", type=click.IntRange(1, 16), help="Override [render].ssaa (k×k samples per pixel).")
@click.option("--precision", type=PRECISIONS, help="Override [render].precision.")
@click.option("--backend", type=BACKEND_CHOICE, default="raster", show_default=True, help="Which renderer (the references are in docs/references.md).")
@click.option("--exr", type=click.Path(dir_okay=False, path_type=Path), help="Also write linear float OpenEXR.")
@click.option("--linear", is_flag=True, help="Write linear values into the PNG (tagged gAMA 1.0) instead of sRGB.")
@_set_option
def render(scene_file, output, shading, ssaa, precision, backend, exr, linear, sets):
    """Render SCENE_FILE (TOML) to a PNG."""
    from .backends import render as render_scene
    from .imageio import save_exr, save_png

    import warnings

    import numpy as np

    if output.suffix.lower() != ".png":
        raise SceneError("--output", str(output), "expected a .png file (--exr writes OpenEXR)")
    scene = _load(scene_file, sets)
    image = render_scene(scene, backend=backend, shading=shading, ssaa=ssaa, precision=precision)
    # (a scene without lights is black anyway, and already warned about)
    if scene.lights and np.array_equal(image, np.broadcast_to(np.float32(scene.render.background), image.shape)):
        from .geometry import blank_reason

        warnings.warn(blank_reason(scene), SceneWarning, stacklevel=1)
    save_png(image, output, encoding="linear" if linear else "srgb")
    written = [str(output)]
    if exr:
        written.append(str(save_exr(image, exr)))
    click.echo(f"wrote {' and '.join(written)} ({image.shape[1]}×{image.shape[0]})")


@main.command()
@click.argument("scene_file", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("x", type=int)
@click.argument("y", type=int)
@click.option("--shading", type=SHADINGS, help="Override [render].shading.")
@click.option("--json", "as_json", is_flag=True, help="Print the dict as JSON.")
@_set_option
def inspect(scene_file, x, y, shading, as_json, sets):
    """The model's terms at pixel X Y (column, row; row 0 at the top) of SCENE_FILE."""
    import json

    from .inspection import inspect as inspect_pixel

    scene = _load(scene_file, sets)
    data = inspect_pixel(scene, x, y, **({"shading": shading} if shading else {}))
    if as_json:
        click.echo(json.dumps(data, indent=1))
        return

    def fmt(v):
        if v is None:
            return "—"
        if isinstance(v, float):
            return f"{v:.6g}"
        if isinstance(v, (list, tuple)):
            inner = [fmt(c) for c in v]
            return ("(" + ", ".join(inner) + ")") if all(not isinstance(c, (list, tuple)) for c in v) else " | ".join(inner)
        return str(v)

    for key in ("pixel", "shading", "evaluated_at", "renormalize", "viewer", "triangle", "barycentrics", "position", "normal",
                "view"):
        click.echo(f"{key:>13}: {fmt(data[key])}")
    for i, rec in enumerate(data["lights"]):
        click.echo(f"light {i} ({rec['kind']})")
        for key, value in rec.items():
            if key != "kind":
                click.echo(f"{key:>13}: {fmt(value)}")
    click.echo(f"{'colour':>13}: {fmt(data['colour'])}")
    click.echo(f"{'pixel value':>13}: {fmt(data['pixel_value'])}"
               + (f" (one sample at the pixel's centre; the image averages render.ssaa = {scene.render.ssaa}²)"
                  if scene.render.ssaa > 1 else ""))


@main.command()
@click.argument("scene_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--row", type=int, help="Image row (0 at the top; default the middle).")
@click.option("--shadings", default=",".join(SHADING_NAMES), show_default=True, help="Comma list of modes.")
@click.option("--reference", type=BACKEND_CHOICE, default="truth", show_default=True,
              help="The reference curve's backend.")
@click.option("--no-reference", is_flag=True, help="Plot the modes only (a scene with no exact surface).")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True, help="PNG plot.")
@click.option("--csv", "csv_file", type=click.Path(dir_okay=False, path_type=Path), help="Also write the profile as CSV.")
@_set_option
def profile(scene_file, row, shadings, reference, no_reference, output, csv_file, sets):
    """Intensity along one image row per shading mode, with a reference: the Mach-band plot for any scene."""
    from .profile import row_profile, write_profile

    scene = _load(scene_file, sets)
    row = scene.camera.height // 2 if row is None else row
    data = row_profile(scene, row, shadings=_shading_list(shadings), reference=None if no_reference else reference)
    written = write_profile(data, output, csv_path=csv_file, title=f"{scene_file.name}, row {row}")
    click.echo("wrote " + ", ".join(str(p) for p in written.values()))


@main.command()
@click.argument("suites", nargs=-1, type=click.Path(path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("reports/latest"),
              show_default=True, help="Report folder (index.html, results.json, img/).")
@click.option("--json", "json_file", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the results JSON here.")
@click.option("--junit", "junit_file", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write JUnit XML here (one testcase per comparison: a renderer's CI reads it).")
@click.option("--jobs", type=click.IntRange(1, 64), default=1, show_default=True,
              help="Worker processes (each renders whole cases; not with --candidates).")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run the cases on a Dask cluster: tcp://host:port of a running dask scheduler, or local:N.")
@click.option("--only", metavar="PATTERN", multiple=True,
              help="Run only cases whose id, name or suite entry matches this glob (repeatable, or a comma "
                   "list: the union).")
@click.option("--stress/--no-stress", default=None,
              help="Include the numerical-stability study (default: with the whole suite, not with --only).")
@click.option("--candidates", type=click.Path(file_okay=False, path_type=Path), metavar="DIR",
              help="Judge another renderer's images DIR/<case>/<shading>.png (or .exr, .npy) against each "
                   "agreement case's references instead of phongref's own render (see export-suite; "
                   "runs in this process, without --jobs and the stress study).")
@click.option("--pack", type=click.Path(file_okay=False, path_type=Path), metavar="PACK",
              help="With --candidates: the cases of this reference pack (its index.json), each judged against "
                   "the pack's stored reference (no renderer needed; diagnosis where Dr.Jit is installed).")
@_no_cache_option
def validate(suites, out_dir, json_file, junit_file, jobs, scheduler, only, stress, candidates, pack, no_cache):
    """Run the validation suite (default: validation/suite.toml) and write the HTML report.

    Exit status: 0 when every comparison passes, 1 when any fails, 2 when any is an error (a
    missing, unreadable, wrong-size or non-finite image, a reference that could not render) or
    on usage or input errors — phongref compare exits the same on the same image.
    """
    from .cache import disabled

    with disabled(no_cache):
        _validate(suites, out_dir, json_file, junit_file, jobs, scheduler, only, stress, candidates, pack)


def _validate(suites, out_dir, json_file, junit_file, jobs, scheduler, only, stress, candidates, pack):
    import time

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .report import write_json, write_report
    from .verdict import STATUSES, exit_status

    only = only or None
    if candidates is not None:
        from .export import check_candidates

        check_candidates(candidates, pack)
    if pack is not None and candidates is None:
        raise SceneError("--pack", str(pack), "judges another renderer's images: give them with --candidates DIR")
    if candidates is not None:  # another renderer's images: checked here, one after another
        for flag, value, given in (("--jobs", jobs, jobs != 1), ("--scheduler", scheduler, scheduler),
                                   ("--stress", stress, stress)):
            if given:
                raise SceneError(flag, value, "applies to phongref's own cases; --candidates checks the images "
                                 "in this process (leave it out)")
    if pack is not None:
        from .export import load_pack

        if suites:
            raise SceneError("--pack", str(pack), "takes its cases from the pack's index.json; leave out the suite files")
        from .validate import choose

        all_cases = load_pack(pack)  # every case a candidate file may be meant for (--only or not)
        cases = choose(all_cases, only, f"case of the pack {pack}", SceneError("--pack", str(pack), "holds no cases"))
    else:
        from .validate import DEFAULT_SUITE, choose, load_suite

        all_cases = load_suite(suites or (DEFAULT_SUITE,))
        suite = ", ".join(str(s) for s in suites) or "the default suite"
        cases = choose(all_cases, only, "case", SceneError("suite", suite, "has no cases"))
    with_stress = candidates is None and bool(stress or (stress is None and only is None))
    if candidates is not None:
        from .export import agreement_cases, candidate_plan

        if pack is None:
            nothing = "agreement case (one that must match its references): nothing to check"
            judged = choose(agreement_cases(all_cases), only, nothing, SceneError("suite", suite, f"has no {nothing}"),
                            warn=False)  # the globs warned above where they match no case
            click.echo(candidate_plan(judged, candidates, suite_cases=cases))
            cases = judged  # what is run (and counted by the bar)
        else:
            click.echo(candidate_plan(cases, candidates, pack=pack))
    else:
        from .validate import plan

        click.echo(plan(cases, stress=with_stress, suites=suites or (DEFAULT_SUITE,)))
    t0 = time.perf_counter()
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, transient=True, disable=not sys.stderr.isatty()) as bar:
        task = bar.add_task("validating", total=len(cases))

        def progress(i, case):
            bar.update(task, description=case.id, completed=i)

        if candidates is not None:
            from .export import run_candidates

            results = run_candidates(cases, candidates, progress=progress, known=all_cases,
                                     diagnose=None if pack is not None else True)
        else:
            from .validate import run_suite

            results = run_suite(cases, jobs=jobs, scheduler=scheduler, keep_images=True, progress=progress)
    stress_data = None
    if with_stress:
        from .stress import run_stress

        from .cache import entry_key, load_entry, store_entry

        t_stress = time.perf_counter()
        key = entry_key("stress", {"quick": True}, code=("phongref.stress",))
        stress_data = load_entry("stress", key)
        if stress_data is None:
            stress_data = run_stress(quick=True)
            store_entry("stress", key, stress_data)
            click.echo(f"stress study: {time.perf_counter() - t_stress:.1f} s")
        else:
            click.echo("stress study: from the cache (phongref and its libraries unchanged)")
    seconds = time.perf_counter() - t0
    # the normal-vector study belongs to a run of phongref's whole suite, not to a filtered run or
    # to another renderer's images
    title = None if candidates is None else f"phongref check of the candidates in {candidates.name}"
    index = write_report(results, out_dir, seconds=seconds, stress=stress_data, title=title, cases=cases,
                         **({"normal_rows": []} if candidates is not None or only else {}))
    if json_file:
        write_json(results, json_file, seconds=seconds, stress=stress_data)
    if junit_file:
        from .report import write_junit

        write_junit(results, junit_file, name=title or "phongref validate", report=index)
    for r in results:
        if r.status == "pass":
            continue
        if candidates is not None:  # another renderer's image: its verdict names the known conventions
            click.echo(f"{r.id}: {r.verdict}")
        else:
            click.echo(f"{r.status.upper()} {r.id}: {'; '.join(r.failures)}")
    if candidates is not None and any(r.status == "fail" for r in results):
        from .export import NO_DIAGNOSIS, can_diagnose

        if not can_diagnose():
            click.echo(f"diagnosis: {NO_DIAGNOSIS}")
    statuses = [r.status for r in results]
    if stress_data is not None:
        click.echo(f"stress: {stress_data['nan_total']} NaN/Inf pixels in {stress_data['images']} images "
                   "(single and double precision)")
        if stress_data["nan_total"]:
            statuses.append("fail")
    if candidates is None:
        reused = sum("result" in r.from_cache for r in results)
        refs = sum("reference" in r.from_cache for r in results)
        tests = sum("test" in r.from_cache for r in results)
        click.echo(f"cache: {reused} of {len(results)} cases unchanged (reused); references from the cache "
                   f"{refs} of {len(results)}, images under test {tests} of {len(results)}")
    counts = ", ".join(f"{statuses[:len(results)].count(w)} {w}" for w in STATUSES)
    click.echo(f"{counts} in {seconds:.1f} s — report: {index}")
    sys.exit(exit_status(statuses))


def _scan_table(scan: dict) -> dict:
    """Print the scan case (:func:`phongref.bench.scan_first_image`) as one table; return it."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"scan case: {scan['triangles']} triangles, fresh process, import to first "
                        f"{scan['size']}² image "
                        f"(median of {scan['runs']}); seconds, peak RSS MiB; ratio = phongref / trimesh + pyrender "
                        "(targets: time ≤ 1.0, memory ≤ 1.5)")
    for col in ("file", "phongref", "import", "read", "checks", "assembly", "upload", "first frame", "peak",
                "trimesh+pyrender", "import", "load", "frame", "peak", "time ratio", "memory ratio"):
        table.add_column(col, justify="right")
    for r in scan["rows"]:
        p, a = r["phongref"], r["anchor"]
        table.add_row(f"{r['format']} {r['megabytes']:.1f} MB", f"{p['total_s']:.2f}", f"{p['import_s']:.2f}",
                      f"{p['read_s']:.2f}", f"{p['checks_s']:.2f}", f"{p['assembly_s']:.2f}", f"{p['upload_s']:.2f}",
                      f"{p['first_frame_s']:.2f}", f"{p['peak_rss_mib']:.0f}", f"{a['total_s']:.2f}",
                      f"{a['import_s']:.2f}", f"{a['load_s']:.2f}", f"{a['frame_s']:.2f}", f"{a['peak_rss_mib']:.0f}",
                      f"{r['time_ratio']:.2f}", f"{r['memory_ratio']:.2f}")
    Console(width=None if sys.stdout.isatty() else 220).print(table)
    return scan


@main.command()
@click.option("--quick", is_flag=True, help="A few minutes: the anchor grid with fewer runs, a smaller trade study.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("reports/bench"),
              show_default=True)
@click.option("--json", "json_file", type=click.Path(dir_okay=False, path_type=Path), help="Also write the JSON here.")
@click.option("--budget", help="Report the fastest setting meeting it, e.g. SSIM=0.99 or FLIP=0.05.")
@click.option("--runs", type=click.IntRange(1, 100), help="Warm frames per timing (default 3 quick, 7 full).")
@click.option("--scheduler", metavar="ADDRESS", help="Run the grid's cells on a Dask cluster: tcp://host:port or local:N.")
@click.option("--scan-triangles", type=click.IntRange(0), metavar="N",
              help="Triangles of the scan case (file to first image against trimesh + pyrender; default: "
                   "bench.SCAN_TRIANGLES, bench.SCAN_QUICK_TRIANGLES with --quick; 0 skips it).")
@click.option("--scan-only", is_flag=True, help="Run only the scan case.")
def bench(quick, out_dir, json_file, budget, runs, scheduler, scan_triangles, scan_only):
    """Measure the speed/accuracy trade and the speed grid against OpenGL and Mitsuba."""
    from rich.console import Console
    from rich.table import Table

    from . import bench as b
    from .backend import default_device
    from .report import save_json

    metric = b.parse_budget(budget) if budget else None
    runs = runs or (3 if quick else 7)
    console = Console(stderr=True)
    say = (lambda msg: console.log(msg)) if sys.stderr.isatty() else None
    data = {"quick": quick, "runs": runs, "device": default_device(), "machine": b.machine()}
    if scan_triangles is None:
        scan_triangles = b.SCAN_QUICK_TRIANGLES if quick else b.SCAN_TRIANGLES
    if scan_triangles:
        data["scan"] = _scan_table(b.scan_first_image(scan_triangles, runs=min(runs, 3), progress=say))
    if scan_only:
        index = b.write_bench_report(data, out_dir)
        if json_file:
            save_json(json_file, data)
        click.echo(f"report: {index}")
        return
    cells = b.anchor_grid(runs=runs, scheduler=scheduler, progress=say)
    data["grid"] = [c.as_json() for c in cells]
    lean = list(b.lean_anchors())
    table = Table(title="speed grid: warm frame (ms); ratio = prepared / faster lean anchor (target ≤ 0.3); "
                        "floor = the frame's lane operations on this machine's cores and SIMD width; "
                        "public = repeated render() / prepared (target ≤ 1.2)")
    for col in ("triangles", "pixels", "prepared", "public", *lean, "ratio", "floor", "floor/anchor", "public/prep",
                "kernels/frame",
                *(f"{r} (phongref)" for r in b.REFERENCE_COLUMNS)):
        table.add_column(col, justify="right")
    for c in cells:
        if c.error:
            table.add_row(str(c.triangles), f"{c.size}²", f"error: {c.error}")
            continue
        table.add_row(str(c.triangles), f"{c.size}²", f"{c.prepared_ms:.1f}", f"{c.public_ms:.1f}",
                      *(f"{c.lean_ms[n]:.1f}" + ("" if c.lean_ssim[n] >= b.LEAN_SSIM else " (SSIM!)") for n in lean),
                      f"{c.ratio:.2f}", f"{c.floor_ms:.2f}", f"{c.floor_ratio:.2f}", f"{c.public_ratio:.2f}",
                      str(c.kernels_per_frame),
                      *(f"{c.reference_ms[r]:.1f}" if r in c.reference_ms else "–" for r in b.REFERENCE_COLUMNS))
    Console(width=None if sys.stdout.isatty() else 200).print(table)
    data["startup"] = st = b.startup(runs=3 if quick else 5)
    click.echo(f"start-up: {st['command']}: {st['median_s']:.2f} s wall (median of {st['runs']} processes), "
               f"imports {st['imports_s']:.2f} s: " + ", ".join(f"{d['module']} {d['ms']:.0f} ms"
                                                              for d in st["slowest_imports"][:5]))
    data["compare_startup"] = cs = b.compare_startup(runs=3 if quick else 7)
    for row in cs["rows"]:
        click.echo(f"start-up: {cs['command']}{' with PYTHONDONTWRITEBYTECODE=1' if row['dont_write_bytecode'] else ''}: "
                   f"{row['cached_s']:.2f} s with the reference cached, {row['uncached_s']:.2f} s without "
                   f"(--no-cache), against a bare start of {row['bare_s']:.2f} s: {row['cached_ratio']:.2f}× and "
                   f"{row['uncached_ratio']:.2f}× (target ≤ 2; medians of {cs['runs']})")
    data["rebase"] = rb = b.rebase_cost(subdivisions=5 if quick else 7, runs=runs)
    click.echo(f"camera change, {rb['triangles']} triangles {rb['size']}², origin = camera: "
               f"{rb['camera_camera_change_ms']:.1f} ms (re-based positions) against {rb['camera_still_ms']:.1f} ms "
               f"without; origin = world: {rb['world_camera_change_ms']:.1f} / {rb['world_still_ms']:.1f} ms")
    if quick:
        data["trade"] = b.trade_study(subdivisions=(1, 2, 3, 4), ssaa=(1, 2), size=128, runs=runs, progress=say)
        data["scaling"] = b.scaling(subdivisions=(3, 5, 7), sizes=(256, 512, 1024), runs=runs, progress=say)
        data["memory"] = b.memory_probe(size=2048, ssaa=2, subdivisions=7)
    else:
        data["trade"] = b.trade_study(ssaa=(1, 2, 3), runs=runs, progress=say)
        data["scaling"] = b.scaling(runs=runs, progress=say)
        data["memory"] = b.memory_probe()
    if metric:
        data["budget"] = {"metric": metric[0], "bound": metric[1], "per_surface": {}}
        for surface in sorted({r["surface"] for r in data["trade"]}):
            best = b.fastest_within([r for r in data["trade"] if r["surface"] == surface], *metric)
            data["budget"]["per_surface"][surface] = best
            if best:
                click.echo(f"fastest under {budget} ({surface}): {best['backend']} {best['shading']} "
                           f"{best['triangles']} triangles ssaa {best['ssaa']} {best['precision']}: {best['ms']:.2f} ms "
                           f"(SSIM {best['ssim']:.4f}, FLIP {best['flip']:.4f})")
            else:
                click.echo(f"no setting meets {budget} ({surface})")
    index = b.write_bench_report(data, out_dir)
    if json_file:
        save_json(json_file, data)
    m = data["memory"]
    click.echo(f"memory: {m['size']}² ssaa {m['ssaa']}, {m['triangles']} triangles: peak RSS {m['peak_rss_mib']:.0f} MiB")
    click.echo(f"report: {index}")


def _list(kind=str):
    def parse(ctx, param, value):
        if value is None:
            return None
        items = [v.strip() for v in value.split(",") if v.strip()]
        try:
            return tuple(kind(v) for v in items)
        except ValueError:
            raise SceneError(f"--{param.name}", value, f"expected a comma-separated list of {kind.__name__} values") from None
    return parse


@main.command()
@click.argument("scene_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--budget", help="Report the fastest setting meeting it, e.g. SSIM=0.99, FLIP=0.05 or MAX_ABS=0.1.")
@click.option("--reference", type=_LiveChoice(_names("trade", "REFERENCES")), default="auto", show_default=True,
              help="truth: the exact surface (spheres, one torus); best: phongref's most accurate setting (a self-reference).")
@click.option("--shadings", callback=_list(), default=",".join(SHADING_NAMES), show_default=True)
@click.option("--ssaa", callback=_list(int), default="1,2", show_default=True)
@click.option("--precisions", callback=_list(), default=",".join(PRECISION_NAMES), show_default=True)
@click.option("--levels", type=click.IntRange(1, 12), default=3, show_default=True,
              help="Tessellation levels: the scene's own meshes, then coarser (generator parameters or decimation to ½, ¼, …).")
@click.option("--runs", type=click.IntRange(1, 100), default=3, show_default=True, help="Warm frames per timing.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("reports/trade"),
              show_default=True)
@click.option("--json", "json_file", type=click.Path(dir_okay=False, path_type=Path), help="Also write the JSON here.")
@click.option("--scheduler", metavar="ADDRESS", help="Measure the settings on a Dask cluster: tcp://host:port or local:N.")
def trade(scene_file, budget, reference, shadings, ssaa, precisions, levels, runs, out_dir, json_file, scheduler):
    """Measure the speed/accuracy trade for SCENE_FILE: every shading × SSAA × precision × tessellation level.

    Exit status: 0 done, 1 the budget's answer did not reproduce when re-rendered, 2 usage or input errors.
    """
    from rich.console import Console
    from rich.table import Table

    from .loader import load_scene
    from .bench import machine
    from .backend import default_device
    from .errors import CheckError
    from .report import save_json
    from .trade import trade as run_trade, trade_json, write_trade_report

    console = Console(stderr=True)
    say = (lambda msg: console.log(msg)) if sys.stderr.isatty() else None
    try:
        result = run_trade(load_scene(scene_file), budget=budget, reference=reference, shadings=shadings, ssaa=ssaa,
                           precisions=precisions, levels=levels, runs=runs, progress=say, scheduler=scheduler)
    except CheckError as exc:
        click.echo(f"phongref: check failed: {exc}", err=True)
        sys.exit(1)
    click.echo(f"reference: {result.reference['label']} — {result.reference['note']}")
    click.echo("levels: " + "; ".join(f"{lv['label']} ({lv['triangles']} triangles)" for lv in result.levels))
    table = Table(title="Pareto front: FLIP against warm frame time, and what the next point costs")
    for col in ("shading", "level", "triangles", "SSAA", "precision", "ms", "FLIP", "SSIM", "next: time ×", "FLIP ÷"):
        table.add_column(col, justify="right")
    for r, step in zip(result.front, result.steps):
        ratio = lambda v: "—" if step is None else ("∞" if v is None else f"{v:.2f}")  # noqa: E731
        table.add_row(r["shading"], r["level_label"], str(r["triangles"]), str(r["ssaa"]), r["precision"],
                      f"{r['ms']:.2f}", f"{r['flip']:.4f}", f"{r['ssim']:.4f}",
                      ratio(step and step["time_ratio"]), ratio(step and step["error_ratio"]))
    Console(width=None if sys.stdout.isatty() else 160).print(table)
    if result.budget:
        a = result.answer
        if a:
            click.echo(f"fastest under {budget}: {a['shading']}, {a['level_label']} ({a['triangles']} triangles), "
                       f"SSAA {a['ssaa']}, {a['precision']}: {a['ms']:.2f} ms (SSIM {a['ssim']:.4f}, FLIP {a['flip']:.4f}); "
                       f"re-rendered and re-measured: differs by {result.check['max_difference']:.1e}")
        else:
            click.echo(f"no setting meets {budget}")
    info = {**machine(), "device": default_device()}
    index = write_trade_report(result, out_dir, machine=info)
    if json_file:
        save_json(json_file, trade_json(result, info))
    click.echo(f"report: {index}")


class _VocabularyCommand(click.Command):
    """A command whose help ends with the conventions table (read from its rows when help is shown)."""

    def format_epilog(self, ctx, formatter):
        from .comparison.conventions import CONVENTIONS

        with formatter.section("Conventions the diagnosis names (id: what the candidate did; what states it)"):
            formatter.write_dl([(c.id, f"{c.meaning}; {c.states}") for c in CONVENTIONS])


@main.command(cls=_VocabularyCommand)
@click.argument("scene_file", type=click.Path(path_type=Path))  # a folder, JSON, an image: the loader says so
@click.argument("image", type=click.Path(path_type=Path))
@click.option("--reference", type=_LiveChoice(_names("comparison", "REFERENCES")), default="raster",
              show_default=True, help="The backend that renders the reference.")
@click.option("--encoding", default="auto", show_default=True, metavar="auto|linear|srgb|'gamma G'",
              help="How IMAGE's values are encoded (auto: a PNG's sRGB/gAMA tags, untagged PNG = sRGB; EXR, .npy linear).")
@click.option("--threshold", "thresholds", multiple=True, metavar="METRIC=VALUE", cls=_LiveHelp,
              help_from=_threshold_help)
@click.option("--diagnose/--no-diagnose", default=None,
              help="Try the known conventions (below) and rank them (default: when IMAGE fails).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Write the HTML report here (a failing comparison is diagnosed in it).")
@click.option("--json", "json_file", type=click.Path(dir_okay=False, path_type=Path), help="Write the comparison JSON here.")
@click.option("--snap-bits", type=int, default=None, metavar="BITS", cls=_LiveHelp, help_from=_snap_bits_help)
@_set_option
@_no_cache_option
def compare(scene_file, image, reference, encoding, thresholds, diagnose, out_dir, json_file, snap_bits, sets, no_cache):
    """Compare IMAGE from another renderer with phongref's reference of SCENE_FILE.

    Exit status: 0 when IMAGE meets the thresholds, 1 when not, 2 on bad input. A failing IMAGE
    is diagnosed unless --no-diagnose; the last line is the verdict.
    """
    from .cache import disabled

    with disabled(no_cache):
        _compare(scene_file, image, reference, encoding, thresholds, diagnose, out_dir, json_file, sets, snap_bits)


def _compare(scene_file, image, reference, encoding, thresholds, diagnose, out_dir, json_file, sets, snap_bits):
    import time

    from .comparison import BY_ID, UNREPRODUCIBLE, compare_image, entry_head, thresholds_with
    from .metrics import percent, without_flip

    t0 = time.perf_counter()
    scene = _load(scene_file, sets)
    encoding = encoding.strip().lower()
    bounds = thresholds_with(thresholds)
    # FLIP only where it is judged, recorded or reported (it costs as much as the rest)
    with without_flip(not (json_file or out_dir or "flip" in bounds)):
        c = compare_image(scene, image, reference=reference, thresholds=bounds, diagnose=bool(diagnose),
                          encoding=encoding, sets=sets, scene_file=scene_file,
                          **({} if snap_bits is None else {"snap_bits": snap_bits}),
                          profile=click.get_current_context().meta.get("phongref.profile"))
        if diagnose is None and not c.passed:
            c = c.with_diagnosis(scene)
    cached = c.reference_from_cache
    m = c.metrics
    click.echo(f"{c.image} ({c.encoding}{f', {c.bits}-bit' if c.bits else ''}) against {reference}"
               f"{' (from the cache)' if cached else ''}: "
               + ", ".join(f"{k} {m[k]:.4f}" for k in ("ssim", "psnr", "flip", "max_abs", "within_1lsb",
                                                       "within_1lsb_interior", "iou", "within_1lsb_silhouette")
                                                       if m.get(k) is not None))
    for d in c.diagnosis:
        click.echo(f"  {entry_head(d.causes, d.explains, d.detail)} (SSIM {d.metrics['ssim']:.4f}, "
                   f"{percent(d.metrics['within_1lsb_interior'])} % of the interior within one code, "
                   f"removes {percent(d.explained)} % of the squared difference)")
        if d.explains and d.reproduce:
            click.echo(f"    to check everything else under these conventions: {d.command_line or _join(d.reproduce)}")
        for cause in (x for x in d.causes if x in UNREPRODUCIBLE) if d.explains else ():
            click.echo(f"    {cause}: no scene option reproduces it (correct it {BY_ID[cause].correct_where})")
    if c.diagnosed and not any(d.explains for d in c.diagnosis) and not c.passed:
        click.echo(f"  no known convention explains it: {c.tried.sentence(triples_shown=TRIPLES_SHOWN)}"
                   + (" (--json lists every triple)" if len(c.tried.triples) > TRIPLES_SHOWN else ""))
    elif c.diagnosed and not c.diagnosis:
        click.echo("  diagnosis: nothing to explain (the image passes)")
    if json_file:
        from .report import save_json

        save_json(json_file, c.as_json())
    if out_dir is not None:
        from .report import write_report

        record = c.case_result(shading=scene.render.shading, seconds=time.perf_counter() - t0)
        record.from_cache = ["reference"] if cached else []
        index = write_report([record],
                             out_dir, seconds=time.perf_counter() - t0, normal_rows=[],
                             title=f"phongref comparison of {c.image}")
        click.echo(f"report: {index}")
    click.echo(c.verdict)
    sys.exit(0 if c.passed else 1)


def _join(tokens) -> str:
    import shlex

    return shlex.join(tokens)


@main.command("profile-show")
@click.argument("name")
def profile_show(name):
    """List the conventions of profile NAME (gl-fixed, vtk, three): each option, its value, what the renderer does."""
    from .profiles import get_profile, profile_rows

    p = get_profile(name, "profile")
    click.echo(f"profile {p.name}: {p.renderer} (`--profile {p.name}`, or [render] profile = \"{p.name}\")")
    rows = profile_rows(name)
    width = max(len(r[0]) for r in rows)
    vwidth = max(len(r[1]) for r in rows)
    for option, value, note in rows:
        click.echo(f"  {option:<{width}}  {value:<{vwidth}}  {note}")


@main.command("export-suite")
@click.argument("out_dir", type=click.Path(file_okay=False, path_type=Path))
@click.argument("suites", nargs=-1, type=click.Path(path_type=Path))
@click.option("--only", metavar="PATTERN", multiple=True,
              help="Export only cases whose id, name or suite entry matches this glob (repeatable, or a comma "
                   "list: the union).")
def export_suite(out_dir, suites, only):
    """Write the reference pack of the suite's agreement cases into OUT_DIR (see its README.md)."""
    from .export import export_suite as export
    from .export import pack_summary

    progress = (lambda i, n, what: click.echo(f"[{i + 1}/{n}] {what}", err=True)) if sys.stderr.isatty() else None
    index = export(out_dir, suites or None, only=only or None, progress=progress)
    click.echo(f"wrote {pack_summary(index)}")


@main.command("env")
@click.option("--json", "as_json", is_flag=True, help="Print the record as JSON (as the validation JSON holds it).")
@click.option("--no-gl", is_flag=True, help="Leave out Mesa's GL strings (they take a child process, about a second).")
def env(as_json, no_gl):
    """What draws and judges here: phongref, Dr.Jit, Mitsuba, pyrender, PyOpenGL, numpy, scikit-image,
    Mesa's GL renderer and version (as OSMesa reports them), Python and the platform; and whether the
    installed versions are the pinned ones."""
    import json

    from .environment import describe, pin_mismatches, text

    record = describe(gl=not no_gl)
    drift = pin_mismatches()
    if as_json:
        click.echo(json.dumps(dict(record, pin_mismatches=drift), indent=1))
        return
    click.echo(text(record))
    click.echo("pins: " + ("the installed versions are the pinned ones" if not drift
                           else f"{len(drift)} differ from their pins: " + "; ".join(drift)))


@main.group(invoke_without_command=True)
@click.pass_context
def cache(ctx):
    """The reference cache: rendered references and measured cases, reused while nothing they depend on changes."""
    if ctx.invoked_subcommand is None:  # `phongref cache` alone: what it offers, not a usage error
        click.echo(ctx.get_help())


@cache.command("info")
def cache_info():
    """Where the cache is, what it holds, and its size bound ($PHONGREF_CACHE_SIZE)."""
    from .cache import info

    i = info()
    entries = ", ".join(f"{kind} {n}" for kind, n in i["entries"].items()) or "nothing"
    click.echo(f"{i['directory']}: entries by kind: {entries}; {i['bytes'] / 2**20:.1f} MiB of "
               f"{i['bound'] / 2**20:.0f} MiB")


@cache.command("clear")
def cache_clear():
    """Delete every entry of the cache."""
    from .cache import clear, directory

    click.echo(f"removed {clear()} files from {directory()}")
