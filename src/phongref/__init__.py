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
module's other names: ``from phongref.trade import ...``), imported on first use like the rest:
the package's module type keeps the import system from replacing it with the submodule of the
same name when that loads.
"""

from __future__ import annotations

import sys
import types
from importlib import import_module
from importlib.util import find_spec
from typing import TYPE_CHECKING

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
    "trade": ("trade",),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [*_WHERE, "__version__"]

if TYPE_CHECKING:  # what static tools see; at run time __getattr__ imports each on first use
    from .backends import BACKENDS, Backend, Renderer, prepare, register, render, render_with_info
    from .comparison import Comparison, compare_image
    from .errors import BackendError, PlatformError, SceneError, SceneWarning
    from .imageio import load_image
    from .inspection import inspect
    from .loader import load_scene, scene_from_dict
    from .meshes import Mesh
    from .scene import Camera, Light, Material, RenderSettings, Scene, SceneObject, Transform
    from .trade import trade


class _Package(types.ModuleType):
    """The package's module type: a submodule named like a public function (``trade``) does not
    replace the function as the package's attribute when the import system loads it (the
    submodule stays reachable as ``sys.modules["phongref.trade"]`` and by ``from phongref.trade import``)."""

    def __setattr__(self, name: str, value) -> None:
        if isinstance(value, types.ModuleType) and _WHERE.get(name) == name:
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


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
    """The public names, the submodules loaded so far and the dunders (not the imports this file uses)."""
    return sorted({*__all__, *(k for k, v in globals().items() if k.startswith("__")
                               or (isinstance(v, types.ModuleType) and v.__name__.startswith(f"{__name__}.")))})
