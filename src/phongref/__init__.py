"""phongref: a reference suite for shading polygonal geometry.

Flat, Gouraud and Phong shading of the Phong reflection model, rendered by a
Dr.Jit rasterizer and checked against independent references.

>>> import phongref
>>> scene = phongref.load_scene("validation/scenes/sphere.toml")   # doctest: +SKIP
>>> image = phongref.render(scene, shading="gouraud")              # doctest: +SKIP
"""

from __future__ import annotations

from .errors import BackendError, PlatformError, SceneError, SceneWarning
from .meshes import Mesh
from .scene import Camera, Light, Material, RenderSettings, Scene, SceneObject, Transform, load_scene, scene_from_dict

__version__ = "0.1.0"

__all__ = [
    "render", "render_with_info", "load_scene", "scene_from_dict", "Scene", "Camera", "RenderSettings",
    "Light", "Material", "Transform", "SceneObject", "Mesh", "SceneError", "SceneWarning", "PlatformError", "BackendError", "BACKENDS",
    "__version__",
]

BACKENDS = ("raster", "pyrender", "pyrender-seed", "mitsuba", "mitsuba-bsdf", "truth")


def render_with_info(scene: Scene, *, backend: str = "raster", shading: str | None = None,
                     ssaa: int | None = None, precision: str | None = None, device: str | None = None,
                     **render_overrides):
    """Like :func:`render`, and also return a dict of what was computed."""
    if not isinstance(scene, Scene):
        raise SceneError("scene", type(scene).__name__, "expected a phongref.Scene (see load_scene)")
    scene = scene.with_render(shading=shading, ssaa=ssaa, precision=precision, **render_overrides)
    if backend == "raster":
        from .raster.pipeline import render_raster

        return render_raster(scene, device=device)
    if backend in ("pyrender", "pyrender-seed"):
        from .references.opengl import render_opengl

        return render_opengl(scene, seed=backend == "pyrender-seed"), {}
    if backend == "mitsuba":
        from .references.mitsuba import render_mitsuba

        return render_mitsuba(scene), {}
    if backend == "truth":
        from .references.truth import render_truth

        return render_truth(scene), {}
    if backend == "mitsuba-bsdf":
        from .references.mitsuba_bsdf import render_mitsuba_bsdf

        return render_mitsuba_bsdf(scene), {}
    raise SceneError("backend", backend, "expected one of " + ", ".join(repr(b) for b in BACKENDS))


def render(scene: Scene, *, backend: str = "raster", shading: str | None = None, ssaa: int | None = None,
           precision: str | None = None, device: str | None = None, **render_overrides):
    """Render a scene.

    Parameters
    ----------
    scene : Scene
    backend : str
        ``"raster"`` (the Dr.Jit rasterizer), ``"pyrender"`` (OpenGL via OSMesa
        running phongref's GLSL), ``"pyrender-seed"`` (the seed's own shaders),
        ``"mitsuba"`` (Mitsuba 3 ray casting with phongref's model) or
        ``"mitsuba-bsdf"`` (Mitsuba's own BSDFs and integrator) or ``"truth"``
        (the exact smooth spheres, ray-cast, shaded per pixel).
    shading, ssaa, precision : optional
        Override the scene's ``[render]`` values; other ``[render]`` fields
        (``interpolation``, ``specular``, ``cull``, ...) may be passed by name too.
    device : str, optional
        ``"llvm"`` (CPU) or ``"cuda"``; default ``$PHONGREF_DEVICE`` or ``"llvm"``.

    Returns
    -------
    ndarray, [height, width, 3] float32
        Linear colour, row 0 at the top.
    """
    return render_with_info(scene, backend=backend, shading=shading, ssaa=ssaa, precision=precision,
                            device=device, **render_overrides)[0]
