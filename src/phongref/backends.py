"""One registry of backends, one renderer protocol, and the public ``prepare`` / ``render``.

Every renderer phongref has — the rasterizer and each reference — is a row of
:data:`BACKENDS`: its name, the class that prepares a scene for it (imported
only when the backend is first used), its devices, the values it honours of each
option of :data:`phongref.scene.OPTIONS` (:attr:`Backend.honours`: an option it does
not list, it honours at its default value only — a new option is refused by every
backend until the backend declares it) and a function for limits beyond those.
:meth:`Backend.check` refuses anything else up front with one
:class:`~phongref.errors.SceneError` naming the option, the backend and what it honours.
Adding a backend is one module with a :class:`Renderer` subclass and one
:func:`register` call.

A :class:`Renderer` is a scene prepared for one backend: geometry assembled and
uploaded (device arrays, BVH, GL buffers) once. ``render(**changes)`` renders a
frame with a per-frame change (camera, lights, materials, ``[render]`` fields);
what the change does not touch stays prepared, what it touches is prepared
again, and the result always equals a fresh render of the changed scene.

:func:`render` is ``prepare(...).render()`` through a small bounded cache keyed on
what the geometry depends on (:func:`phongref.geometry.geometry_key`), so calling
it again on an unchanged scene costs about a prepared frame.
"""

from __future__ import annotations

import importlib
import sys
from collections import OrderedDict
from collections.abc import Container, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from .errors import SceneError
from .profiles import PROFILES
from .loader import load_scene
from .scene import OPTIONS, Scene, option_values, toml_text

__all__ = ["Backend", "Renderer", "BACKENDS", "register", "get_backend", "prepare", "render", "render_with_info",
           "clear_cache", "CACHE_SIZE", "EVERY"]

#: Prepared renderers kept by :func:`render` (least recently used ones are closed).
CACHE_SIZE = 4


def _names(values) -> str:
    return ", ".join(repr(v) for v in values)


def _shown(value) -> str:
    """A value as a scene file writes it (true, "phong", [0.0, 0.0, 1.0]; None: not set)."""
    return "none (not set)" if value is None else toml_text(value)


class _Every:
    """Every value the scene model allows (``value in EVERY`` is always true)."""

    def __contains__(self, value) -> bool:
        return True

    def __repr__(self) -> str:
        return "EVERY"


#: In :attr:`Backend.honours`: the backend honours every valid value of that option.
EVERY = _Every()


def _module_name(path: str) -> str:
    """The module of a ``"module:attribute"`` path, relative to the ``phongref`` package."""
    module = path.partition(":")[0]
    return module if not module.startswith(".") else "phongref" + module


def _resolve(path: str):
    """``"module:attribute"`` relative to the ``phongref`` package (an absolute module works too); a
    library the install lacks is one :class:`PlatformError` naming the extra that brings it."""
    try:
        module = importlib.import_module(_module_name(path))
    except ImportError as exc:
        from .environment import missing_extra

        missing = missing_extra(exc)
        if missing is None:
            raise
        raise missing from exc
    return getattr(module, path.partition(":")[2])


