"""Verdicts: which way each metric must go, what a case is for, and whether measurements pass.

Contract
--------
:func:`judge` takes measured metrics and a threshold table and returns the failed
conditions, one line each (empty: it passes); a comparison whose images cover less than
:data:`MIN_COVERAGE` of the pixels fails as blank. A bound is a number (its direction from
:data:`MINIMA` / :data:`MAXIMA`) or ``{min = x}`` / ``{max = y}``. :data:`KINDS` are what a
suite case is for; :func:`verdict_line` says another renderer's verdict in one line, and
:func:`recheck_command` the ``phongref compare`` command that checks it under a diagnosis's
conventions (:meth:`phongref.comparison.Diagnosis.with_command` puts it in the entry where a
comparison or a candidate is run; the CLI, the report and ``phongref.testing`` print it). Plain data
and pure functions: the suite (:mod:`phongref.validate`),
the report, ``phongref compare`` and the exports judge with the same rules, and none of
them needs another for it. :func:`set_flags` spells the ``--set PATH=VALUE`` tokens of such
commands (a convention's reproduce flags, a suite case's overrides on the report's cards), and
:func:`case_words` how a command names a case's scene (:func:`command_path`, then those tokens).
"""

from __future__ import annotations

import shlex
from pathlib import Path

__all__ = ["judge", "verdict_line", "status", "exit_status", "MIN_COVERAGE", "MINIMA", "MAXIMA", "KINDS", "STATUSES", "recheck_command",
           "set_flags", "command_path", "case_words"]

#: Both images of a comparison must cover at least this fraction of pixels (blank never passes).
MIN_COVERAGE = 0.005
#: Metrics whose bound is a minimum (higher is better).
MINIMA = ("ssim", "psnr", "within_1lsb", "within_1lsb_interior", "iou", "within_1lsb_silhouette")
#: Metrics whose bound is a maximum (lower is better).
MAXIMA = ("flip", "max_abs", "mean_abs")
#: What a case is for: ``agreement`` must match its reference, ``demonstration`` must visibly differ
#: (one of the seed's problems, shown), ``accuracy`` measures the distance to the exact surface (floors only).
KINDS = ("agreement", "demonstration", "accuracy")
#: A comparison's outcome, in these words everywhere (CLI, JSON, report and its filter): ``pass``;
#: ``fail`` (measured, a bound missed); ``error`` (nothing judged: a missing, unreadable, wrong-size or
#: non-finite image, a reference that failed to render).
STATUSES = ("pass", "fail", "error")


def judge(metrics: dict, threshold: dict) -> list[str]:
    """The failed conditions (empty when the case passes), blank images included."""
    failures = []
    if metrics.get("coverage", 1.0) < MIN_COVERAGE or metrics.get("coverage_test", 1.0) < MIN_COVERAGE:
        failures.append(f"blank: coverage {metrics.get('coverage_test', 0):.4f} / {metrics.get('coverage', 0):.4f} "
                        f"below {MIN_COVERAGE}")
    for metric, bound in threshold.items():
        value = metrics.get(metric)
        if value is None:
            failures.append(f"{metric} not measured")
            continue
        lo = bound.get("min") if isinstance(bound, dict) else (bound if metric in MINIMA else None)
        hi = bound.get("max") if isinstance(bound, dict) else (bound if metric in MAXIMA else None)
        if lo is not None and not value >= lo:
            failures.append(f"{metric} = {value:.6g} < {lo:g}")
        if hi is not None and not value <= hi:
            failures.append(f"{metric} = {value:.6g} > {hi:g}")
    return failures


def verdict_line(failures, diagnosis, *, under=()) -> str:
    """The verdict line of another renderer's image from its failed conditions and its diagnosis
    (:class:`~phongref.comparison.Diagnosis` entries or their JSON, best first): ``PASS``;
    ``FAIL: differs by known conventions: a + b (the failed conditions)`` when an entry explains
    the difference (``FAIL: differs by the conventions of RENDERER (--profile NAME) (…)`` when that
    entry is a named profile's, ``RENDERER + ID (--profile NAME --set …)`` with a shading row); else ``FAIL: `` and the failed conditions. ``under``: the compare flags
    that changed the scene or the file's reading, said after ``PASS`` / ``FAIL`` (a pass
    under the candidate's own conventions is not a pass of the scene as written)."""
    said = f" under {' '.join(under)}" if under else ""
    if not failures:
        return "PASS" + said
    first = next((d for d in diagnosis if (d["explains"] if isinstance(d, dict) else d.explains)), None)
    if first is None:
        return f"FAIL{said}: " + "; ".join(failures)
    profile = first.get("profile", "") if isinstance(first, dict) else first.profile
    causes = first["causes"] if isinstance(first, dict) else first.causes
    if profile:
        from .profiles import PROFILES

        also = "".join(f" + {c}" for c in causes[1:])  # a shading mode beside the profile's conventions
        flags = shlex.join(first["reproduce"] if isinstance(first, dict) else first.reproduce)
        return (f"FAIL{said}: differs by the conventions of {PROFILES[profile].renderer}{also} ({flags}) "
                f"({'; '.join(failures)})")
    return f"FAIL{said}: differs by known conventions: {' + '.join(causes)} ({'; '.join(failures)})"


def status(passed: bool, error) -> str:
    """The :data:`STATUSES` word of one comparison: ``error`` when it has one, else pass or fail."""
    return "error" if error else ("pass" if passed else "fail")


def exit_status(statuses) -> int:
    """The command line's exit status for these outcomes: 2 when any is an ``error`` (bad or missing
    input: ``phongref compare`` exits 2 on the same image), else 1 when any is a ``fail``, else 0."""
    statuses = set(statuses)
    return 2 if "error" in statuses else (1 if "fail" in statuses else 0)


def set_flags(changes: dict) -> tuple[str, ...]:
    """The ``phongref compare`` argv tokens ``--set PATH=VALUE`` that make ``changes`` (dotted path →
    value), each value spelled as the CLI reads it (:func:`phongref.scene.toml_text`, a plain word bare)."""
    from .scene import toml_text

    return tuple(t for k, v in changes.items() for t in ("--set", f"{k}={toml_text(v, bare=True)}"))


def command_path(path) -> str:
    """``path`` as a command names it: relative to the current folder where it lies inside it."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path.resolve())


def case_words(case) -> tuple[str, tuple[str, ...]]:
    """How a command names ``case``'s scene (a suite case or a pack's; anything with ``scene_file`` and
    ``scene_overrides()``): its scene file (:func:`command_path`) and the ``--set`` tokens of its
    overrides and shading (:func:`set_flags`; none for a pack's case, whose scene file is its scene)."""
    return command_path(case.scene_file), set_flags(case.scene_overrides())


def recheck_command(command, reproduce) -> tuple[str, ...]:
    """``command`` (a ``phongref compare`` argv: program, subcommand, scene, image, then flag–value
    pairs) with the flag–value pairs of ``reproduce`` put in: an ``--encoding`` replaces the
    command's, a ``--set PATH=VALUE`` replaces one of the same PATH, anything else is added."""
    head, flags = list(command[:4]), list(zip(command[4::2], command[5::2]))
    for flag, value in zip(reproduce[::2], reproduce[1::2]):
        if flag == "--encoding":
            flags = [(f, v) for f, v in flags if f != "--encoding"]
        elif flag == "--set":
            path = value.partition("=")[0].strip()
            flags = [(f, v) for f, v in flags if not (f == "--set" and v.partition("=")[0].strip() == path)]
        flags.append((flag, value))
    return tuple(head + [t for pair in flags for t in pair])
