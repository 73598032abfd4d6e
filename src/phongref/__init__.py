"""phongref: a reference suite for shading polygonal geometry.

Flat, Gouraud and Phong shading of the Phong reflection model, rendered by a
Dr.Jit rasterizer and checked against independent references.

>>> import phongref
>>> scene = phongref.load_scene("validation/scenes/sphere.toml")   # doctest: +SKIP
>>> image = phongref.render(scene, shading="gouraud")              # doctest: +SKIP
>>> with phongref.prepare(scene) as r:                              # doctest: +SKIP
...     frames = [r.render(camera=c) for c in cameras]

The package is the top of its layers (docs/architecture.md): each public name below is
imported from its module when first used, so ``import phongref.scene`` (which runs this
file first) loads the nouns, not the renderers. ``phongref.trade`` is the function (its
module's other names: ``from phongref.trade import ...``), so its module loads with the package.
"""

from __future__ import annotations

from importlib import import_module
from importlib.util import find_spec
from typing import TYPE_CHECKING

from .trade import trade  # eager: the submodule of the same name would otherwise shadow the function
from .version import __version__

#: module -> the public names the package takes from it (imported on first use).
_EXPORTS = {
    "backends": ("render", "render_with_info", "prepare", "Renderer", "Backend", "BACKENDS", "register"),
    "inspection": ("inspect",),
    "loader": ("load_scene", "scene_from_dict"),
    "scene": ("Scene", "Camera", "RenderSettings", "Light", "Material", "Transform", "SceneObject"),
    "meshes": ("Mesh",),
    "errors": ("SceneError", "SceneWarning", "PlatformError", "BackendError"),
    "comparison": ("compare_image", "Comparison"),
    "imageio": ("load_image",),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [*_WHERE, "trade", "__version__"]

if TYPE_CHECKING:  # what static tools see; at run time __getattr__ imports each on first use
    from .backends import BACKENDS, Backend, Renderer, prepare, register, render, render_with_info
    from .comparison import Comparison, compare_image
    from .errors import BackendError, PlatformError, SceneError, SceneWarning
    from .imageio import load_image
    from .inspection import inspect
    from .loader import load_scene, scene_from_dict
    from .meshes import Mesh
    from .scene import Camera, Light, Material, RenderSettings, Scene, SceneObject, Transform


def __getattr__(name: str):
    """A public name, imported from its module on first use; or a submodule (``phongref.backends``
    after a plain ``import phongref``, as when the package imported its modules eagerly)."""
    module = _WHERE.get(name)
    if module is not None:
        value = getattr(import_module(f".{module}", __name__), name)
        globals()[name] = value  # later lookups skip this function
        return value
    if not name.startswith("__") and find_spec(f"{__name__}.{name}") is not None:
        return import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