@dataclass(frozen=True)
class Backend:
    """One renderer: how to prepare it and what it honours.

    ``factory`` and ``limits`` are ``"module:attribute"`` paths (``".raster.pipeline:RasterRenderer"``)
    imported on first use, so a backend's libraries load only when it is used. ``honours`` maps an
    option path of :data:`phongref.scene.OPTIONS` (``"render.fresnel"``, ``"lights.attenuation"``)
    to the values the backend renders as the option says: a tuple of values, or :data:`EVERY`; an
    option it does not list, it honours at its default value only. ``limits(scene)`` raises
    :class:`SceneError` for what the backend cannot represent beyond that (counts, combinations).
    ``coverage`` names another backend that draws the same coverage mask (default: itself).
    ``devices[0]`` is the default device, unless ``$PHONGREF_DEVICE`` names another listed one.
    """

    name: str
    factory: str
    description: str
    devices: tuple[str, ...]
    honours: Mapping[str, Container] = field(default_factory=dict)
    #: Options the backend's own program fixes (it renders its own convention, whatever the scene
    #: says, and documents which): the seed's shaders' specular form, guard and renormalization;
    #: the exact surface's shading mode (per sample, at the exact normal, whatever the mode asks).
    fixed: tuple[str, ...] = ()
    limits: str | None = None
    #: The backend whose coverage mask stands for this one's (same triangles, other shaders).
    coverage: str | None = None
    #: Bits of the linear framebuffer its images come from (OpenGL's 8), None for float images:
    #: another renderer's image is judged against such a reference to within its own step.
    framebuffer_bits: int | None = None

    def __post_init__(self):
        unknown = sorted((set(self.honours) | set(self.fixed)) - set(OPTIONS))
        if unknown:
            raise SceneError(f"backend {self.name!r} honours", unknown[0],
                             "not an option; options: " + ", ".join(OPTIONS))
        object.__setattr__(self, "honours", MappingProxyType(dict(self.honours)))

    def honoured(self, path: str) -> Container:
        """The values of option ``path`` (a key of :data:`~phongref.scene.OPTIONS`) this backend honours."""
        return self.honours.get(path, (OPTIONS[path],))

    def device(self, device: str | None) -> str:
        """The device a call runs on: ``device``, else ``$PHONGREF_DEVICE`` if supported, else the first listed."""
        from .backend import default_device

        if device is None:
            env = default_device()
            return env if env in self.devices else self.devices[0]
        if device not in self.devices:
            raise SceneError("device", device, f"backend {self.name!r} supports devices {_names(self.devices)}")
        return device

    def check(self, scene: Scene, device: str | None = None) -> None:
        """Raise :class:`SceneError` unless this backend can render ``scene`` on ``device``."""
        if device is not None and device not in self.devices:
            raise SceneError("device", device, f"backend {self.name!r} supports devices {_names(self.devices)}")
        for where, path, value in option_values(scene):
            allowed = self.honoured(path)
            if value not in allowed:
                shown = " | ".join(_shown(v) for v in allowed)
                only = " only" if len(allowed) == 1 else ""
                hint = f"; `--profile {self.name}` states all of its conventions" if self.name in PROFILES else ""
                raise SceneError(where, value, f"backend {self.name!r} honours {path} = {shown}{only}{hint}")
        if self.limits:
            _resolve(self.limits)(scene)

    def create(self, scene: Scene, device: str) -> "Renderer":
        return _resolve(self.factory)(scene, device=device, backend=self)


#: name → :class:`Backend`; read by the CLI's choices, ``validate`` and ``bench``.
BACKENDS: dict[str, Backend] = {}


def register(backend: Backend) -> Backend:
    """Add (or replace) a backend in :data:`BACKENDS`."""
    BACKENDS[backend.name] = backend
    return backend


def get_backend(name: str) -> Backend:
    if name not in BACKENDS:
        raise SceneError("backend", name, "expected one of " + _names(BACKENDS))
    return BACKENDS[name]


def _every(*paths: str) -> dict:
    return {p: EVERY for p in paths}


#: What every renderer of phongref's model honours (the frame's data and the conventions every
#: reference states); each backend's row below adds to it, narrows it, or leaves it.
_MODEL = _every("render.shading", "render.specular", "render.interpolation", "render.ssaa", "render.background",
                "render.cull", "render.renormalize", "render.clamp", "render.highlight_guard", "render.depth",
                "render.flat_at", "render.pixel_offset", "render.origin", "render.two_sided", "render.viewer",
                "camera.projection", "lights.kind", "lights.falloff")
#: The model's own terms, rendered wherever the model is evaluated (``shade.evaluate``, ``model.glsl``):
#: the lobe's normalizations, n·l, Fresnel, attenuation (with the ambient term).
_TERMS = _every("render.specular_normalization", "render.specular_nl", "render.fresnel", "lights.attenuation",
                "lights.attenuate_ambient")
#: The shading modes' variants (the rasterizer's, pyrender's and Mitsuba's flat and Gouraud stages).
_VARIANTS = _every("render.gouraud_clamp", "render.flat_normal")

