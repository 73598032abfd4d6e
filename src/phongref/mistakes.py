"""Each diagnosis id made on purpose: a scene, and a candidate image that makes that one mistake.

The injections behind the vocabulary's tests (``tests/test_compare.py``), its pictures and table
(``scripts/diagnosis_pictures.py``, docs/checking-your-renderer.md): for every row of the
conventions table (:data:`phongref.comparison.CONVENTIONS`), :data:`MISTAKES` holds the scene that
asks for one convention (the row's ``asks``, on :func:`demo_scene`) and how a renderer that follows
another renders it (the row's own variant, or its ``makes``) and stores it (its ``stores``, else a
tagged sRGB PNG). :func:`candidate` writes that image.

A mistake of the model is phongref's own render of the changed scene, written as an sRGB PNG as
it should be; a mistake of the image (encoding, row or channel order) is phongref's render of
the scene itself, stored the wrong way.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .comparison.conventions import untagged_png
from .scene import Camera, Light, Material, RenderSettings, Scene, SceneObject

__all__ = ["Mistake", "MISTAKES", "mistakes", "demo_scene", "candidate", "render_mistaken", "untagged_png",
           "tagged_png"]


def demo_scene(*, size: int = 64, normals: str = "angle", light=(1.5, 2.5, 1.0), mesh=None, camera=None,
               lighting=None, material=None, **render_settings) -> Scene:
    """A coloured (so channel order shows), coarse icosphere under one point light, ``size``²
    (``lighting``, ``material``: other fields of that light and of the material, e.g.
    ``{"attenuation": (1, 0, 0.2)}``)."""
    obj = SceneObject(mesh=mesh or {"generator": "icosphere", "subdivisions": 1}, normals=normals,
                      material=Material(**{"ambient": (0.2, 0.1, 0.05), "diffuse": (0.8, 0.4, 0.2),
                                           "specular": (0.6, 0.6, 0.6), "shininess": 12.0, **(material or {})}))
    L = Light(**{"kind": "point", "position": light, "ambient": (0.3, 0.3, 0.3), "diffuse": (0.9, 0.85, 0.8),
                 **(lighting or {})})
    cam = Camera(**{"eye": (0.0, 0.3, 3.0), "width": size, "height": size, "fov_y": 45.0, **(camera or {})})
    return Scene(camera=cam, render=RenderSettings(**render_settings), lights=(L,), objects=(obj,))


def tagged_png(path, image: np.ndarray) -> Path:
    """What phongref writes: a tagged sRGB PNG."""
    from .imageio import save_png

    return save_png(image, path)


@dataclass(frozen=True)
class Mistake:
    """One id made on purpose: ``scene`` (what was asked), ``change`` (the scene the candidate
    rendered instead; None: the scene itself) and ``store`` (how it wrote the image: path, linear
    image → path)."""

    id: str
    scene: Scene
    change: Callable[[Scene], Scene] | None
    store: Callable[[Path, np.ndarray], Path] = tagged_png


def _changed(row, scene: Scene) -> Scene:
    """The scene a renderer making ``row``'s mistake draws instead of ``scene`` (its ``asks`` must let it show)."""
    changed = row.mistake(scene)
    if changed is None:
        raise ValueError(f"{row.id}: the scene asked for cannot show it")
    return changed


def _mistakes(size: int) -> dict:
    """Every row of the conventions table made on purpose on a ``size``² demo scene."""
    from .comparison.conventions import CONVENTIONS

    out = {}
    for row in CONVENTIONS:
        scene = demo_scene(size=size, **row.asks)
        change = None if row.stores is not None else (lambda s, row=row: _changed(row, s))
        out[row.id] = Mistake(row.id, scene, change, row.stores or tagged_png)
    return out


#: id → :class:`Mistake`, on 64² scenes (what the tests inject).
MISTAKES = _mistakes(64)


def mistakes(size: int = 64) -> dict:
    """:data:`MISTAKES` on ``size``² scenes (the docs' pictures are 96²)."""
    return MISTAKES if size == 64 else _mistakes(size)


def render_mistaken(scene: Scene) -> np.ndarray:
    """phongref's render of a mistaken ``scene`` (linear [H, W, 3]), its :class:`~phongref.errors.SceneWarning`
    silenced: the scene may warn about itself (an inverted winding), and that is the mistake."""
    import warnings

    from .backends import render
    from .errors import SceneWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        return render(scene)


def candidate(mistake: Mistake, path) -> Path:
    """Render and store ``mistake``'s candidate image at ``path``; returns the path written."""
    scene = mistake.scene if mistake.change is None else mistake.change(mistake.scene)
    return mistake.store(Path(path), render_mistaken(scene))
