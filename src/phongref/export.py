"""The reference pack for renderers outside Python, and checking their images against the suite.

:func:`export_suite` writes, for every agreement case of a suite (:func:`agreement_cases`)
and each of its shading modes, ``DIR/<case>/<shading>/`` with

- ``scene.toml`` — the scene, meshes replaced by the OBJ files (world space, ``normals = "file"``);
- ``object-<i>.obj`` and ``materials.mtl`` — each object in world space with explicit
  per-vertex normals (the normals phongref shades with); an object with ``flat_per = "polygon"``
  has its source polygons as faces (the grouping its flat colours depend on);
- ``scene.json`` — 4×4 view and projection matrices, viewport, the pixel-centre, row-order,
  winding and depth conventions, every light and material as plain numbers;
- ``reference.exr`` and ``reference.npy`` (linear float32, the same values) and ``reference.png`` (sRGB, 8-bit, tagged);

plus ``DIR/index.json`` (cases, files, thresholds) and ``DIR/README.md``.

:func:`run_candidates` is the way back: it compares ``DIR2/<case>/<shading>.png`` (or
``.exr`` / ``.npy``) from another renderer with each case's references, under the
thresholds for a renderer that is not phongref (:data:`phongref.comparison.DEFAULT_THRESHOLDS`
updated by the case's ``candidate_threshold``), as :class:`~phongref.validate.CaseResult`:
suite cases against their references rendered again (the full install), or the cases of a pack
(:func:`load_pack`, :class:`PackCase`) against the pack's stored references, which needs only
numpy and the image readers (the diagnosis, where Dr.Jit is installed). The candidate folder is
scanned first (:func:`scan_candidates`): every file no case reads is a warning.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from .environment import describe, importable
from .errors import BackendError, SceneError, SceneWarning
from .imageio import IMAGE_SUFFIXES
from .scene import Scene, toml_text

__all__ = ["agreement_cases", "is_agreement", "export_suite", "export_case", "scene_toml", "candidate_file",
           "run_candidates", "run_candidate", "scan_candidates", "candidate_plan", "load_pack", "is_pack", "pack_summary",
           "pack_reference", "can_diagnose", "PackCase", "PACK_FORMAT", "NO_DIAGNOSIS", "AGREEMENT_REFERENCES", "CANDIDATE_SUFFIXES"]

#: References a case must agree with to be part of the pack (truth holds accuracy floors, and
#: pyrender-seed compares the seed's shaders with phongref's equivalent setting, not the scene).
AGREEMENT_REFERENCES = ("pyrender", "mitsuba", "mitsuba-bsdf", "raster")
#: Candidate files looked for, in this order (:data:`phongref.imageio.IMAGE_SUFFIXES`).
CANDIDATE_SUFFIXES = IMAGE_SUFFIXES

_README = """# phongref reference pack

Each folder `<case>/<shading>/` holds one scene your renderer should reproduce:

- `scene.json` — everything as plain numbers: `view` and `projection` (4×4, row-major, OpenGL
  conventions: the camera looks down −z, NDC x, y, z ∈ [−1, 1]), the `viewport`, the
  `conventions` (pixel centres, row order, winding, culling, depth, colour), the model and
  its options, every light and material, and which OBJ file holds which object.
- `object-<i>.obj` (+ `materials.mtl`) — the triangles in world space with the per-vertex
  normals to shade with (the model transform is already applied); `usemtl material-<k>` is
  scene.json's `materials[k]`; where the object shades flat per polygon, its faces are the polygons.
- `scene.toml` — the same scene for phongref itself (`phongref render scene.toml -o out.png`).
- `reference.exr` and `reference.npy` (linear float32, the same values) and `reference.png`
  (sRGB-encoded, 8-bit, tagged) — what the image must look like.

`index.json` lists every case, its files and the thresholds a renderer that is not phongref
must meet.

## The shading modes (`render.shading` in scene.json)