for _b in (
    Backend("raster", ".raster.pipeline:RasterRenderer", "phongref's Dr.Jit rasterizer", ("llvm", "cuda"),
            honours={**_MODEL, **_TERMS, **_VARIANTS, **_every("render.precision", "render.snap_bits")}),
    Backend("pyrender", ".references.opengl:OpenGLRenderer",
            "OpenGL: pyrender on Mesa OSMesa running phongref's GLSL (8-bit framebuffer)", ("cpu",),
            honours={**_MODEL, **_TERMS, **_VARIANTS, "render.clamp": (True,), "render.depth": ("standard",)},
            limits=".references.opengl:check_limits", framebuffer_bits=8),
    # the seed's shaders fix the specular form, the guard and the renormalization themselves
    # (opengl.seed_equivalent states them): whatever the scene says there, they render theirs
    Backend("pyrender-seed", ".references.opengl:SeedRenderer",
            "OpenGL running the seed's own Gouraud and Phong shaders (one point light)", ("cpu",),
            honours={**_every("render.specular", "render.highlight_guard", "render.renormalize", "render.ssaa",
                              "render.background", "render.cull", "render.pixel_offset", "render.origin"),
                     "render.shading": ("gouraud", "phong")},
            fixed=("render.specular", "render.highlight_guard", "render.renormalize"),
            limits=".references.opengl:check_seed", coverage="pyrender", framebuffer_bits=8),
    Backend("mitsuba", ".references.mitsuba:MitsubaRenderer",
            "Mitsuba 3 ray casting, phongref's model at each hit", ("llvm", "cuda"),
            honours={**_MODEL, **_TERMS, **_VARIANTS, "render.interpolation": ("perspective",)}),
    Backend("mitsuba-bsdf", ".references.mitsuba_bsdf:MitsubaBsdfRenderer",
            "Mitsuba 3's own BSDFs, emitters and direct integrator", ("llvm", "cuda"),
            honours={**_MODEL, "render.shading": ("flat", "phong"), "lights.kind": ("directional",),
                     "render.interpolation": ("perspective",), "render.two_sided": (False,),
                     "render.renormalize": (True,),
                     **_every("render.specular_normalization", "render.specular_nl", "render.fresnel")},
            limits=".references.mitsuba_bsdf:check_supported"),
    # the exact surface is what every mode converges to: it renders that limit whatever the mode
    # and its variants say (they converge to it too); the model's options act on it
    Backend("truth", ".references.truth:TruthRenderer",
            "the exact smooth surface (spheres, one torus), ray-cast and shaded per sample: the limit every "
            "shading mode converges to, so it renders the same image whatever render.shading asks", ("llvm", "cuda"),
            honours={**_MODEL, **_TERMS, **_VARIANTS}, limits=".references.truth:check_supported",
            fixed=("render.shading", "render.interpolation", "render.renormalize", "render.flat_at",
                   "render.flat_normal", "render.gouraud_clamp")),
):
    register(_b)

# ---- the established renderers as peers (issue 28; docs/references.md, "Peers") ----
#: What every peer honours as the option says (the frame's data); each peer's row adds its
#: conventions. An option a peer's convention depends on another's value (flat_at only in flat
#: shading, two_sided only with cull = "none") is EVERY here and checked by the peer's limits.
_PEER = _every("render.ssaa", "render.background", "render.cull", "render.origin", "render.flat_at",
               "render.two_sided", "render.viewer", "camera.projection", "lights.kind", "lights.falloff",
               "lights.attenuation")
for _b in (
    Backend("gl-fixed", ".references.gl_fixed:GLFixedRenderer",
            "OpenGL's fixed function (glLight/glMaterial/glShadeModel, no shader) on Mesa OSMesa, 8-bit", ("cpu",),
            honours={**_PEER, "render.shading": ("flat", "gouraud"), "render.specular": ("blinn",),
                     "render.renormalize": EVERY, "render.gouraud_clamp": EVERY, "render.flat_normal": EVERY,
                     "render.snap_bits": (0, 8), "lights.attenuate_ambient": EVERY},
            limits=".references.gl_fixed:check_limits", framebuffer_bits=8),
    Backend("vtk", ".references.vtk_peer:VTKRenderer",
            "VTK's own OpenGL2 shaders (vtkPolyData, vtkProperty, vtkLight) off-screen on Mesa, 8-bit", ("cpu",),
            honours={**_PEER, "render.shading": ("flat", "phong"), "render.snap_bits": (0, 8)},
            limits=".references.vtk_peer:check_limits", framebuffer_bits=8),
    Backend("three", ".references.three_peer:ThreeRenderer",
            "three.js (MeshPhongMaterial, PointLight/DirectionalLight/AmbientLight) in headless Chromium, float",
            ("cpu",),
            honours={**_PEER, "render.shading": ("flat", "phong"), "render.specular": ("blinn",),
                     "render.clamp": (False,), "render.specular_normalization": ("brdf",),
                     "render.specular_nl": (True,), "render.fresnel": ("schlick",), "render.snap_bits": (0, 4)},
            limits=".references.three_peer:check_limits"),
):
    register(_b)


