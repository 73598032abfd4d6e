"""The reference pack as a pytest suite for a renderer that is not phongref.

Contract
--------
:func:`check_pack` turns a reference pack (``phongref export-suite PACK``) and a render function
into one pytest test per pack case::

    from phongref.testing import check_pack
    from myrenderer import render       # render(folder) -> [H, W, 3] image, or the path of a file it wrote

    test_pack = check_pack("reference-pack", render, report="pack-report")

``render`` gets the case's folder (``scene.json``, the OBJ files, ``scene.toml``) and returns
the image: an array (float values linear; uint8 / uint16 codes sRGB, as an untagged PNG) or the
path of a PNG / EXR / ``.npy`` file it wrote (read by its tags). Each test judges that image
against the folder's stored reference under the pack's thresholds (:func:`check_case`; numpy
and the image readers only, the verdict of ``phongref validate --candidates DIR --pack PACK``).
A test that does not pass fails with the verdict line, the failed bounds and the diagnosis (where
the full install, with Dr.Jit, can give one), and writes the comparison's HTML report.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from .errors import SceneError
from .export import NO_DIAGNOSIS, PackCase, can_diagnose, load_pack, run_candidate

__all__ = ["check_pack", "check_case", "pack_cases", "mistaken", "catches", "CaseFailed"]


class CaseFailed(AssertionError):
    """A pack case's image did not pass: the message holds the verdict, the bounds and the diagnosis.

    ``result`` is the :class:`~phongref.validate.CaseResult`; ``report`` the HTML report written, if any.
    """

    def __init__(self, message: str, result, report: Path | None):
        super().__init__(message)
        self.result = result
        self.report = report


def pack_cases(pack: str | Path, *, only=None) -> list[PackCase]:
    """The cases of ``pack`` (its ``index.json``), those matching the globs ``only``."""
    return load_pack(pack, only=only)


def _without_frames(call, *args, **kwargs):
    """``call(*args, **kwargs)``, its SceneError raised again from here with no traceback of
    phongref's: pytest (which hides this frame and its callers') shows the test's line and the error."""
    __tracebackhide__ = True
    try:
        return call(*args, **kwargs)
    except SceneError as e:
        raise e.with_traceback(None) from None


def _candidate(case: PackCase, image, out: Path) -> Path:
    """The rendered image as a candidate file ``out/candidates/<case>/<shading>.<suffix>``."""
    folder = out / "candidates" / case.name
    folder.mkdir(parents=True, exist_ok=True)
    if isinstance(image, (str, Path)):
        src = Path(image)
        if not src.is_file():
            raise SceneError(f"render({case.id})", str(src), "returned a path that is no file")
        dst = folder / f"{case.shading}{src.suffix.lower()}"
        if src.resolve() != dst.resolve():
            shutil.copyfile(src, dst)
        return dst
    a = None if image is None else np.asarray(image)  # an array, a PIL image, nested lists
    if a is None or a.dtype.kind not in "buif":
        raise SceneError(f"render({case.id})", image, "returned no image: expected an [H, W, 3] array or the path "
                         "of a file it wrote")
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise SceneError(f"render({case.id})", f"shape {a.shape}", "expected an [H, W, 3] image or the path of a file")
    if a.dtype.kind in "iu" and a.dtype not in (np.uint8, np.uint16):  # codes of no stated depth (nested ints: int64)
        raise SceneError(f"render({case.id})", f"dtype {a.dtype}", "expected float values or uint8 / uint16 codes "
                         "(np.asarray(image, np.uint8) for 8-bit codes)")
    dst = folder / f"{case.shading}.npy"
    np.save(dst, a)
    return dst


def _message(result, report: Path | None, diagnosed: bool = True) -> str:
    from .comparison import entry_head

    lines = [f"{result.id}: {result.verdict}"]
    lines += [f"  {f}" for f in result.failures if f not in (result.verdict or "")]
    for d in result.diagnosis[:5]:
        again = ("; to check everything else under these conventions: " + d["command_line"]
                 if d["explains"] and d.get("command_line") else "")
        lines.append(f"  {entry_head(d['causes'], d['explains'], d.get('detail') or '')}{again}")
    if result.status != "fail" or not diagnosed:  # an error, or diagnose=False: nothing was tried
        pass
    elif not can_diagnose():  # the light install: the image's own conventions only
        lines.append("  diagnosis: " + NO_DIAGNOSIS)
    elif not result.diagnosis:
        lines.append("  diagnosis: no known mistake explains it")
    if report is not None:
        lines.append(f"  report: {report}")
    return "\n".join(lines)


