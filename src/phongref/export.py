"""The reference pack for renderers outside Python, and checking their images against the suite.

:func:`export_suite` writes, for every agreement case of a suite (:func:`agreement_cases`)
and each of its shading modes, ``DIR/<case>/<shading>/`` with

- ``scene.toml`` — the scene, meshes replaced by the OBJ files (world space, ``normals = "file"``);
- ``object-<i>.obj`` and ``materials.mtl`` — each object in world space with explicit
  per-vertex normals (the normals phongref shades with);
- ``scene.json`` — 4×4 view and projection matrices, viewport, the pixel-centre, row-order,
  winding and depth conventions, every light and material as plain numbers;
- ``reference.exr`` (linear float) and ``reference.png`` (sRGB, 8-bit, tagged);

plus ``DIR/index.json`` (cases, files, thresholds) and ``DIR/README.md``.

:func:`run_candidates` is the way back: it compares ``DIR2/<case>/<shading>.png`` (or
``.exr`` / ``.npy``) from another renderer with each case's references, under the
thresholds for a renderer that is not phongref (:data:`phongref.comparison.DEFAULT_THRESHOLDS`
updated by the case's ``candidate_threshold``), as :class:`~phongref.validate.CaseResult`.
"""

from __future__ import annotations

import json
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from .environment import describe
from .errors import BackendError, SceneError
from .scene import Scene

__all__ = ["agreement_cases", "is_agreement", "export_suite", "export_case", "scene_toml", "candidate_file",
           "run_candidates", "run_candidate", "AGREEMENT_REFERENCES", "CANDIDATE_SUFFIXES"]

#: References a case must agree with to be part of the pack (truth holds accuracy floors, and
#: pyrender-seed compares the seed's shaders with phongref's equivalent setting, not the scene).
AGREEMENT_REFERENCES = ("pyrender", "mitsuba", "mitsuba-bsdf", "raster")
#: Candidate files looked for, in this order.
CANDIDATE_SUFFIXES = (".png", ".exr", ".npy")

_README = """# phongref reference pack

Each folder `<case>/<shading>/` holds one scene your renderer should reproduce:

- `scene.json` — everything as plain numbers: `view` and `projection` (4×4, row-major, OpenGL
  conventions: the camera looks down −z, NDC x, y, z ∈ [−1, 1]), the `viewport`, the
  `conventions` (pixel centres, row order, winding, culling, depth, colour), the model and
  its options, every light and material, and which OBJ file holds which object.
- `object-<i>.obj` (+ `materials.mtl`) — the triangles in world space with the per-vertex
  normals to shade with (the model transform is already applied).
- `scene.toml` — the same scene for phongref itself (`phongref render scene.toml -o out.png`).
- `reference.exr` (linear float) and `reference.png` (sRGB-encoded, 8-bit, tagged) — what
  the image must look like.

`index.json` lists every case, its files and the thresholds a renderer that is not phongref
must meet.

## The shading modes (`render.shading` in scene.json)

- `flat`: the model once per triangle, at its centroid (`render.flat_at = "centroid"`;
  `"first"` / `"last"`: at that corner; `"fragment"`: at every pixel's own position, as GLSL
  derivative normals or three.js `flatShading` do), with the triangle's **face** normal
  normalize((p1 − p0) × (p2 − p0)) of the counter-clockwise corners — not the OBJ's vertex normals.
- `gouraud`: the model once per vertex with the OBJ's vertex normal; the colours interpolated.
- `phong`: position and vertex normal interpolated, the normal renormalized
  (`render.renormalize`), the model per pixel.

Interpolation `render.interpolation = "perspective"` is perspective-correct (GLSL `smooth`),
`"affine"` is linear in screen space (GLSL `noperspective`). The model, its specular form
(`phong`: max(0, v·r)^α, `blinn`: max(0, n·h)^α), the highlight guard (no specular where
n·l ≤ 0), the point-light falloff and `render.specular_normalization` (`"energy"`: the specular
term times (α + 2)/(2π), Blinn (α + 8)/(8π)) are spelled out in scene.json's `model`; where the
viewer is (`render.viewer`) in `conventions.viewer`; `render.two_sided` (with `cull = "none"`: a
back-facing triangle lit with −n, Gouraud with its vertex colours for −n, as OpenGL's
`GL_LIGHT_MODEL_TWO_SIDE`) in `conventions.two_sided`.

## Checking your images

Render each `<case>/<shading>/` and save the image as `CANDIDATES/<case>/<shading>.png`
(sRGB 8-bit, as most renderers write; a PNG tagged with `gAMA` = 1.0 is read as linear),
`.exr` (linear) or `.npy` (linear float32 [H, W, 3]). Then

    phongref validate --candidates CANDIDATES --out report{only}

compares every candidate with the case's references and writes the same HTML report and
results JSON as `phongref validate` (each failing comparison diagnosed); a missing candidate
fails as `missing`, so keep the `--only` this pack was exported with. For one image,

    phongref compare <case>/<shading>/scene.toml my.png --diagnose

measures it and names the convention mistakes that explain a difference
(`srgb_vs_linear`, `flipped_vertically`, `blinn_vs_phong`, ...).
"""