- `flat`: the model once per triangle, at its centroid (`render.flat_at = "centroid"`;
  `"first"` / `"last"`: at that corner; `"fragment"`: at every pixel's own position, as GLSL
  derivative normals or three.js `flatShading` do), with the triangle's **face** normal
  normalize((p1 − p0) × (p2 − p0)) of the counter-clockwise corners — not the OBJ's vertex normals.
  An object with `flat_per = "polygon"` (`objects[i].flat_per` in scene.json; its OBJ's faces
  are then the source polygons, not triangles) takes one colour per **polygon**: its Newell
  normal (the normalized sum of its fan triangles' cross products) at its area centroid (the
  triangles' centroids weighted by their areas along that normal; `flat_at = "fragment"`: at
  every pixel's position, with that normal). Split a k-gon as a fan from its first corner.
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

## How phongref computed the reference (`render` fields that are no convention to follow)

- `precision = "single"`: the rasterizer's working precision (float32), `origin = "camera"`:
  positions taken relative to the eye before projecting (precision far from the origin) — both
  change the image by rounding only, far less than the verdict's tolerance;
- `depth = "standard"`: the depth test compares window z (nearer wins): any correct depth
  buffer gives the same visibility;
- `snap_bits = 0`: the reference's window coordinates are not snapped to a sub-pixel grid (a GPU
  snaps to 4–8 bits; `phongref compare` and `validate --candidates` without `--pack` tolerate that
  at edges; the stored-reference check does not — see docs/checking-your-renderer.md).

## Checking your images

Render each `<case>/<shading>/` and save the image as `CANDIDATES/<case>/<shading>.png`
(8-bit; untagged or `sRGB`-tagged codes are read as sRGB, a PNG tagged with `gAMA` = 1.0 as
linear), `.exr` (linear; read through Mitsuba: the full install) or `.npy` (float32 [H, W, 3]: linear; uint8 / uint16 codes: sRGB, as an
untagged PNG). Then

    phongref validate --candidates CANDIDATES --pack PACK --out report [--junit report.xml]

judges every candidate against its folder's stored reference (`reference.npy`, the same values as
`reference.exr`): each is `pass`, `fail` (a bound missed) or `error` (missing, unreadable, wrong
size, NaN); exit status 0, 1 when any fails, 2 when any is an error. It needs numpy and the image
readers only; where phongref's full install (Dr.Jit) is present, each failing image is also
diagnosed (the convention mistakes that explain it, and the flags that reproduce them). Every file
in CANDIDATES that no case reads is warned about. Without `--pack`, `validate --candidates
CANDIDATES{only}` renders the references again (OpenGL and Mitsuba: the full install). For one image,

    phongref compare <case>/<shading>/scene.toml my.png --diagnose

measures it and names the convention mistakes that explain a difference
(`srgb_vs_linear`, `flipped_vertically`, `blinn_vs_phong`, ...). In a pytest suite,
`phongref.testing.check_pack(PACK, render)` makes one test per case.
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
    """(case name, shading) → the cases (agreement cases) of that scene (one per reference)."""
    out: dict = {}
    for c in cases:
        out.setdefault((c.name, c.shading), []).append(c)
    return out


# ---- writing one case ----------------------------------------------------------------------

def _plain(obj, skip=("where",)) -> dict:
    return {f.name: getattr(obj, f.name) for f in fields(obj) if f.name not in skip and getattr(obj, f.name) is not None}


def scene_toml(scene: Scene, meshes: list[str]) -> str:
    """``scene`` as a TOML scene file whose objects are the files ``meshes`` (world space, ``normals = "file"``,
    ``material = "file"``: the MTL beside them)."""
    lines = [f"# {scene.name}: written by phongref export-suite", f"name = {toml_text(scene.name)}", "", "[camera]"]
    lines += [f"{k} = {toml_text(v)}" for k, v in _plain(scene.camera).items()]
    lines += ["", "[render]"] + [f"{k} = {toml_text(v)}" for k, v in _plain(scene.render).items()]
    for L in scene.lights:
        lines += ["", "[[lights]]"] + [f"{k} = {toml_text(v)}" for k, v in _plain(L).items()]
    for o, mesh in zip(scene.objects, meshes):
        lines += ["", "[[objects]]", f"mesh = {toml_text(mesh)}", 'normals = "file"']
        if o.name:
            lines.append(f"name = {toml_text(o.name)}")
        if o.flat_per != "triangle":  # the OBJ's faces are the polygons
            lines.append(f"flat_per = {toml_text(o.flat_per)}")
        # the OBJ's MTL holds its materials at full precision: read from the file, as other renderers do
        lines.append('material = "file"')
    return "\n".join(lines) + "\n"


