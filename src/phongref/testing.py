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

import shlex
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
    a = np.asarray(image)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise SceneError(f"render({case.id})", f"shape {a.shape}", "expected an [H, W, 3] image or the path of a file")
    dst = folder / f"{case.shading}.npy"
    np.save(dst, a)
    return dst


def _message(result, report: Path | None, scene_file: Path, image: Path) -> str:
    from .report import command_path

    lines = [f"{result.id}: {result.verdict}"]
    lines += [f"  {f}" for f in result.failures if f not in (result.verdict or "")]
    for d in result.diagnosis[:5]:
        detail = f" ({d['detail']})" if d.get("detail") else ""
        said = "explains" if d["explains"] else "does not explain"
        again = ("; to check everything else under these conventions: " + shlex.join(
            ["phongref", "compare", command_path(scene_file), command_path(image), *d["reproduce"]])
            if d["explains"] and d.get("reproduce") else "")
        lines.append(f"  {' + '.join(d['causes'])}{detail}: {said}{again}")
    if result.status == "fail" and not result.diagnosis:
        lines.append("  " + (NO_DIAGNOSIS if not can_diagnose() else "diagnosis: no known mistake explains it"))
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

    out = Path(out)
    path = _candidate(case, render(case.folder), out)
    result = run_candidate(case, out / "candidates", encoding=encoding, path=path, diagnose=diagnose)
    if result.status == "pass":
        return result
    index = None
    if report:
        index = write_report([result], out / "report" / case.name / case.shading, seconds=result.seconds,
                             normal_rows=[], title=f"phongref check of {case.id}", cases=[case],
                             candidates=out / "candidates")
    raise CaseFailed(_message(result, index, case.scene_file, path), result, index)


def check_pack(pack: str | Path, render, *, only=None, report: str | Path | None = None, encoding: str = "auto",
               diagnose: bool | None = None):
    """A pytest test function parametrized over the cases of ``pack`` (module docstring).

    Assign it to a ``test_`` name in a test module. ``report``: the folder for failing cases'
    reports (default: each test's ``tmp_path``); ``only``: globs of case ids or names.
    """
    import pytest

    cases = pack_cases(pack, only=only)

    @pytest.mark.parametrize("pack_case", cases, ids=[c.id for c in cases])
    def test_pack_case(pack_case, tmp_path):
        out = tmp_path if report is None else Path(report)
        check_case(pack_case, render, out=out, encoding=encoding, diagnose=diagnose)

    return test_pack_case


# ---- the vocabulary's mistakes, made on a pack case ----------------------------------------------

def _stored(path: Path, image, encoding: str, transform=None) -> Path:
    """``image`` (linear) written as an 8-bit PNG with ``encoding`` — untagged where the mistake is
    the encoding (the file then reads as sRGB), tagged otherwise — after ``transform``."""
    from .imageio import encode, save_png

    path = Path(path)
    img = np.asarray(image) if transform is None else transform(np.asarray(image))
    if encoding == "srgb":
        return save_png(img, path)
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.round(encode(img, encoding) * 255).astype(np.uint8)).save(path)
    return path


def _inverted(scene):
    """Every object's normals inverted (the clockwise cross product: faces reversed, their normals
    negated), drawn without culling so the same triangles show."""
    from dataclasses import replace

    from .geometry import object_mesh
    from .meshes import Mesh

    def flip(i, o):
        m = object_mesh(o, scene.base_dir, f"objects[{i}]")
        N = None if m.normals is None else -m.normals
        return replace(o, mesh=Mesh(m.vertices, m.faces[:, [0, 2, 1]], N, None, "inverted", m.face_polygon,
                                    m.materials, m.face_material), orient="keep",
                       normals="file" if N is not None else o.normals)

    return replace(scene, objects=tuple(flip(i, o) for i, o in enumerate(scene.objects))).with_render(cull="none")