def check_case(case: PackCase, render, *, out: str | Path, encoding: str = "auto", diagnose: bool | None = None,
               report: bool = True):
    """Render one pack case with ``render`` and judge it; the :class:`~phongref.validate.CaseResult`.

    Raises :class:`CaseFailed` (an ``AssertionError``: pytest shows its message) when the image
    does not pass, after writing the comparison's report into ``out/report`` (``report``).
    """
    from .report import write_report

    __tracebackhide__ = True  # pytest: the failure is the message, not phongref's frames
    out = Path(out)
    image = render(case.folder)  # (an error inside render is the renderer's, with its own traceback)
    path = _without_frames(_candidate, case, image, out)  # render returned no image: that line
    result = run_candidate(case, out / "candidates", encoding=encoding, path=path, diagnose=diagnose)
    folder = out / "report" / case.name / case.shading
    if result.status == "pass":
        if folder.is_dir():  # an earlier failure's report: the case passes now
            shutil.rmtree(folder)
        return result
    index = None
    if report:
        index = write_report([result], folder, seconds=result.seconds,
                             normal_rows=[], title=f"phongref check of {case.id}", cases=[case])
    raise CaseFailed(_message(result, index, diagnose is not False), result, index)


def check_pack(pack: str | Path, render, *, only=None, report: str | Path | None = None, encoding: str = "auto",
               diagnose: bool | None = None):
    """A pytest test function parametrized over the cases of ``pack`` (module docstring).

    Assign it to a ``test_`` name in a test module. ``pack``: the pack's folder; a relative one is
    found beside the calling test file first, else in the working folder. ``report``: the folder for
    failing cases' reports (default: each test's ``tmp_path``; a case that passes again has its old
    report removed); ``only``: globs of case ids, names or suite entries.
    """
    import inspect

    import pytest

    pack = Path(pack)
    if not pack.is_absolute():  # relative to the test file that calls check_pack, where it is there
        beside = Path(inspect.currentframe().f_back.f_code.co_filename).resolve().parent / pack
        pack = beside if beside.exists() or not pack.exists() else pack
    __tracebackhide__ = True
    cases = _without_frames(load_pack, pack, only=only, field="check_pack(pack)")  # at collection too

    @pytest.mark.parametrize("pack_case", cases, ids=[c.id for c in cases])
    def test_pack_case(pack_case, tmp_path):
        __tracebackhide__ = True
        out = tmp_path if report is None else Path(report)
        check_case(pack_case, render, out=out, encoding=encoding, diagnose=diagnose)

    return test_pack_case


# ---- the vocabulary's mistakes, made on a pack case ----------------------------------------------

def mistaken(mistake: str, scene):
    """How a renderer making ``mistake`` (an id of :data:`phongref.comparison.DIAGNOSES`) renders and
    stores ``scene``: ``(changed scene or None for the scene itself, store(path, linear image) → path)``,
    or None where the scene gives that mistake nothing to change (Blinn asked for, so no
    ``blinn_vs_phong``; no point light, so no ``inverse_square_falloff``; ...).

    Read from the mistake's row of the conventions table, as :mod:`phongref.mistakes` makes it on its
    demo scenes: the scene is :meth:`Convention.mistake <phongref.comparison.Convention.mistake>`'s, the
    store the row's ``stores`` (an image mistake: the scene itself, stored the wrong way), else a
    tagged sRGB PNG.
    """
    from .comparison.conventions import BY_ID
    from .mistakes import tagged_png

    row = BY_ID.get(mistake)
    if row is None:
        raise SceneError("mistake", mistake, "not an id of the diagnosis vocabulary")
    changed = row.mistake(scene)
    if changed is None:
        return None
    return (None, row.stores) if row.stores is not None else (changed, tagged_png)


def catches(cases, mistakes=None, *, out: str | Path, progress=None) -> dict:
    """Which pack cases catch which mistakes: ``{id: [case ids whose default verdict fails it]}``
    (every applicable case tried; ``mistakes`` default: the whole vocabulary), and
    ``{id: number of cases tried}`` under the key ``"tried"``."""
    from .comparison import DIAGNOSES
    from .loader import load_scene
    from .mistakes import render_mistaken

    out = Path(out)
    caught = {m: [] for m in (mistakes or DIAGNOSES)}
    tried = {m: 0 for m in caught}
    for i, case in enumerate(cases):
        scene = load_scene(case.scene_file)
        for m in caught:
            made = mistaken(m, scene)
            if made is None:
                continue
            changed, store = made
            image = np.load(case.folder / "reference.npy") if changed is None else render_mistaken(changed)
            path = store(out / m / case.name / f"{case.shading}.png", image)
            result = run_candidate(case, out / m, path=path, diagnose=False, keep_images=False)
            tried[m] += 1
            if result.status != "pass":
                caught[m].append(case.id)
        if progress is not None:
            progress(i, case)
    return {**caught, "tried": tried}