def _fan_polygons(F: np.ndarray, polygon: np.ndarray, where: str) -> list:
    """The corner lists of the polygons whose fans (:func:`phongref.meshes.polygons.triangulate`)
    are the triangles ``F`` (``polygon[k]``: the polygon of triangle k), one per polygon in order.

    Written as OBJ faces, phongref's reader fans them into exactly ``F`` again (same triangles, same
    order, so the same flat points and normals). A polygon whose triangles are not such a fan (a
    repair flipped some of them, a mirroring transform) cannot be written: SceneError.
    """
    polygon = np.asarray(polygon)
    starts = np.r_[0, np.nonzero(np.diff(polygon))[0] + 1] if len(polygon) else np.zeros(0, dtype=np.int64)
    sizes = np.diff(np.r_[starts, len(F)])
    same = polygon[1:] == polygon[:-1]
    fan = (len(np.unique(polygon)) == len(starts)
           and np.array_equal(F[:, 0], np.repeat(F[starts, 0], sizes))
           and np.array_equal(F[1:][same, 1], F[:-1][same, 2]))
    if not fan:
        raise SceneError(f"{where}.flat_per", "polygon", "its triangles are no longer fans of its polygons "
                         "(re-oriented or mirrored): the pack cannot write the grouping")
    return [np.r_[F[s, :2], F[s:s + n, 2]] for s, n in zip(starts.tolist(), sizes.tolist())]


def _obj_text(V, F, N, slots, polygon=None, where: str = "object") -> str:
    """An OBJ of triangles ``F`` with per-vertex normals; ``slots[k]``: the material of face k (a
    ``usemtl`` wherever it changes). With ``polygon`` (the source polygon of each triangle, for
    ``flat_per = "polygon"``) the faces are those polygons (:func:`_fan_polygons`)."""
    out = ["# phongref export-suite: world space, counter-clockwise faces, per-vertex normals",
           "mtllib materials.mtl"]
    out += [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    out += [f"vn {x!r} {y!r} {z!r}" for x, y, z in N.tolist()]
    if polygon is None:
        faces, face_slots = (F + 1).tolist(), slots.tolist()
    else:
        faces = [(c + 1).tolist() for c in _fan_polygons(F, polygon, where)]
        face_slots = slots[np.r_[0, np.nonzero(np.diff(polygon))[0] + 1]].tolist() if len(F) else []
    last = None
    for corners, slot in zip(faces, face_slots):
        if slot != last:
            out.append(f"usemtl material-{slot}")
            last = slot
        out.append("f " + " ".join(f"{c}//{c}" for c in corners))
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
    from .geometry import assemble, object_mesh, requirements
    from .imageio import save_exr, save_npy, save_png

    folder.mkdir(parents=True, exist_ok=True)
    needs = replace(requirements(scene), vertex_normals=True)  # the pack always carries normals
    geo = assemble(scene, needs)
    meshes, polygons = [], []
    for i in range(len(scene.objects)):
        F = geo.faces[geo.face_object == i]
        used = np.unique(F)
        local = np.full(len(geo.vertices), -1, dtype=np.int64)
        local[used] = np.arange(len(used))
        name = f"object-{i}.obj"
        polygon = None
        obj = scene.objects[i]
        if obj.flat_per == "polygon":  # the grouping is part of the image: the OBJ's faces are the polygons
            polygon = object_mesh(obj, scene.base_dir, f"objects[{i}]").face_polygon
            polygon = np.arange(len(F)) if polygon is None else polygon
        text = _obj_text(geo.vertices[used], local[F], geo.normals[used], geo.face_material[geo.face_object == i],
                         polygon, f"objects[{i}]")
        (folder / name).write_text(text, encoding="utf-8")
        meshes.append(name)
        polygons.append(None if polygon is None else int(len(np.unique(polygon))))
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
                     "triangles": int(np.sum(geo.face_object == i)), "flat_per": scene.objects[i].flat_per,
                     **({} if n is None else {"polygons": n})}
                    for i, (m, n) in enumerate(zip(meshes, polygons))],
    }
    (folder / "scene.json").write_text(json.dumps(info, indent=1), encoding="utf-8")
    image = render(scene) if reference is None else reference
    save_exr(image, folder / "reference.exr")
    save_npy(image, folder / "reference.npy")  # the same values, for a check with numpy alone (validate --pack)
    save_png(image, folder / "reference.png", encoding="srgb")
    return {"scene.toml": "scene.toml", "scene.json": "scene.json", "meshes": meshes, "mtl": "materials.mtl",
            "reference.exr": "reference.exr", "reference.npy": "reference.npy", "reference.png": "reference.png"}


