"""phongref: a reference suite for shading polygonal geometry.

Flat, Gouraud and Phong shading of the Phong reflection model, rendered by a
Dr.Jit rasterizer and checked against independent references.

>>> import phongref
>>> scene = phongref.load_scene("validation/scenes/sphere.toml")   # doctest: +SKIP
>>> image = phongref.render(scene, shading="gouraud")              # doctest: +SKIP
>>> with phongref.prepare(scene) as r:                              # doctest: +SKIP
...     frames = [r.render(camera=c) for c in cameras]
"""

from __future__ import annotations

from .backends import BACKENDS, Backend, Renderer, prepare, register, render, render_with_info
from .comparison import Comparison, compare_image
from .errors import BackendError, PlatformError, SceneError, SceneWarning
from .imageio import load_image
from .inspection import inspect
from .meshes import Mesh
from .loader import load_scene, scene_from_dict
from .scene import Camera, Light, Material, RenderSettings, Scene, SceneObject, Transform
from .trade import trade  # the function; the module's other names: ``from phongref.trade import ...``

__version__ = "0.1.0"

__all__ = [
    "render", "render_with_info", "prepare", "inspect", "Renderer", "Backend", "BACKENDS", "register", "load_scene",
    "scene_from_dict", "Scene", "Camera", "RenderSettings", "Light", "Material", "Transform", "SceneObject", "Mesh",
    "SceneError", "SceneWarning", "PlatformError", "BackendError", "compare_image", "Comparison", "load_image",
    "trade", "__version__",
]
