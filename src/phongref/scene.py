"""The scene model: camera, render settings, lights, objects and materials (the nouns).

Contract
--------
A scene is plain frozen dataclasses whose ``__post_init__`` validates every field and
raises :class:`~phongref.errors.SceneError` (a ``ValueError``) naming the field and the
value; :func:`check_number` is the one number check of the package. The nouns sit at the
bottom of the package: this module imports no engine, no mesh reader and not the scene
checks (``import phongref.scene`` loads neither Dr.Jit nor trimesh). Reading a TOML file or a
dictionary into these nouns, with the scene's warnings, is :mod:`phongref.loader`
(``phongref.load_scene``, ``phongref.scene_from_dict``).
"""

from __future__ import annotations

import json
import math
import re
import sys
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SceneError
from .modes import MODES, SHADINGS

__all__ = [
    "Camera", "RenderSettings", "Light", "Material", "Transform", "SceneObject", "Scene",
    "check_number", "MAX_SAMPLES", "MAX_SIDE", "OPTIONS", "option_values", "toml_text",
]

#: Largest number of samples (width × height × ssaa²) one frame may hold. The
#: visibility buffer costs 8 bytes a sample; 2**26 samples is 512 MiB.
MAX_SAMPLES = 1 << 26
#: Largest image side in samples (width × ssaa, height × ssaa).
MAX_SIDE = 16384
#: Largest magnitude of any number in a scene (products of two stay far from overflow).
MAX_MAGNITUDE = 1e18
#: Smallest magnitude of a number the camera or a transform divides by (fov_y, ortho_height,
#: near, each scale factor): its reciprocal stays within MAX_MAGNITUDE (5e-324 once divided by zero).
MIN_MAGNITUDE = 1.0 / MAX_MAGNITUDE

SPECULARS = ("phong", "blinn")
INTERPOLATIONS = ("perspective", "affine")
PRECISIONS = ("single", "double")
PROJECTIONS = ("perspective", "orthographic")
LIGHT_KINDS = ("point", "directional")
NORMALS = ("auto", "file", "face", "uniform", "area", "angle", "analytic")
ORIENTS = ("keep", "outward")
FLAT_PER = ("triangle", "polygon")
CULLS = ("back", "none")
DEPTHS = ("standard", "reversed", "linear")
#: The values of ``render.flat_at`` that name a provoking vertex (a triangle's first or last corner).
PROVOKING = ("first", "last")
FLAT_AT = ("centroid", *PROVOKING, "fragment")
VIEWERS = ("auto", "local", "infinite")
SPECULAR_NORMALIZATIONS = ("none", "energy", "brdf")
PIXEL_OFFSETS = (0.5, 0.0)
FALLOFFS = ("none", "inverse_square")
ORIGINS = ("camera", "world")
GOURAUD_CLAMPS = ("pixel", "vertex")
FLAT_NORMALS = ("face", "vertex")
FRESNELS = ("none", "schlick")
#: Largest ``render.snap_bits``: window coordinates on a grid of 2^-16 pixel.
MAX_SNAP_BITS = 16
#: The (kc, kl, kq) that ``falloff = "inverse_square"`` spells.
INVERSE_SQUARE = (0.0, 0.0, 1.0)
#: The fields of a light that are conventions (what a backend declares it honours), not its data.
LIGHT_OPTIONS = ("kind", "falloff", "attenuation", "attenuate_ambient")