class Renderer:
    """A scene prepared for one backend (subclasses implement :meth:`_frame`).

    Attributes
    ----------
    scene : Scene
        The prepared scene; :meth:`render` with no changes renders it.
    backend : Backend
    device : str
    """

    def __init__(self, scene: Scene, *, device: str, backend: Backend):
        self.scene, self.device, self.backend = scene, device, backend
        self._info: dict = {}

    def render(self, **changes) -> np.ndarray:
        """A frame of the prepared scene with ``changes`` for this call only.

        ``changes``: ``camera=Camera``, ``lights=(Light, ...)``, ``materials=(Material, ...)``
        (one per object) and any ``[render]`` field (``shading=``, ``ssaa=``, ...).

        Returns
        -------
        ndarray, [height, width, 3] float32
            Linear colour, row 0 at the top.
        """
        return self.frame(self.scene.changed(**changes) if changes else self.scene)

    def frame(self, scene: Scene) -> np.ndarray:
        """Render ``scene``, reusing whatever of the prepared state it shares (geometry, BVH, buffers)."""
        from .checks import warn_scene

        self.backend.check(scene, self.device)
        warn_scene(scene)  # a frame's change (no lights, say) warns as a fresh render would; cached per signature
        return self._frame(scene)

    def _frame(self, scene: Scene) -> np.ndarray:
        raise NotImplementedError

    @property
    def info(self) -> dict:
        """What was computed for the last frame: the scene's needs and counts (backend-specific)."""
        return {"backend": self.backend.name, "device": self.device, **self._info}

    def close(self) -> None:
        """Release what the renderer holds (GL buffers and the worker, device arrays)."""

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _as_scene(scene) -> Scene:
    if isinstance(scene, (str, Path)):
        return load_scene(scene)
    if not isinstance(scene, Scene):
        raise SceneError("scene", type(scene).__name__, "expected a phongref.Scene or a scene file path")
    return scene


def prepare(scene, *, backend: str = "raster", device: str | None = None) -> Renderer:
    """Prepare ``scene`` (a :class:`Scene` or a scene file path) for ``backend`` on ``device``.

    Parameters
    ----------
    backend : str
        A name in :data:`BACKENDS` (``raster``, ``pyrender``, ``pyrender-seed``, ``mitsuba``,
        ``mitsuba-bsdf``, ``truth``; see docs/references.md).
    device : str, optional
        ``"llvm"`` (CPU) or ``"cuda"`` for the Dr.Jit and Mitsuba backends, ``"cpu"`` for OpenGL;
        default ``$PHONGREF_DEVICE`` where the backend supports it.

    Returns
    -------
    Renderer
        Use ``renderer.render(**changes)``; ``with prepare(...) as r:`` closes it.
    """
    scene = _as_scene(scene)
    spec = get_backend(backend)
    device = spec.device(device)
    spec.check(scene, device)
    return spec.create(scene, device)


_PREPARED: OrderedDict = OrderedDict()


def clear_cache() -> None:
    """Close and forget the renderers :func:`render` keeps, and the geometry they share."""
    from .geometry import clear_assembled

    while _PREPARED:
        _PREPARED.popitem(last=False)[1].close()
    clear_assembled()
    for b in BACKENDS.values():  # a backend module that shares device geometry between renderers forgets it
        module = sys.modules.get(_module_name(b.factory))
        getattr(module, "clear_shared", lambda: None)()


def _cached(scene: Scene, backend: str, device: str | None) -> Renderer:
    from .geometry import geometry_key

    spec = get_backend(backend)
    device = spec.device(device)
    key = (backend, device, geometry_key(scene))
    renderer = _PREPARED.get(key)
    if renderer is None:
        spec.check(scene, device)
        renderer = _PREPARED[key] = spec.create(scene, device)
        while len(_PREPARED) > CACHE_SIZE:
            _PREPARED.popitem(last=False)[1].close()
    _PREPARED.move_to_end(key)
    return renderer


def render_with_info(scene, *, backend: str = "raster", device: str | None = None, **render_fields):
    """Like :func:`render`, and also return :attr:`Renderer.info` of the frame."""
    scene = _as_scene(scene).with_render(**render_fields)
    renderer = _cached(scene, backend, device)
    return renderer.frame(scene), renderer.info


def render(scene, *, backend: str = "raster", device: str | None = None, **render_fields) -> np.ndarray:
    """Render a scene (a :class:`Scene` or a scene file path).

    Parameters
    ----------
    backend : str
        A name in :data:`BACKENDS` (see :func:`prepare`).
    device : str, optional
        See :func:`prepare`.
    **render_fields
        Override the scene's ``[render]`` values (``shading``, ``ssaa``, ``precision``, ...).

    Returns
    -------
    ndarray, [height, width, 3] float32
        Linear colour, row 0 at the top.
    """
    return render_with_info(scene, backend=backend, device=device, **render_fields)[0]