def export_suite(out_dir: str | Path, suites=None, *, only: str | None = None, progress=None) -> Path:
    """Write the reference pack of ``suites`` (default: phongref's suite) into ``out_dir``; returns index.json.

    Raises
    ------
    SceneError
        A bad suite or scene, an unwritable folder, or no agreement case matching ``only``.
    """
    from .comparison import thresholds_with
    from .validate import DEFAULT_SUITE, case_scene, choose, load_suite

    out_dir = Path(out_dir)
    every = load_suite(suites or (DEFAULT_SUITE,))
    groups = _folders(choose(agreement_cases(every), only, "agreement case to export",
                             SceneError("suite", "", "no agreement case to export")))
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
        index.write_text(json.dumps({"format": PACK_FORMAT, "made_by": describe(), "cases": entries}, indent=1),
                         encoding="utf-8")
        patterns = [only] if isinstance(only, str) else list(only or [])
        only_args = "".join(f" --only '{p}'" for p in patterns)
        (out_dir / "README.md").write_text(_README.format(only=only_args), encoding="utf-8")
    except OSError as exc:
        raise SceneError("output", str(out_dir), f"cannot be written ({exc})") from None
    return index


# ---- checking candidates -------------------------------------------------------------------

@dataclass(frozen=True)
class PackCase:
    """One folder of a reference pack (its ``index.json`` entry), judged against the folder's stored
    reference image (``validate --candidates DIR --pack PACK``): no renderer needed.

    ``references`` are the backends the suite checks this image against (phongref's rasterizer
    renders it; the suite holds it to OpenGL and Mitsuba); ``reference`` is ``"pack"``.
    """

    name: str
    shading: str
    folder: Path
    references: tuple
    thresholds: dict
    group: str = ""
    reference: str = "pack"
    variant: object = None
    kind: str = "agreement"

    @property
    def id(self) -> str:
        return f"{self.name}/{self.shading}"

    @property
    def scene_file(self) -> Path:
        return self.folder / "scene.toml"

    def scene_overrides(self, *, reference: bool = False) -> dict:
        """None: the folder's scene file is this case's scene, as drawn (what a suite case's
        :meth:`~phongref.validate.Case.scene_overrides` adds to its scene file)."""
        return {}


#: The ``format`` of a pack's index.json this version reads.
PACK_FORMAT = "phongref reference pack 1"


def _pack_folder(pack: str | Path) -> Path:
    """The folder of the pack ``pack`` names: the folder itself, or the folder of its index.json."""
    pack = Path(pack)
    return pack.parent if pack.name == "index.json" and pack.is_file() else pack