def toml_text(value, *, bare: bool = False) -> str:
    """``value`` as a scene file writes it (TOML): ``true``, ``3``, ``0.5``, ``"phong"``, ``[0.0, 0.0, 1.0]``,
    ``{ kind = "point" }``: how scene files, the values a backend honours, profile tables, the report and
    ``--set`` spell a value (a :class:`SceneError` shows the offending value itself as Python's repr).
    ``bare``: a plain word at the top unquoted, as the CLI reads bare words as strings (never one that
    would read back as a bool or a number)."""
    if isinstance(value, str) and bare and re.fullmatch(r"[A-Za-z][A-Za-z0-9_ -]*", value) \
            and value.lower() not in ("true", "false", "inf", "nan"):
        return value
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, str):  # a TOML basic string: JSON's escapes, characters beyond ASCII as they are
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007F")
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_text(x) for x in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k if re.fullmatch(r'[A-Za-z0-9_-]+', str(k)) else toml_text(str(k))} = "
                                f"{toml_text(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


# ---- field checks (each names the field and the value) ----------------------

def check_number(path: str, value, *, lo=None, hi=None, lo_open=False, integer=False) -> float:
    """A finite number within ±MAX_MAGNITUDE and the bounds; a SceneError naming ``path`` and the value as given."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SceneError(path, value, "expected a number")
    given = value.item() if isinstance(value, (np.integer, np.floating)) else value  # errors echo what was written
    value = float(value)
    if not math.isfinite(value):
        raise SceneError(path, given, "must be finite")
    if abs(value) > MAX_MAGNITUDE:
        raise SceneError(path, given, f"must be within ±{MAX_MAGNITUDE:g}")
    if integer and value != int(value):
        raise SceneError(path, given, "expected an integer")
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise SceneError(path, given, f"must be {'>' if lo_open else '>='} {lo:g}")
    if hi is not None and value > hi:
        raise SceneError(path, given, f"must be <= {hi:g}")
    return int(value) if integer else value


def _not_tiny(path: str, value: float) -> None:
    """A non-zero number (checked by :func:`check_number`) that is divided by: at least MIN_MAGNITUDE."""
    if abs(value) < MIN_MAGNITUDE:
        raise SceneError(path, value, f"must be at least {MIN_MAGNITUDE:g} in magnitude (its reciprocal is used)")


def _vec3(path: str, value, *, nonneg=False, expected: str = "expected a list of 3 numbers") -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise SceneError(path, value, expected)
    out = tuple(check_number(f"{path}[{i}]", v, lo=0.0 if nonneg else None) for i, v in enumerate(value))
    return out  # type: ignore[return-value]


def _colour(path: str, value) -> tuple[float, float, float]:
    """An RGB colour ≥ 0: three numbers, or one number meaning grey (``0.2`` is ``[0.2, 0.2, 0.2]``)."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        value = (check_number(path, value, lo=0.0),) * 3
    return _vec3(path, value, nonneg=True, expected="expected a list of 3 numbers (RGB), or one number (grey)")


def _choice(path: str, value, allowed) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise SceneError(path, value, "expected one of " + ", ".join(repr(a) for a in allowed))
    return value


def _bool(path: str, value) -> bool:
    if not isinstance(value, bool):
        raise SceneError(path, value, "expected true or false")
    return value


def _is_mesh(value) -> bool:
    """Whether ``value`` is a :class:`phongref.meshes.Mesh`. Looked up, not imported: mesh
    reading sits above the nouns, and a Mesh can exist only once its module is loaded."""
    meshes = sys.modules.get(f"{__package__}.meshes")
    return meshes is not None and isinstance(value, meshes.Mesh)


# ---- the nouns ---------------------------------------------------------------

