"""Numerical stability at the extremes: where single and double precision stop being a reference.

Each study renders a family of scenes along one parameter in both precisions and
measures against a float64 reference that is free of the extreme (the same scene
at the origin, at unit scale, …). Every image is also counted for NaN and Inf.

* ``offset``: a sphere translated far from the origin (camera and light with it),
  1e0 … 1e8, in single precision with ``render.origin = "world"`` and ``"camera"`` and in
  double precision (world): agreement with the sphere at the origin, coverage IoU, and
  coverage cracks / double hits.
* ``scale``: the whole scene scaled by 1e-6 … 1e6.
* ``depth``: two parallel quads a relative gap of 1e-4 apart, near/far ratio 1e2 … 1e7:
  the fraction of pixels where the farther quad wins (z-fighting), per depth mode.
* ``shading``: shininess 0 … 1e18 (the largest a scene accepts), Blinn with the light opposite the viewer, grazing
  light, a point light on the surface, zero-length and non-unit file normals.
* ``geometry``: zero-area and needle triangles, duplicate vertices.
* ``camera``: fields of view 1e-3° … 179.9°, a 1×1 image, a large image.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields, replace

import numpy as np

from .errors import SceneWarning
from .meshes import Mesh, generate
from .metrics import LSB, coverage_iou
from .normals import WEIGHTINGS
from .scene import DEPTHS, PRECISIONS, Camera, Light, Material, RenderSettings, Scene, SceneObject, Transform

__all__ = ["StressRow", "offset_scene", "run_stress", "first_degraded", "STUDIES", "OFFSET_SETTINGS"]

SPHERE = {"generator": "icosphere", "subdivisions": 3}
#: (precision, render.origin) of the offset study: the problem, the remedy, and the exact baseline.
OFFSET_SETTINGS = (("single", "world"), ("single", "camera"), ("double", "world"))


@dataclass
class StressRow:
    """One image of the stress study: its study, parameter value, setting and what was measured."""

    study: str
    parameter: str
    value: object
    precision: str
    nan: int
    origin: str | None = None
    depth: str | None = None
    within_1lsb: float | None = None
    max_abs: float | None = None
    iou: float | None = None
    cracks: int | None = None
    doubles: int | None = None
    zfight: float | None = None
    covered: float | None = None

    @property
    def degraded(self) -> bool:
        """Fewer than 99 % of pixels within 1/255, any crack, double hit, z-fighting pixel or NaN/Inf."""
        return ((self.within_1lsb is not None and self.within_1lsb < 0.99) or bool(self.cracks)
                or bool(self.doubles) or bool(self.zfight) or self.nan > 0)

    def as_json(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _render(scene: Scene, precision: str, **kw):
    from .backends import render

    return render(scene, precision=precision, **kw)


def _nan(image) -> int:
    return int(np.sum(~np.isfinite(image)))


def _agree(image, reference) -> tuple[float, float]:
    err = np.abs(np.clip(image, 0, 1) - np.clip(reference, 0, 1)).max(axis=-1)
    err = np.where(np.isfinite(err), err, 1.0)
    return float(np.mean(err <= LSB + 1e-9)), float(err.max())


def offset_scene(offset=0.0, scale=1.0, size=96) -> Scene:
    o = np.array([offset, 0.0, 0.0])
    cam = Camera(eye=tuple(o + scale * np.array([0.0, 0.4, 3.2])), target=tuple(o), fov_y=45.0,
                 near=0.1 * scale, far=100.0 * scale, width=size, height=size)
    light = Light(kind="point", position=tuple(o + scale * np.array([2.0, 2.0, 3.0])), ambient=(0.1, 0.1, 0.1))
    obj = SceneObject(mesh=SPHERE, normals="analytic", transform=Transform(translate=tuple(o), scale=scale),
                      material=Material(diffuse=(0.7, 0.3, 0.3)))
    return Scene(camera=cam, lights=(light,), objects=(obj,))


def _sweep(study: str, values, make_scene, settings, measure=None, size: int = 96) -> list[StressRow]:
    """Render ``make_scene(v)`` in each (precision, origin) setting against the float64 sphere at
    the origin, unit scale (``origin = None``: the scene's default)."""
    from .references import coverage_mask

    base = offset_scene(size=size)
    reference = _render(base, "double")
    ref_mask = coverage_mask(base.with_render(precision="double"), "raster")
    rows = []
    for v in values:
        scene = make_scene(v)
        for p, origin in settings:
            s = scene.with_render(precision=p, origin=origin)
            img = _render(s, p)
            within, err = _agree(img, reference)
            row = StressRow(study=study, parameter=study, value=v, precision=p, origin=origin,
                            within_1lsb=within, max_abs=err, nan=_nan(img),
                            iou=coverage_iou(coverage_mask(s, "raster"), ref_mask))
            if measure:
                for key, value in measure(s).items():
                    setattr(row, key, value)
            rows.append(row)
    return rows


def _coverage_faults(scene: Scene) -> dict:
    from .raster.pipeline import coverage_counts

    front, back = coverage_counts(scene)
    return {"cracks": int(np.sum(((front + back) > 0) & (front != back))),
            "doubles": int(np.sum((front > 1) | (back > 1)))}


def study_offset(values=(1e0, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8), *, settings=OFFSET_SETTINGS, size: int = 96):
    """The sphere, its camera and light translated by each offset, in each (precision, origin) setting."""
    return _sweep("offset", values, lambda v: offset_scene(offset=v, size=size), settings,
                  measure=_coverage_faults, size=size)


def study_scale(values=(1e-6, 1e-4, 1e-2, 1e0, 1e2, 1e4, 1e6)) -> list[StressRow]:
    return _sweep("scale", values, lambda v: offset_scene(scale=v), [(p, None) for p in PRECISIONS])


def _quad(z: float, half: float) -> Mesh:
    V = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    return Mesh(V, np.array([[0, 1, 2], [0, 2, 3]]), None, None, "quad")


def study_depth(values=(1e2, 1e3, 1e4, 1e5, 1e6, 1e7), gap: float = 1e-4, modes=DEPTHS):
    """Z-fighting of two parallel quads at the geometric middle of [near, far], a relative gap apart."""
    rows = []
    near = 0.01
    for ratio in values:
        far = near * ratio
        d = np.sqrt(near * far)
        lam = Light(kind="directional", direction=(0, 0, -1), ambient=(1, 1, 1), diffuse=(0, 0, 0), specular=(0, 0, 0))
        red = Material(ambient=(1, 0, 0), diffuse=(0, 0, 0), specular=(0, 0, 0))
        blue = Material(ambient=(0, 0, 1), diffuse=(0, 0, 0), specular=(0, 0, 0))
        # the farther quad first: at a depth tie the lower primitive id (the wrong one) wins
        objs = (SceneObject(mesh=_quad(-d * (1 + gap), d), normals="face", material=blue),
                SceneObject(mesh=_quad(-d, d), normals="face", material=red))
        cam = Camera(eye=(0, 0, 0), target=(0, 0, -1), fov_y=40.0, near=near, far=far, width=64, height=64)
        for mode in modes:
            scene = Scene(camera=cam, lights=(lam,), objects=objs, render=RenderSettings(depth=mode))
            for p in PRECISIONS:
                img = _render(scene, p)
                rows.append(StressRow(study="depth", parameter="near/far ratio", value=ratio, precision=p,
                                      depth=mode, zfight=float(np.mean(img[..., 2] > 0.5)), nan=_nan(img)))
    return rows


def _plane_scene(*, light: Light, material: Material, normals=None, specular="phong", points=None) -> Scene:
    V = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    N = np.tile([0.0, 0.0, 1.0], (4, 1)) if normals is None else normals
    mesh = Mesh(V if points is None else points, np.array([[0, 1, 2], [0, 2, 3]]), N, None, "plane")
    return Scene(camera=Camera(eye=(0.3, 0.2, 3.0), width=48, height=48), lights=(light,),
                 objects=(SceneObject(mesh=mesh, normals="file", material=material),),
                 render=RenderSettings(specular=specular, cull="none"))


def study_shading() -> list[dict]:
    rows = []
    point = Light(kind="point", position=(0.2, 0.3, 1.0), ambient=(0.1, 0.1, 0.1))
    cases = [(f"shininess {a:g}", _plane_scene(light=point, material=Material(shininess=a)))
             for a in (0.0, 1.0, 1e2, 1e4, 1e6, 1e18)]
    cases += [
        ("blinn, light opposite the viewer", _plane_scene(
            light=Light(kind="directional", direction=(0.3, 0.2, 3.0)), material=Material(), specular="blinn")),
        ("grazing light (n·l = 0)", _plane_scene(light=Light(kind="directional", direction=(1, 0, 0)),
                                                 material=Material())),
        ("point light on the surface", _plane_scene(light=Light(kind="point", position=(1.0, 1.0, 0.0)),
                                                    material=Material())),
        ("zero-length file normals", _plane_scene(light=point, material=Material(), normals=np.zeros((4, 3)))),
        ("non-unit file normals", _plane_scene(light=point, material=Material(),
                                               normals=np.tile([0.0, 0.0, 5.0], (4, 1)))),
    ]
    for name, scene in cases:
        ref = _render(scene, "double")
        for p in PRECISIONS:
            img = _render(scene, p)
            within, err = _agree(img, ref)
            rows.append(StressRow(study="shading", parameter="case", value=name, precision=p,
                                  within_1lsb=within, max_abs=err, nan=_nan(img) + _nan(ref)))
    return rows


def study_geometry() -> list[dict]:
    rng = np.random.default_rng(0)
    base = generate(SPHERE)
    V, F = base.vertices, base.faces
    # zero-area (repeated vertex), collinear needles, duplicate vertices
    extra_v = np.vstack([V, V[:50], V[:50] + 1e-7 * rng.normal(size=(50, 3))])
    n = len(V)
    needles = np.stack([np.arange(n, n + 50), np.arange(n + 50, n + 100), np.arange(0, 50)], -1)
    zero = np.stack([np.arange(50), np.arange(50), np.arange(1, 51)], -1)
    mesh = Mesh(extra_v, np.vstack([F, needles, zero]), None, None, "degenerate")
    rows = []
    with warnings.catch_warnings():  # its zero-area faces are the study's point, not the user's input
        warnings.simplefilter("ignore", SceneWarning)
        for normals in (*WEIGHTINGS, "face"):
            scene = replace(offset_scene(), objects=(SceneObject(mesh=mesh, normals=normals),))
            ref = _render(scene, "double")
            for p in PRECISIONS:
                img = _render(scene, p)
                within, err = _agree(img, ref)
                rows.append(StressRow(study="geometry", parameter="degenerate triangles, normals", value=normals,
                                      precision=p, within_1lsb=within, max_abs=err, nan=_nan(img)))
    return rows


def study_camera(large: int = 2048) -> list[dict]:
    rows = []
    for fov in (1e-3, 1.0, 60.0, 170.0, 179.9):
        s = offset_scene()
        dist = 1.0 / np.tan(np.radians(fov) / 2) * 1.2 + 1.5
        scene = replace(s, camera=replace(s.camera, fov_y=fov, eye=(0.0, 0.0, float(dist)), far=float(dist) * 10))
        ref = _render(scene, "double")
        for p in PRECISIONS:
            img = _render(scene, p)
            within, err = _agree(img, ref)
            rows.append(StressRow(study="camera", parameter="fov_y", value=fov, precision=p,
                                  within_1lsb=within, max_abs=err, nan=_nan(img)))
    for size in (1, large):
        scene = offset_scene(size=size)
        for p in PRECISIONS:
            img = _render(scene, p)
            rows.append(StressRow(study="camera", parameter="image size", value=size, precision=p,
                                  nan=_nan(img), covered=float(np.mean(img.max(-1) > 0))))
    return rows


STUDIES = {"offset": study_offset, "scale": study_scale, "depth": study_depth, "shading": study_shading,
           "geometry": study_geometry, "camera": study_camera}


def first_degraded(rows: list[StressRow], study: str, precision: str, *, depth: str | None = None,
                   origin: str | None = None) -> object:
    """The first parameter value at which the result degrades (None if it never does; see
    :attr:`StressRow.degraded`)."""
    for r in rows:
        if r.study != study or r.precision != precision or (depth and r.depth != depth) \
                or (origin and r.origin != origin):
            continue
        if r.degraded:
            return r.value
    return None


def run_stress(*, quick: bool = False) -> dict:
    """Every study; returns ``{"rows": [row dicts], "nan_total", "images", "breaks": [...]}``."""
    rows: list[StressRow] = []
    for name, fn in STUDIES.items():
        rows += fn(large=1024) if (quick and name == "camera") else fn()
    breaks = [{"study": "offset", "precision": p, "origin": o, "depth": None,
               "first_degraded": first_degraded(rows, "offset", p, origin=o)} for p, o in OFFSET_SETTINGS]
    breaks += [{"study": "scale", "precision": p, "origin": None, "depth": None,
                "first_degraded": first_degraded(rows, "scale", p)} for p in PRECISIONS]
    for mode in DEPTHS:
        for p in PRECISIONS:
            breaks.append({"study": "depth", "precision": p, "origin": None, "depth": mode,
                           "first_degraded": first_degraded(rows, "depth", p, depth=mode)})
    return {"rows": [r.as_json() for r in rows], "nan_total": int(sum(r.nan for r in rows)), "images": len(rows),
            "breaks": breaks}