def is_pack(folder: str | Path) -> bool:
    """Whether ``folder`` is a reference pack (its ``index.json`` is a pack's index)."""
    try:
        data = json.loads((Path(folder) / "index.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and data.get("format") == PACK_FORMAT and isinstance(data.get("cases"), list)


def check_candidates(candidates: str | Path, pack: str | Path | None = None) -> Path:
    """``candidates`` as a folder of another renderer's images, or the SceneError that says why not:
    no such folder, or a reference pack (``pack`` itself, or another: never a renderer's images)."""
    candidates = Path(candidates)
    if not candidates.is_dir():
        raise SceneError("--candidates", str(candidates), "no such folder")
    if is_pack(candidates):
        itself = pack is not None and _pack_folder(pack).resolve() == candidates.resolve()
        raise SceneError("--candidates", str(candidates), f"is {'the pack itself' if itself else 'a reference pack'}: "
                         "give the pack with --pack PACK, and the folder your renderer wrote its images to with "
                         "--candidates DIR")
    return candidates


def load_pack(pack: str | Path, *, only=None, field: str = "--pack") -> list[PackCase]:
    """The cases of the reference pack ``pack`` (a folder with ``index.json``, or that file itself:
    what :func:`export_suite` returns), those matching the globs ``only`` (as
    :func:`phongref.validate.choose`: an error where none does). SceneError when it is not a pack,
    naming ``field`` (the CLI's flag, or the Python argument) and the folder as resolved."""
    from .validate import choose

    pack = _pack_folder(pack)
    index = pack / "index.json"
    if pack.is_file():
        raise SceneError(field, str(pack.resolve()), "is a file; a reference pack is the folder that holds index.json")
    if not pack.is_dir():
        raise SceneError(field, str(pack.resolve()), "no such folder (phongref export-suite PACK writes one)")
    try:
        data = json.loads(index.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SceneError(field, str(pack.resolve()), "holds no index.json: not a reference pack "
                         "(phongref export-suite PACK writes one)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SceneError(field, str(index), f"cannot be read ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != PACK_FORMAT or not isinstance(data.get("cases"), list):
        raise SceneError(field, str(index), f"is not a reference pack index (expected format {PACK_FORMAT!r})")
    cases = []
    for i, e in enumerate(data["cases"]):
        try:
            cases.append(PackCase(name=e["case"], shading=e["shading"], folder=pack / e["folder"],
                                  references=tuple(e.get("references", ())), thresholds=dict(e["thresholds"]),
                                  group=e.get("group", e["case"])))
        except (KeyError, TypeError):
            raise SceneError(f"{field} {index.name}: cases[{i}]", e, "needs case, shading, folder and thresholds") from None
    return choose(cases, only, f"case of the pack {pack}",
                  SceneError(field, str(index), "holds no cases (export the pack again: phongref export-suite)"))


def pack_summary(pack: str | Path) -> str:
    """The pack ``pack`` (its folder or its index.json: what :func:`export_suite` returns) in one
    line: its index.json, how many cases and folders it holds, its size on disk."""
    cases, folder = load_pack(pack), _pack_folder(pack)
    size = sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())
    n = len({c.name for c in cases})
    return (f"{folder / 'index.json'}: {n} case{'' if n == 1 else 's'}, {len(cases)} folder{'' if len(cases) == 1 else 's'} "
            f"(one per case and shading), {size / 1e6:.1f} MB")


def pack_reference(case: PackCase) -> np.ndarray:
    """A pack folder's stored reference, linear float32 [H, W, 3]: ``reference.npy`` (numpy alone
    reads it), else ``reference.exr``."""
    from .imageio import read_image

    for name in ("reference.npy", "reference.exr"):
        if (case.folder / name).is_file():
            return read_image(case.folder / name).pixels
    raise SceneError("--pack", str(case.folder), "holds no reference.npy or reference.exr")


def _suffix_note(path: Path) -> str:
    return f"{path.name}: {path.suffix or 'no suffix'} is not an image phongref reads (" + ", ".join(CANDIDATE_SUFFIXES) + ")"


def scan_candidates(candidates: str | Path, cases, *, known=None) -> dict:
    """Which file is each case's candidate: ``{(name, shading): Path or None}``; nothing ignored silently.

    One :class:`SceneWarning` for each entry of ``candidates`` no case reads: a folder or file named
    after no case of ``known`` (default: ``cases``; the closest names offered), a file for a shading
    the case does not have, a format phongref does not read (``.jpg``), a folder where an image
    should be (``cube/phong/image.png``), two files for one image (the first of
    :data:`CANDIDATE_SUFFIXES` is used). A case whose image is missing maps to None.
    """
    import difflib
    import warnings

    candidates = Path(candidates)
    known = list(cases) if known is None else list(known)
    shadings: dict = {}
    for c in known:
        shadings.setdefault(c.name, set()).add(c.shading)
    wanted = {(c.name, c.shading) for c in cases}
    found: dict = {key: None for key in wanted}

    def warn(text):
        warnings.warn(f"--candidates: {text}", SceneWarning, stacklevel=3)

    for entry in sorted(candidates.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.name not in shadings:
            close = difflib.get_close_matches(entry.name, list(shadings), n=1)
            warn(f"{entry.name}{'/' if entry.is_dir() else ''} is not read: no case is called {entry.name!r}"
                 + (f" (did you mean {close[0]!r}?)" if close else "") + "; candidates go in DIR/<case>/<shading>.png")
            continue
        if not entry.is_dir():
            warn(f"{entry.name} is not read: DIR/{entry.name} should be a folder holding <shading>.png")
            continue
        for f in sorted(entry.iterdir()):
            if f.name.startswith("."):
                continue
            where = f"{entry.name}/{f.name}"
            stem = f.stem if f.is_file() else f.name
            if stem not in shadings[entry.name]:
                warn(f"{where} is not read: case {entry.name} has no shading {stem!r} "
                     f"(it has {', '.join(sorted(shadings[entry.name]))})")
            elif f.is_dir():
                warn(f"{where}/ is not read: a folder; the image goes in {entry.name}/{f.name}.png")
            elif f.suffix.lower() not in CANDIDATE_SUFFIXES:
                warn(f"{entry.name}/{_suffix_note(f)}; it is not read")
            elif (entry.name, stem) in found:
                if found[(entry.name, stem)] is None:
                    found[(entry.name, stem)] = f
                else:
                    both = sorted([found[(entry.name, stem)], f], key=lambda p: CANDIDATE_SUFFIXES.index(p.suffix.lower()))
                    found[(entry.name, stem)] = both[0]
                    warn(f"{entry.name}/{both[0].name} and {both[1].name} are both there: {both[0].name} is used")
    return found


def _missing(candidates: Path, case) -> str:
    expected = Path(candidates) / case.name / f"{case.shading}.png"
    others = sorted(p.name for p in (Path(candidates) / case.name).glob(f"{case.shading}.*")
                    if p.suffix.lower() not in CANDIDATE_SUFFIXES) if (Path(candidates) / case.name).is_dir() else []
    return f"missing: {expected}" + (f" ({', '.join(others)} is not a format phongref reads: "
                                      + ", ".join(CANDIDATE_SUFFIXES) + ")" if others else "")


def candidate_file(candidates: Path, case) -> Path | None:
    """``candidates/<case>/<shading>.png`` (or ``.exr`` / ``.npy``), or None when there is none."""
    for suffix in CANDIDATE_SUFFIXES:
        p = Path(candidates) / case.name / f"{case.shading}{suffix}"
        if p.is_file():
            return p
    return None


def can_diagnose() -> bool:
    """Whether this install can diagnose (the diagnosis renders alternatives with phongref's rasterizer:
    Dr.Jit). The verdict itself needs only numpy and the image readers."""
    return importable("drjit")


#: What a failing comparison says where the install cannot diagnose it.
NO_DIAGNOSIS = ("only the image's own conventions were tried (row and channel order, encoding: they render nothing); "
                "naming a rendering mistake renders alternatives with phongref's rasterizer, which needs the full "
                "install (Dr.Jit: pip install 'phongref[render]'), where phongref compare SCENE_FILE IMAGE diagnoses it")


def run_candidate(case, candidates: Path, *, encoding: str = "auto", keep_images: bool = True,
                  path: Path | None = None, diagnose: bool | None = True):
    """Compare one case's candidate with the case's reference; a :class:`~phongref.validate.CaseResult`.

    ``case``: a suite :class:`~phongref.validate.Case` (its reference rendered: the full install)
    or a :class:`PackCase` (the pack's stored reference: numpy and the image readers only). The
    candidate replaces phongref's own render; the thresholds are those for a renderer that is not
    phongref. ``path``: the candidate file (default :func:`candidate_file`); none is the error
    ``missing: <path>``. A failing candidate is diagnosed when ``diagnose`` (None: where the
    install can, :func:`can_diagnose`; else its verdict says :data:`NO_DIAGNOSIS`); each entry that
    flags reproduce carries the ``phongref compare`` command of the case's scene file and ``path``
    under them (:meth:`~phongref.comparison.Diagnosis.with_command`).
    """
    from .comparison import measure, thresholds_with
    from .imageio import read_image
    from .metrics import RECORDED
    from .validate import CaseResult
    from .verdict import case_words, command_path, judge, verdict_line

    pack = isinstance(case, PackCase)
    threshold = dict(case.thresholds) if pack else thresholds_with(case.candidate_threshold)
    scene_name = f"{case.name}/{case.shading}/scene.toml" if pack else str(case.scene_file.name)
    result = CaseResult(id=case.id, name=case.name, group=case.group, scene=scene_name,
                        shading=case.shading, reference=case.reference, threshold=threshold,
                        reason=("Another renderer's image against the pack's stored reference (phongref's rasterizer, "
                                f"checked by the suite against {', '.join(case.references) or 'its references'}), "
                                if pack else "Another renderer's image against the reference, ")
                        + "under the thresholds for a renderer that is not phongref.", variant=case.variant)
    t0 = time.perf_counter()
    path = candidate_file(candidates, case) if path is None else path
    if path is None:
        result.error = _missing(candidates, case)
        result.failures = [result.error]
        result.verdict = f"ERROR: {result.error}"
        result.label = "missing"
        result.seconds = time.perf_counter() - t0
        return result
    result.label = f"{case.name}/{path.name}"
    try:
        cand = read_image(path, encoding=encoding)
        if pack:
            scene, ref, bits = None, pack_reference(case), None
            background = json.loads((case.folder / "scene.json").read_text(encoding="utf-8"))["render"]["background"]
            h, w = ref.shape[:2]
        else:
            from .backends import BACKENDS
            from .cache import lookup  # the reference, from the cache where nothing it depends on changed
            from .validate import case_scene

            scene = case_scene(case)
            h, w, background = scene.camera.height, scene.camera.width, scene.render.background
        ch, cw = cand.pixels.shape[:2]
        if (cw, ch) != (w, h):
            raise SceneError("image", f"{case.name}/{path.name}: {cw}×{ch}", f"the scene renders {w}×{h}")
        tolerance, made = None, {}  # offline (the pack's stored reference): no rasterizer to name the edges
        if not pack:
            from .comparison import edge_tolerance

            ref, hit = lookup(scene, backend=case.reference)
            result.from_cache = ["reference"] if hit else []
            bits = BACKENDS[case.reference].framebuffer_bits

            def tolerance():  # made only where a pixel is not close, kept for the diagnosis
                if "edges" not in made:
                    made["edges"] = edge_tolerance(scene)
                return made["edges"]
        m = measure(cand, ref, background, maps=True, reference_bits=bits, tolerance=tolerance)
        for k in RECORDED:
            setattr(result, k, m[k])
        result.failures = judge(m, threshold)
        result.passed = not result.failures
        if not result.passed and diagnose is not False:  # a failing comparison is diagnosed where it can be
            from .comparison import REFERENCES, compare_command, diagnose_image, edge_tolerance
            from .loader import load_scene

            light = diagnose is None and not can_diagnose()  # no renderer: the image's own conventions only
            try:
                scene = load_scene(case.scene_file) if scene is None else scene
                # a pack case is judged with no edge allowance: its diagnosis explains by the same rule
                edges = edge_tolerance(scene, bits=0) if pack else made.get("edges")
                # this image's command, judging it as here: the case's reference (a pack's: phongref's
                # rasterizer, no edge allowance; one compare does not offer, mitsuba-bsdf: the rasterizer,
                # which the suite holds to it), encoding and thresholds, its overrides and shading
                scene_word, sets = case_words(case)
                against = case.reference if not pack and case.reference in REFERENCES else "raster"
                command = compare_command(scene_word, command_path(path), reference=against,
                                          encoding=encoding, thresholds=threshold, flags=sets,
                                          **({"snap_bits": 0} if pack else {}))
                result.diagnosis = [d.with_command(command).as_json() for d in diagnose_image(
                    scene, cand, ref, thresholds=threshold, reference_bits=bits, failures=result.failures,
                    tolerance=edges, image_only=light)]
                if light:
                    result.reason += " " + NO_DIAGNOSIS[0].upper() + NO_DIAGNOSIS[1:] + "."
            except ImportError:  # a mesh this install cannot read without the render extra
                if not light:
                    raise
                result.reason += (" Not diagnosed: reading this case's scene needs phongref's 'render' extra "
                                  "(pip install 'phongref[render]').")
        result.verdict = verdict_line(result.failures, result.diagnosis)
        if keep_images:
            result.images = {"test": cand.pixels, "reference": ref, "error": m["error_map"], "ssim": m["ssim_map"]}
    except (BackendError, SceneError) as exc:  # bad input is its own message; a reference that failed says so
        result.error = str(exc) if isinstance(exc, SceneError) else f"the reference did not render: {exc}"
        result.failures = [result.error]
        result.passed = False
        result.verdict = f"ERROR: {result.error}"
    result.seconds = time.perf_counter() - t0
    return result


def candidate_plan(cases, candidates, *, suite_cases=None, pack=None) -> str:
    """What ``validate --candidates`` will judge, said before it starts (it counts what it judges)."""
    from collections import Counter

    def counted(n: int, one: str, many: str) -> str:
        return f"{n} {one if n == 1 else many}"

    images = len({(c.name, c.shading) for c in cases})
    n_images = counted(images, "candidate image", "candidate images")
    if pack is not None:
        return (f"checking {n_images} in {Path(candidates).name} against the stored references of "
                f"the pack {Path(pack).name} ({counted(images, 'comparison', 'comparisons')}; no renderer needed)")
    refs = Counter(c.reference for c in cases)
    rest = 0 if suite_cases is None else len(suite_cases) - len(cases)
    left = ("; " + counted(rest, "case of the suite is not an agreement case",
                           "cases of the suite are not agreement cases") + " and not judged") if rest > 0 else ""
    return (f"checking {n_images} in {Path(candidates).name}: {counted(len(cases), 'comparison', 'comparisons')} "
            f"(references: {', '.join(f'{r} {n}' for r, n in refs.items())}){left}")


def run_candidates(cases, candidates: str | Path, *, encoding: str = "auto", keep_images: bool = True,
                   progress=None, known=None, diagnose: bool | None = True) -> list:
    """:func:`run_candidate` for every agreement case of ``cases`` (suite cases, or a pack's
    :class:`PackCase` list; ``progress(i, case)`` before each). The candidate folder is scanned
    first (:func:`scan_candidates`: a warning for each file no case reads; ``known``: every case a
    file may be meant for, default ``cases``; :func:`check_candidates` first)."""
    candidates = check_candidates(candidates)
    given = list(cases)
    cases = [c for c in given if isinstance(c, PackCase) or is_agreement(c)]
    if not cases:
        raise SceneError("cases", f"{len(given)} cases", "hold no agreement case (one that must match its "
                         "references) to check")
    files = scan_candidates(candidates, cases, known=known)
    results = []
    for i, case in enumerate(cases):
        if progress is not None:
            progress(i, case)
        results.append(run_candidate(case, candidates, encoding=encoding, keep_images=keep_images,
                                     path=files[(case.name, case.shading)], diagnose=diagnose))
    return results