@dataclass(frozen=True)
class Camera:
    """A pinhole (perspective) or orthographic camera, OpenGL conventions.

    The camera looks from ``eye`` towards ``target``; ``up`` fixes the roll.
    ``fov_y`` is the full vertical field of view in degrees (perspective);
    ``ortho_height`` the visible height in world units (orthographic).
    ``width`` × ``height`` is the output image size in pixels.
    """

    projection: str = "perspective"
    eye: tuple[float, float, float] = (0.0, 0.0, 3.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov_y: float = 60.0
    ortho_height: float = 2.0
    near: float = 0.1
    far: float = 100.0
    width: int = 256
    height: int = 256

    def __post_init__(self):
        p = "camera"
        set_ = object.__setattr__
        set_(self, "projection", _choice(f"{p}.projection", self.projection, PROJECTIONS))
        for name in ("eye", "target", "up"):
            set_(self, name, _vec3(f"{p}.{name}", getattr(self, name)))
        set_(self, "fov_y", check_number(f"{p}.fov_y", self.fov_y, lo=0.0, lo_open=True))
        if self.fov_y >= 180.0:
            raise SceneError(f"{p}.fov_y", self.fov_y, "must be < 180 degrees")
        set_(self, "ortho_height", check_number(f"{p}.ortho_height", self.ortho_height, lo=0.0, lo_open=True))
        set_(self, "near", check_number(f"{p}.near", self.near, lo=0.0, lo_open=True))
        set_(self, "far", check_number(f"{p}.far", self.far, lo=0.0, lo_open=True))
        for name in ("fov_y", "ortho_height", "near"):
            _not_tiny(f"{p}.{name}", getattr(self, name))
        if not self.far > self.near:
            raise SceneError(f"{p}.far", self.far, f"must be greater than camera.near = {self.near:g}")
        for name in ("width", "height"):
            set_(self, name, check_number(f"{p}.{name}", getattr(self, name), lo=1, hi=MAX_SIDE, integer=True))
        view = np.subtract(self.target, self.eye)
        if not np.linalg.norm(view) > 0.0:
            raise SceneError(f"{p}.eye", self.eye, "equals camera.target: the view direction is undefined")
        up = np.asarray(self.up)
        if not np.linalg.norm(up) > 0.0:
            raise SceneError(f"{p}.up", self.up, "is the zero vector")
        side = np.cross(view / np.linalg.norm(view), up / np.linalg.norm(up))
        if np.linalg.norm(side) < 1e-9:
            raise SceneError(f"{p}.up", self.up, "is parallel to the view direction (camera.target - camera.eye)")

    @property
    def aspect(self) -> float:
        return self.width / self.height


@dataclass(frozen=True)
class RenderSettings:
    """How to render: shading mode, specular form, interpolation, sampling, precision.

    Options beyond the scene-file minimum: ``cull`` (``"back"`` drops
    triangles facing away from the camera, as OpenGL with ``GL_CULL_FACE``;
    ``"none"`` keeps them), ``renormalize`` (Phong shading renormalizes the
    interpolated normal; switching it off only shows why it must), ``clamp``
    (clamp each sample to [0, 1] before the SSAA box filter, like a fixed-point
    framebuffer) and ``highlight_guard`` (spec = 0 where n·l ≤ 0; the seed's own
    shaders have no such guard, so their equivalent setting switches it off) and
    ``depth`` (the depth-test quantity: ``"standard"`` window z, ``"reversed"``
    near/w with greater winning, ``"linear"`` eye depth w) and ``origin``
    (``"camera"``: positions, lights and the eye are made relative to the eye in
    float64 before anything is cast to the working precision, so single precision
    only sees camera-scale numbers; ``"world"`` renders in world coordinates, which
    shows what single precision loses far from the origin — docs/stability.md).
    Conventions other renderers choose differently, modelled so that their images can
    be explained (``phongref compare --diagnose``): ``flat_at`` (where flat shading evaluates the model: ``"centroid"``, or the
    triangle's ``"first"`` / ``"last"`` vertex, or ``"fragment"``: at every sample's own position,
    as GLSL derivative normals and three.js ``flatShading`` do — always with the face normal, or
    the polygon's Newell normal under ``flat_per = "polygon"``),
    ``pixel_offset`` (where a sample lies in its pixel: ``0.5`` its centre, ``0.0`` its
    top-left corner), ``two_sided`` (a sample of a back-facing triangle — clockwise in the
    window, i.e. facing away from the viewer — is lit with −n, as OpenGL's
    ``GL_LIGHT_MODEL_TWO_SIDE``; Gouraud evaluates the vertex colours for −n too and a back
    face interpolates those; visible only with ``cull = "none"``), ``viewer`` (``"auto"``: at
    the eye for a perspective camera, at infinity for an orthographic one; ``"local"``:
    v = normalize(eye − p) under either projection; ``"infinite"``: v = −view direction under
    either, OpenGL's fixed-function default) and ``specular_normalization`` (``"energy"``
    multiplies the specular term by (α + 2)/(2π) for Phong's v·r, (α + 8)/(8π) for Blinn's n·h;
    ``"brdf"`` by (α + 2)/8, three.js's ``BRDF_BlinnPhong`` with its π-scaled light intensity),
    ``gouraud_clamp`` (``"pixel"``: each sample clamped after interpolation; ``"vertex"``: each
    Gouraud vertex colour clamped to [0, 1] before it, as OpenGL's fixed function),
    ``flat_normal`` (``"face"``; ``"vertex"``: flat shading lit with the provoking vertex's own
    smooth normal, which needs ``flat_at = "first"`` or ``"last"``), ``specular_nl`` (the
    specular term times max(0, n·l)), ``fresnel`` (``"schlick"``: Rs replaced by
    F = Rs + (1 − Rs)(1 − v·h)^5 per channel) and ``snap_bits`` (window coordinates snapped to a
    grid of 2^-N pixel before coverage, depth and interpolation, as GPUs do; 0: no snapping).
    """

    shading: str = "phong"
    specular: str = "phong"
    interpolation: str = "perspective"
    ssaa: int = 1
    precision: str = "single"
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cull: str = "back"
    renormalize: bool = True
    clamp: bool = True
    highlight_guard: bool = True
    depth: str = "standard"
    flat_at: str = "centroid"
    pixel_offset: float = 0.5
    origin: str = "camera"
    two_sided: bool = False
    viewer: str = "auto"
    specular_normalization: str = "none"
    gouraud_clamp: str = "pixel"
    flat_normal: str = "face"
    specular_nl: bool = False
    fresnel: str = "none"
    snap_bits: int = 0

    def __post_init__(self):
        p = "render"
        set_ = object.__setattr__
        set_(self, "shading", _choice(f"{p}.shading", self.shading, SHADINGS))
        set_(self, "specular", _choice(f"{p}.specular", self.specular, SPECULARS))
        set_(self, "interpolation", _choice(f"{p}.interpolation", self.interpolation, INTERPOLATIONS))
        set_(self, "ssaa", check_number(f"{p}.ssaa", self.ssaa, lo=1, hi=16, integer=True))
        set_(self, "precision", _choice(f"{p}.precision", self.precision, PRECISIONS))
        set_(self, "background", _vec3(f"{p}.background", self.background))
        set_(self, "cull", _choice(f"{p}.cull", self.cull, CULLS))
        set_(self, "renormalize", _bool(f"{p}.renormalize", self.renormalize))
        set_(self, "clamp", _bool(f"{p}.clamp", self.clamp))
        set_(self, "highlight_guard", _bool(f"{p}.highlight_guard", self.highlight_guard))
        set_(self, "depth", _choice(f"{p}.depth", self.depth, DEPTHS))
        set_(self, "flat_at", _choice(f"{p}.flat_at", self.flat_at, FLAT_AT))
        offset = check_number(f"{p}.pixel_offset", self.pixel_offset)
        if offset not in PIXEL_OFFSETS:
            raise SceneError(f"{p}.pixel_offset", self.pixel_offset, "expected 0.5 (pixel centres) or 0.0 (corners)")
        set_(self, "pixel_offset", offset)
        set_(self, "origin", _choice(f"{p}.origin", self.origin, ORIGINS))
        set_(self, "two_sided", _bool(f"{p}.two_sided", self.two_sided))
        set_(self, "viewer", _choice(f"{p}.viewer", self.viewer, VIEWERS))
        set_(self, "specular_normalization", _choice(f"{p}.specular_normalization", self.specular_normalization,
                                                     SPECULAR_NORMALIZATIONS))
        set_(self, "gouraud_clamp", _choice(f"{p}.gouraud_clamp", self.gouraud_clamp, GOURAUD_CLAMPS))
        set_(self, "flat_normal", _choice(f"{p}.flat_normal", self.flat_normal, FLAT_NORMALS))
        if self.flat_normal == "vertex" and self.flat_at not in PROVOKING:
            raise SceneError(f"{p}.flat_normal", self.flat_normal, "lights flat shading with the provoking "
                             f"vertex's own normal: it needs render.flat_at = 'first' or 'last' (not {self.flat_at!r})")
        set_(self, "specular_nl", _bool(f"{p}.specular_nl", self.specular_nl))
        set_(self, "fresnel", _choice(f"{p}.fresnel", self.fresnel, FRESNELS))
        set_(self, "snap_bits", check_number(f"{p}.snap_bits", self.snap_bits, lo=0, hi=MAX_SNAP_BITS, integer=True))
        if not self.renormalize and "normal" not in MODES[self.shading].interpolates:
            import warnings

            from .errors import SceneWarning

            warnings.warn(f"{p}.renormalize = false has no effect in {self.shading} shading: only a mode that "
                          "interpolates normals (phong) renormalizes them", SceneWarning, stacklevel=2)


@dataclass(frozen=True)
class Light:
    """A point light (``position``) or a directional light (``direction`` it travels).

    ``ambient``, ``diffuse`` and ``specular`` are La, Ld and Ls (linear RGB; one number
    means grey). ``falloff``: ``"none"`` (no distance attenuation, the default) or, for a
    point light, ``"inverse_square"`` (its diffuse and specular terms scaled by 1/d², d the
    distance from the light to the surface point; the ambient term is not).
    ``attenuation = (kc, kl, kq)`` (point lights; none by default): diffuse and specular scaled by
    1/(kc + kl·d + kq·d²), each coefficient ≥ 0 and not all 0 (``falloff = "inverse_square"`` is
    the spelling of (0, 0, 1); both given must agree); ``attenuate_ambient``: that factor scales
    the light's ambient term too (OpenGL's fixed function).
    """

    kind: str = "point"
    position: tuple[float, float, float] | None = None
    direction: tuple[float, float, float] | None = None
    ambient: tuple[float, float, float] = (0.0, 0.0, 0.0)
    diffuse: tuple[float, float, float] = (1.0, 1.0, 1.0)
    specular: tuple[float, float, float] = (1.0, 1.0, 1.0)
    falloff: str = "none"
    attenuation: tuple[float, float, float] | None = None
    attenuate_ambient: bool = False
    where: str = field(default="light", compare=False, repr=False)

    def __post_init__(self):
        p = self.where
        set_ = object.__setattr__
        set_(self, "kind", _choice(f"{p}.kind", self.kind, LIGHT_KINDS))
        if self.kind == "point":
            if self.position is None:
                raise SceneError(f"{p}.position", None, "a point light needs a position")
            set_(self, "position", _vec3(f"{p}.position", self.position))
        else:
            if self.direction is None:
                raise SceneError(f"{p}.direction", None, "a directional light needs a direction")
            set_(self, "direction", _vec3(f"{p}.direction", self.direction))
            if not np.linalg.norm(self.direction) > 0.0:
                raise SceneError(f"{p}.direction", self.direction, "is the zero vector")
        for name in ("ambient", "diffuse", "specular"):
            set_(self, name, _colour(f"{p}.{name}", getattr(self, name)))
        set_(self, "falloff", _choice(f"{p}.falloff", self.falloff, FALLOFFS))
        if self.falloff != "none" and self.kind != "point":
            raise SceneError(f"{p}.falloff", self.falloff, "only a point light has a distance to fall off with")
        if self.attenuation is not None:
            k = _vec3(f"{p}.attenuation", self.attenuation, nonneg=True)
            if self.kind != "point":
                raise SceneError(f"{p}.attenuation", self.attenuation, "only a point light has a distance to "
                                 "attenuate with")
            if not any(k):
                raise SceneError(f"{p}.attenuation", self.attenuation, "kc, kl and kq cannot all be 0")
            for i, c in enumerate(k):
                if c:
                    _not_tiny(f"{p}.attenuation[{i}]", c)
            if self.falloff == "inverse_square" and k != INVERSE_SQUARE:
                raise SceneError(f"{p}.attenuation", self.attenuation, "disagrees with falloff = 'inverse_square' "
                                 "(the spelling of attenuation = [0, 0, 1]): give one of them")
            set_(self, "attenuation", k)
        set_(self, "attenuate_ambient", _bool(f"{p}.attenuate_ambient", self.attenuate_ambient))
        if self.attenuate_ambient and self.kind != "point":
            raise SceneError(f"{p}.attenuate_ambient", True, "only a point light has a distance to attenuate with")

    @property
    def attenuation_factors(self) -> tuple[float, float, float] | None:
        """(kc, kl, kq) of the distance attenuation 1/(kc + kl·d + kq·d²), from ``attenuation`` or
        ``falloff = "inverse_square"`` (0, 0, 1); None: no attenuation."""
        if self.attenuation is not None:
            return self.attenuation
        return INVERSE_SQUARE if self.falloff == "inverse_square" else None


@dataclass(frozen=True)
class Material:
    """Phong material: Ra, Rd, Rs (linear RGB; one number means grey) and the shininess exponent α ≥ 0."""

    ambient: tuple[float, float, float] = (0.1, 0.1, 0.1)
    diffuse: tuple[float, float, float] = (0.7, 0.7, 0.7)
    specular: tuple[float, float, float] = (0.5, 0.5, 0.5)
    shininess: float = 32.0
    where: str = field(default="material", compare=False, repr=False)

    def __post_init__(self):
        p = self.where
        set_ = object.__setattr__
        for name in ("ambient", "diffuse", "specular"):
            set_(self, name, _colour(f"{p}.{name}", getattr(self, name)))
        set_(self, "shininess", check_number(f"{p}.shininess", self.shininess, lo=0.0))


@dataclass(frozen=True)
class Transform:
    """Model transform: scale, then rotate (degrees about x, then y, then z), then translate."""

    translate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotate_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: float | tuple[float, float, float] = 1.0
    where: str = field(default="transform", compare=False, repr=False)

    def __post_init__(self):
        p = self.where
        set_ = object.__setattr__
        set_(self, "translate", _vec3(f"{p}.translate", self.translate))
        set_(self, "rotate_deg", _vec3(f"{p}.rotate_deg", self.rotate_deg))
        if isinstance(self.scale, (list, tuple, np.ndarray)):
            s = _vec3(f"{p}.scale", self.scale)
        else:
            s = (check_number(f"{p}.scale", self.scale),) * 3
        if any(c == 0.0 for c in s):
            raise SceneError(f"{p}.scale", self.scale, "must be non-zero")
        per_axis = isinstance(self.scale, (list, tuple, np.ndarray))
        for i, c in enumerate(s):
            _not_tiny(f"{p}.scale[{i}]" if per_axis else f"{p}.scale", c)
        set_(self, "scale", s)

    def matrix(self) -> np.ndarray:
        """The 4×4 float64 model matrix."""
        rx, ry, rz = np.radians(self.rotate_deg)
        cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
        Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
        Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        M = np.eye(4)
        M[:3, :3] = Rz @ Ry @ Rx @ np.diag(self.scale)
        M[:3, 3] = self.translate
        return M


@dataclass(frozen=True)
class SceneObject:
    """One mesh in the scene.

    ``mesh`` is a path (relative to the scene file), a generator table such as
    ``{"generator": "icosphere", "subdivisions": 3}``, or a
    :class:`phongref.meshes.Mesh` built in Python.

    ``material`` is a :class:`Material`, ``"file"`` (the mesh file's materials, an OBJ's
    MTL) or None (the default: the file's materials where its OBJ names an MTL, else
    ``Material()``). ``normals`` picks the vertex normals (``"auto"``: the file's where
    every corner has one, else angle-weighted averages); ``weld`` averages over faces
    sharing a position rather than a vertex index; ``crease_deg`` splits the averages at
    edges at least that sharp (degrees, none by default); ``orient = "outward"`` repairs
    inconsistent or inside-out winding on load; ``flat_per = "polygon"`` shades flat per
    source polygon (its area centroid and Newell normal) instead of per triangle.
    """

    mesh: Any
    normals: str = "auto"
    transform: Transform = field(default_factory=Transform)
    material: Material | str | None = None
    name: str = ""
    weld: bool = True
    crease_deg: float | None = None
    orient: str = "keep"
    flat_per: str = "triangle"
    where: str = field(default="object", compare=False, repr=False)

    def __post_init__(self):
        p = self.where
        set_ = object.__setattr__
        mesh = self.mesh
        if not (isinstance(mesh, (str, dict)) or _is_mesh(mesh)) or (isinstance(mesh, str) and not mesh):
            raise SceneError(f"{p}.mesh", self.mesh, "expected a file path, a generator table or a Mesh")
        if isinstance(self.mesh, str) and "\x00" in self.mesh:
            raise SceneError(f"{p}.mesh", self.mesh, "a file path cannot hold a NUL character")
        set_(self, "normals", _choice(f"{p}.normals", self.normals, NORMALS))
        if not isinstance(self.transform, Transform):
            raise SceneError(f"{p}.transform", self.transform, "expected a Transform")
        if not (self.material is None or self.material == "file" or isinstance(self.material, Material)):
            raise SceneError(f"{p}.material", self.material, "expected a Material (a table) or \"file\"")
        if not isinstance(self.name, str):
            raise SceneError(f"{p}.name", self.name, "expected a string")
        set_(self, "weld", _bool(f"{p}.weld", self.weld))
        if self.crease_deg is not None:
            set_(self, "crease_deg", check_number(f"{p}.crease_deg", self.crease_deg, lo=0.0, hi=180.0, lo_open=True))
            if self.normals in ("file", "face", "analytic"):
                raise SceneError(f"{p}.crease_deg", self.crease_deg, f"splits averaged normals; normals = "
                                 f"{self.normals!r} are not averaged (use 'auto', 'uniform', 'area' or 'angle')")
        set_(self, "orient", _choice(f"{p}.orient", self.orient, ORIENTS))
        set_(self, "flat_per", _choice(f"{p}.flat_per", self.flat_per, FLAT_PER))


@dataclass(frozen=True)
class Scene:
    """A complete scene: one camera, render settings, lights and objects."""

    camera: Camera = field(default_factory=Camera)
    render: RenderSettings = field(default_factory=RenderSettings)
    lights: tuple[Light, ...] = ()
    objects: tuple[SceneObject, ...] = ()
    base_dir: Path = field(default_factory=Path.cwd, compare=False)
    name: str = "scene"

    def __post_init__(self):
        object.__setattr__(self, "lights", tuple(self.lights))
        object.__setattr__(self, "objects", tuple(self.objects))
        if not self.objects:
            raise SceneError("objects", [], "a scene needs at least one object")
        for i, light in enumerate(self.lights):
            if not isinstance(light, Light):
                raise SceneError(f"lights[{i}]", light, "expected a Light")
        for i, obj in enumerate(self.objects):
            if not isinstance(obj, SceneObject):
                raise SceneError(f"objects[{i}]", obj, "expected a SceneObject")
        k = self.render.ssaa
        samples = self.camera.width * self.camera.height * k * k
        if samples > MAX_SAMPLES or max(self.camera.width, self.camera.height) * k > MAX_SIDE:
            raise SceneError(
                "camera.width × camera.height × render.ssaa²",
                f"{self.camera.width}×{self.camera.height}×{k}²",
                f"{samples} samples exceed the memory bound of {MAX_SAMPLES} samples "
                f"(and {MAX_SIDE} per side); lower the resolution or the SSAA factor",
            )

    @property
    def local_viewer(self) -> bool:
        """Whether the viewer is at the eye, v = normalize(eye − p), rather than at infinity,
        v = −view direction (``render.viewer``; ``"auto"``: at the eye for a perspective camera)."""
        viewer = self.render.viewer
        return viewer == "local" or (viewer == "auto" and self.camera.projection == "perspective")

    @property
    def back_faces_lit(self) -> bool:
        """Whether back-facing triangles are drawn and lit with −n (``render.two_sided`` with ``cull = "none"``)."""
        return self.render.two_sided and self.render.cull == "none"

    def changed(self, *, camera: Camera | None = None, lights=None, materials=None, **render) -> "Scene":
        """A copy with a per-frame change: another camera, lights, materials (one per object) or
        ``[render]`` fields (what :meth:`phongref.Renderer.render` takes)."""
        scene = self
        if camera is not None:
            if not isinstance(camera, Camera):
                raise SceneError("camera", camera, "expected a Camera")
            scene = replace(scene, camera=camera)
        if lights is not None:
            if isinstance(lights, Light):
                lights = (lights,)
            scene = replace(scene, lights=tuple(lights))
        if materials is not None:
            if isinstance(materials, Material):
                materials = (materials,)
            materials = tuple(materials)
            if len(materials) != len(scene.objects):
                raise SceneError("materials", f"{len(materials)} materials",
                                 f"expected one per object ({len(scene.objects)})")
            for i, m in enumerate(materials):
                if not isinstance(m, Material):
                    raise SceneError(f"materials[{i}]", m, "expected a Material")
            scene = replace(scene, objects=tuple(replace(o, material=m) for o, m in zip(scene.objects, materials)))
        return scene.with_render(**render)

    def with_render(self, **overrides) -> "Scene":
        """A copy with some render settings replaced (``None`` values are ignored)."""
        overrides = {k: v for k, v in overrides.items() if v is not None}
        known = {f.name for f in fields(RenderSettings)}
        for key, value in overrides.items():
            if key not in known:
                raise SceneError(f"render.{key}", value, "unknown render setting; allowed: " + ", ".join(sorted(known)))
        return replace(self, render=replace(self.render, **overrides)) if overrides else self


def _option_defaults() -> dict[str, Any]:
    render = {f"render.{f.name}": f.default for f in fields(RenderSettings)}
    lights = {f"lights.{f.name}": f.default for f in fields(Light) if f.name in LIGHT_OPTIONS}
    return {**render, "camera.projection": Camera.projection, **lights}


#: Every option a backend declares that it honours (:attr:`phongref.backends.Backend.honours`), by
#: path (``render.<field>``, ``camera.projection``, ``lights.<field>`` for each light), with its
#: default value: every ``[render]`` field, the camera's projection and a light's :data:`LIGHT_OPTIONS`.
OPTIONS: dict[str, Any] = _option_defaults()


def option_values(scene: "Scene"):
    """``(field, path, value)`` of every option of :data:`OPTIONS` in ``scene``: ``field`` names it as an
    error does (``render.fresnel``, ``lights[1].attenuation``), ``path`` is its :data:`OPTIONS` key."""
    for path in OPTIONS:
        noun, name = path.split(".")
        if noun == "lights":
            for i, light in enumerate(scene.lights):
                yield f"lights[{i}].{name}", path, getattr(light, name)
        else:
            yield path, path, getattr(getattr(scene, noun), name)