def mistaken(mistake: str, scene):
    """How a renderer making ``mistake`` (an id of :data:`phongref.comparison.DIAGNOSES`) renders and
    stores ``scene``: ``(changed scene or None for the scene itself, store(path, linear image) → path)``,
    or None where the scene gives that mistake nothing to change (Blinn asked for, so no
    ``blinn_vs_phong``; no point light, so no ``inverse_square_falloff``; ...)."""
    from dataclasses import replace

    r = scene.render
    png = lambda enc="srgb", t=None: (lambda path, image: _stored(path, image, enc, t))  # noqa: E731
    render_change = {
        "half_pixel_offset": ({"pixel_offset": 0.0}, r.pixel_offset == 0.5),
        "blinn_vs_phong": ({"specular": "blinn"}, r.specular == "phong"),
        "phong_vs_blinn": ({"specular": "phong"}, r.specular == "blinn"),
        "missing_highlight_guard": ({"highlight_guard": False}, r.highlight_guard),
        "not_renormalized": ({"renormalize": False}, r.renormalize and r.shading == "phong"),
        "gouraud_for_phong": ({"shading": "gouraud"}, r.shading == "phong"),
        "phong_for_gouraud": ({"shading": "phong"}, r.shading == "gouraud"),
        "flat_at_vertex": ({"flat_at": "last"}, r.shading == "flat" and r.flat_at == "centroid"),
        "flat_per_fragment": ({"flat_at": "fragment"}, r.shading == "flat" and r.flat_at != "fragment"),
        "two_sided_lighting": ({"two_sided": True}, r.cull == "none" and not r.two_sided),
        "one_sided_lighting": ({"two_sided": False}, r.cull == "none" and r.two_sided),
        "local_viewer": ({"viewer": "local"}, not scene.local_viewer),
        "infinite_viewer": ({"viewer": "infinite"}, scene.local_viewer),
        "normalized_specular": ({"specular_normalization": "energy"}, r.specular_normalization == "none"),
        "flat_for_smooth": ({"shading": "flat"}, r.shading != "flat"),
        "smooth_for_flat": ({"shading": "phong"}, r.shading == "flat"),
        "supersampled": ({"ssaa": 3}, r.ssaa < 3),
    }
    if mistake in render_change:
        change, applies = render_change[mistake]
        return (scene.with_render(**change), png()) if applies else None
    if mistake == "srgb_vs_linear":
        return None, png("linear")
    if mistake == "gamma_2_2":
        return None, png("gamma 2.2")
    if mistake == "flipped_vertically":
        return None, png(t=lambda a: a[::-1])
    if mistake == "bgr_order":
        return None, png(t=lambda a: a[..., ::-1])
    if mistake == "inverted_normals":
        return _inverted(scene), png()
    if mistake == "inverse_square_falloff":
        if not any(L.kind == "point" and L.falloff == "none" for L in scene.lights):
            return None
        return replace(scene, lights=tuple(replace(L, falloff="inverse_square") if L.kind == "point" else L
                                           for L in scene.lights)), png()
    if mistake == "other_normal_weighting":
        if r.shading == "flat":
            return None
        return replace(scene, objects=tuple(replace(o, normals="uniform") for o in scene.objects)), png()
    # any other id: its row of the conventions table (the variant that makes it on purpose, where it applies)
    from .comparison.conventions import BY_ID, facts

    row = BY_ID.get(mistake)
    if row is None:
        raise SceneError("mistake", mistake, "not an id of the diagnosis vocabulary")
    variants = row.tries(facts(scene))
    if not variants:
        return None
    if row.makes is not None:
        return row.makes(scene), png()
    v = next((v for v in variants if v.detail == row.made), variants[0])
    return (v.scene(scene), png()) if v.scene is not None else None


def catches(cases, mistakes=None, *, out: str | Path, progress=None) -> dict:
    """Which pack cases catch which mistakes: ``{id: [case ids whose default verdict fails it]}``
    (every applicable case tried; ``mistakes`` default: the whole vocabulary), and
    ``{id: number of cases tried}`` under the key ``"tried"``."""
    import warnings

    from .backends import render
    from .comparison import DIAGNOSES
    from .errors import SceneWarning
    from .loader import load_scene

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
            with warnings.catch_warnings():  # a mistaken scene may warn about itself (an inverted winding)
                warnings.simplefilter("ignore", SceneWarning)
                image = np.load(case.folder / "reference.npy") if changed is None else render(changed)
            path = store(out / m / case.name / f"{case.shading}.png", image)
            result = run_candidate(case, out / m, path=path, diagnose=False, keep_images=False)
            tried[m] += 1
            if result.status != "pass":
                caught[m].append(case.id)
        if progress is not None:
            progress(i, case)
    return {**caught, "tried": tried}