# ---- which cases ------------------------------------------------------------------------

def is_agreement(case) -> bool:
    """A case that must match its reference: declared ``kind = "agreement"`` in the suite, no
    reference-only changes, bounds only in the agreeing direction."""
    from .verdict import MAXIMA, MINIMA

    if case.kind != "agreement":
        return False
    if case.reference not in AGREEMENT_REFERENCES or case.reference_overrides:
        return False
    for metric, bound in case.threshold.items():
        if isinstance(bound, dict):
            if (metric in MINIMA and "max" in bound) or (metric in MAXIMA and "min" in bound):
                return False
    return True


def agreement_cases(cases) -> list:
    """The cases of :func:`is_agreement` (each case id once, in order)."""
    return [c for c in cases if is_agreement(c)]


def _folders(cases) -> dict:
    """(case name, shading) → the agreement cases of that scene (one per reference)."""
    out: dict = {}
    for c in agreement_cases(cases):
        out.setdefault((c.name, c.shading), []).append(c)
    return out


# ---- writing one case ----------------------------------------------------------------------

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _plain(obj, skip=("where",)) -> dict:
    return {f.name: getattr(obj, f.name) for f in fields(obj) if f.name not in skip and getattr(obj, f.name) is not None}


def scene_toml(scene: Scene, meshes: list[str]) -> str:
    """``scene`` as a TOML scene file whose objects are the files ``meshes`` (world space, ``normals = "file"``,
    ``material = "file"``: the MTL beside them)."""
    lines = [f"# {scene.name}: written by phongref export-suite", f"name = {_toml_value(scene.name)}", "", "[camera]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in _plain(scene.camera).items()]
    lines += ["", "[render]"] + [f"{k} = {_toml_value(v)}" for k, v in _plain(scene.render).items()]
    for L in scene.lights:
        lines += ["", "[[lights]]"] + [f"{k} = {_toml_value(v)}" for k, v in _plain(L).items()]
    for o, mesh in zip(scene.objects, meshes):
        lines += ["", "[[objects]]", f"mesh = {_toml_value(mesh)}", 'normals = "file"']
        if o.name:
            lines.append(f"name = {_toml_value(o.name)}")
        # the OBJ's MTL holds its materials at full precision: read from the file, as other renderers do
        lines.append('material = "file"')
    return "\n".join(lines) + "\n"


def _obj_text(V, F, N, slots) -> str:
    """An OBJ of triangles ``F`` with per-vertex normals; ``slots[k]``: the material of face k (a
    ``usemtl`` wherever it changes)."""
    out = ["# phongref export-suite: world space, counter-clockwise faces, per-vertex normals",
           "mtllib materials.mtl"]
    out += [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    out += [f"vn {x!r} {y!r} {z!r}" for x, y, z in N.tolist()]
    last = None
    for (a, b, c), slot in zip((F + 1).tolist(), slots.tolist()):
        if slot != last:
            out.append(f"usemtl material-{slot}")
            last = slot
        out.append(f"f {a}//{a} {b}//{b} {c}//{c}")
    return "\n".join(out) + "\n"


def _mtl_text(materials) -> str:
    out = ["# phongref export-suite: Ka, Kd, Ks = Ra, Rd, Rs (linear RGB), Ns = shininess α"]
    for i, m in enumerate(materials):
        out += [f"newmtl material-{i}", "Ka {} {} {}".format(*m.ambient), "Kd {} {} {}".format(*m.diffuse),
                "Ks {} {} {}".format(*m.specular), f"Ns {m.shininess!r}", "illum 2", ""]
    return "\n".join(out)


def _conventions(scene: Scene) -> dict:
    r = scene.render
    offset = r.pixel_offset
    return {
        "pixel_centre": f"pixel (i, j) is sampled at window coordinates (i + {offset:g}, j + {offset:g})",
        "pixel_offset": offset,
        "row_order": "row 0 is the top of the image, column 0 the left",
        "window_y": "window y grows downwards from the top row (NDC y = +1 is row 0's edge)",
        "winding": "counter-clockwise seen from the front (outside): face normal = normalize((p1 - p0) x (p2 - p0))",
        "cull": r.cull,
        "ndc": "OpenGL: x, y, z in [-1, 1], z = -1 at the near plane; the nearest fragment wins",
        "colour": "linear RGB; each sample clamped to [0, 1] (render.clamp), then the ssaa x ssaa box filter",
        "ssaa": r.ssaa,
        "model": ("I = sum over lights of Ra*La + Rd*Ld*max(0, n.l) + Rs*Ls*spec; spec = max(0, v.r)^alpha, "
                  "r = 2(n.l)n - l (specular = phong) or max(0, n.h)^alpha, h = normalize(l + v) (blinn); "
                  "spec = 0 where n.l <= 0 when highlight_guard; x^0 = 1"
                  + ("; spec times (alpha + 2)/(2 pi) (phong) or (alpha + 8)/(8 pi) (blinn): "
                     "specular_normalization = energy" if r.specular_normalization == "energy" else "")
                  + ("; spec times (alpha + 2)/8: specular_normalization = brdf"
                     if r.specular_normalization == "brdf" else "")
                  + ("; spec times max(0, n.l): specular_nl" if r.specular_nl else "")
                  + ("; Rs replaced by Schlick's F = Rs + (1 - Rs)(1 - v.h)^5 per channel, h = normalize(l + v): "
                     "fresnel = schlick" if r.fresnel == "schlick" else "")),
        "gouraud_clamp": ("gouraud: each vertex colour clamped to [0, 1] before interpolation"
                          if r.gouraud_clamp == "vertex" else "each sample clamped after interpolation"),
        "snap_bits": (f"window x, y of every vertex rounded to the nearest multiple of 2^-{r.snap_bits} pixel "
                      "before coverage, depth and interpolation" if r.snap_bits else "no sub-pixel snapping"),
        "viewer": (f"render.viewer = {r.viewer}: "
                   + ("v = normalize(eye - p), the viewer at the eye" if scene.local_viewer else
                      "v = -view direction (normalize(target - eye) negated), the viewer at infinity")),
        "flat_at": {"centroid": "flat: the model at the triangle's centroid (polygon: its area centroid)",
                    "first": "flat: the model at the triangle's first vertex",
                    "last": "flat: the model at the triangle's last vertex",
                    "fragment": "flat: the model at every pixel's own (interpolated) position"}[r.flat_at]
                   + (" with that vertex's own (smooth) normal (flat_normal = vertex)" if r.flat_normal == "vertex"
                      else " with the face normal (flat_per = polygon: the polygon's Newell normal)"),
        "two_sided": ("a back-facing triangle (clockwise in the window) is lit with -n; gouraud: the vertex "
                      "colours for -n are interpolated across it" if scene.back_faces_lit else
                      "one-sided: every triangle drawn is lit with its own normal n"),
        "lights": "point: l = normalize(position - p); directional: l = -normalize(direction)"
                  + "".join(f"; light {i}: diffuse and specular{' and ambient' if L.attenuate_ambient else ''} "
                            f"times 1/({k[0]:g} + {k[1]:g} d + {k[2]:g} d^2), d = |position - p|"
                            for i, L in enumerate(scene.lights) if (k := L.attenuation_factors) is not None),
    }


def export_case(scene: Scene, folder: Path, *, reference: np.ndarray | None = None) -> dict:
    """Write one pack folder for ``scene``; returns the files written (name → relative path)."""
    from .backends import render
    from .camera import projection_matrix, view_matrix
    from .geometry import assemble, requirements
    from .imageio import save_exr, save_png

    folder.mkdir(parents=True, exist_ok=True)
    needs = replace(requirements(scene), vertex_normals=True)  # the pack always carries normals
    geo = assemble(scene, needs)
    meshes = []
    for i in range(len(scene.objects)):
        F = geo.faces[geo.face_object == i]
        used = np.unique(F)
        local = np.full(len(geo.vertices), -1, dtype=np.int64)
        local[used] = np.arange(len(used))
        name = f"object-{i}.obj"
        text = _obj_text(geo.vertices[used], local[F], geo.normals[used], geo.face_material[geo.face_object == i])
        (folder / name).write_text(text, encoding="utf-8")
        meshes.append(name)
    (folder / "materials.mtl").write_text(_mtl_text(geo.materials), encoding="utf-8")
    (folder / "scene.toml").write_text(scene_toml(scene, meshes), encoding="utf-8")
    cam = scene.camera
    info = {
        "name": scene.name,
        "view": view_matrix(cam).tolist(), "projection": projection_matrix(cam).tolist(),
        "matrix_layout": "row-major; clip = projection @ view @ [x, y, z, 1] (world-space vertices)",
        "viewport": {"x": 0, "y": 0, "width": cam.width, "height": cam.height},
        "camera": _plain(cam), "render": _plain(scene.render), "conventions": _conventions(scene),
        "lights": [_plain(L) for L in scene.lights],
        "materials": [_plain(m) for m in geo.materials],
        "made_by": describe(),
        "objects": [{"mesh": m, "materials": sorted({int(k) for k in geo.face_material[geo.face_object == i]}),
                     "triangles": int(np.sum(geo.face_object == i))} for i, m in enumerate(meshes)],
    }
    (folder / "scene.json").write_text(json.dumps(info, indent=1), encoding="utf-8")
    image = render(scene) if reference is None else reference
    save_exr(image, folder / "reference.exr")
    save_png(image, folder / "reference.png", encoding="srgb")
    return {"scene.toml": "scene.toml", "scene.json": "scene.json", "meshes": meshes, "mtl": "materials.mtl",
            "reference.exr": "reference.exr", "reference.png": "reference.png"}


def export_suite(out_dir: str | Path, suites=None, *, only: str | None = None, progress=None) -> Path:
    """Write the reference pack of ``suites`` (default: phongref's suite) into ``out_dir``; returns index.json.

    Raises
    ------
    SceneError
        A bad suite or scene, an unwritable folder, or no agreement case matching ``only``.
    """
    from .comparison import thresholds_with
    from .validate import DEFAULT_SUITE, case_scene, load_suite

    out_dir = Path(out_dir)
    groups = _folders(load_suite(suites or (DEFAULT_SUITE,), only=only))
    if not groups:
        raise SceneError("--only" if only else "suite", only or "", "no agreement case to export")
    entries = []
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        for i, ((name, shading), cases) in enumerate(groups.items()):
            if progress is not None:
                progress(i, len(groups), f"{name}/{shading}")
            folder = f"{name}/{shading}"
            files = export_case(case_scene(cases[0]), out_dir / folder)
            entries.append({"case": name, "shading": shading, "folder": folder, "group": cases[0].group,
                            "references": [c.reference for c in cases],
                            "thresholds": thresholds_with(cases[0].candidate_threshold),
                            "candidate": f"{folder}.png", "files": files})
        index = out_dir / "index.json"
        index.write_text(json.dumps({"format": "phongref reference pack 1", "made_by": describe(), "cases": entries},
                                    indent=1),
                         encoding="utf-8")
        patterns = [only] if isinstance(only, str) else list(only or [])
        only_args = "".join(f" --only '{p}'" for p in patterns)
        (out_dir / "README.md").write_text(_README.format(only=only_args), encoding="utf-8")
    except OSError as exc:
        raise SceneError("output", str(out_dir), f"cannot be written ({exc})") from None
    return index


# ---- checking candidates -------------------------------------------------------------------

def candidate_file(candidates: Path, case) -> Path | None:
    """``candidates/<case>/<shading>.png`` (or ``.exr`` / ``.npy``), or None when there is none."""
    for suffix in CANDIDATE_SUFFIXES:
        p = Path(candidates) / case.name / f"{case.shading}{suffix}"
        if p.is_file():
            return p
    return None


def run_candidate(case, candidates: Path, *, encoding: str = "auto", keep_images: bool = True):
    """Compare one case's candidate with the case's reference; a :class:`~phongref.validate.CaseResult`.

    The candidate replaces phongref's own render; the thresholds are those for a renderer that
    is not phongref. A missing candidate is the failure ``missing: <path>``.
    """
    from .backends import BACKENDS, render
    from .comparison import measure, thresholds_with
    from .metrics import RECORDED
    from .imageio import read_image
    from .validate import CaseResult, case_scene
    from .verdict import judge, verdict_line

    threshold = thresholds_with(case.candidate_threshold)
    result = CaseResult(id=case.id, name=case.name, group=case.group, scene=str(case.scene_file.name),
                        shading=case.shading, reference=case.reference, threshold=threshold,
                        reason="Another renderer's image against the reference, under the thresholds for a renderer "
                               "that is not phongref.", variant=case.variant)
    t0 = time.perf_counter()
    path = candidate_file(candidates, case)
    if path is None:
        result.error = f"missing: {Path(candidates) / case.name / (case.shading + '.png')}"
        result.failures = [result.error]
        result.label = "missing"
        result.seconds = time.perf_counter() - t0
        return result
    result.label = f"{case.name}/{path.name}"
    try:
        scene = case_scene(case)
        cand = read_image(path, encoding=encoding)
        h, w = cand.pixels.shape[:2]
        if (w, h) != (scene.camera.width, scene.camera.height):
            raise SceneError(str(path), f"{w}×{h}", f"the scene renders {scene.camera.width}×{scene.camera.height}")
        ref = render(scene, backend=case.reference)
        bits = BACKENDS[case.reference].framebuffer_bits
        m = measure(cand, ref, scene.render.background, maps=True, reference_bits=bits)
        for k in RECORDED:
            setattr(result, k, m[k])
        result.failures = judge(m, threshold)
        result.passed = not result.failures
        if not result.passed:  # a failing comparison is always diagnosed (docs/checking-your-renderer.md)
            from .comparison import diagnose_image

            result.diagnosis = [d.as_json() for d in diagnose_image(scene, cand, ref, thresholds=threshold,
                                                                    reference_bits=bits)]
        result.verdict = verdict_line(result.failures, result.diagnosis)
        if keep_images:
            result.images = {"test": cand.pixels, "reference": ref, "error": m["error_map"], "ssim": m["ssim_map"]}
    except (BackendError, SceneError) as exc:
        result.error = f"{exc.__class__.__name__}: {exc}"
        result.failures = [result.error]
    result.seconds = time.perf_counter() - t0
    return result


def run_candidates(cases, candidates: str | Path, *, encoding: str = "auto", keep_images: bool = True,
                   progress=None) -> list:
    """:func:`run_candidate` for every agreement case of ``cases`` (``progress(i, case)`` before each)."""
    candidates = Path(candidates)
    if not candidates.is_dir():
        raise SceneError("--candidates", str(candidates), "no such folder")
    cases = agreement_cases(cases)
    if not cases:
        raise SceneError("--only", "", "no agreement case (one that must match its references) to check")
    results = []
    for i, case in enumerate(cases):
        if progress is not None:
            progress(i, case)
        results.append(run_candidate(case, candidates, encoding=encoding, keep_images=keep_images))
    return results
