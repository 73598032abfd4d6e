"""Each diagnosis id made on purpose: a scene, and a candidate image that makes that one mistake.

The injections behind the vocabulary's tests (``tests/test_compare.py``), its pictures and table
(``scripts/diagnosis_pictures.py``, docs/checking-your-renderer.md): for every id of
:data:`phongref.comparison.DIAGNOSES`, :data:`MISTAKES` holds the scene that asks for one
convention and how a renderer that follows another renders it (a change of the scene, rendered
by phongref) and stores it (a PNG writer). :func:`candidate` writes that image.

A mistake of the model is phongref's own render of the changed scene, written as an sRGB PNG as
it should be; a mistake of the image (encoding, row or channel order) is phongref's render of
the scene itself, stored the wrong way.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from .scene import Camera, Light, Material, RenderSettings, Scene, SceneObject

__all__ = ["Mistake", "MISTAKES", "mistakes", "demo_scene", "candidate", "untagged_png"]


def demo_scene(*, size: int = 64, normals: str = "angle", light=(1.5, 2.5, 1.0), mesh=None, camera=None,
               **render_settings) -> Scene:
    """A coloured (so channel order shows), coarse icosphere under one point light, ``size``²."""
    obj = SceneObject(mesh=mesh or {"generator": "icosphere", "subdivisions": 1}, normals=normals,
                      material=Material(ambient=(0.2, 0.1, 0.05), diffuse=(0.8, 0.4, 0.2), specular=(0.6, 0.6, 0.6),
                                        shininess=12.0))
    L = Light(kind="point", position=light, ambient=(0.3, 0.3, 0.3), diffuse=(0.9, 0.85, 0.8))
    cam = Camera(**{"eye": (0.0, 0.3, 3.0), "width": size, "height": size, "fov_y": 45.0, **(camera or {})})
    return Scene(camera=cam, render=RenderSettings(**render_settings), lights=(L,), objects=(obj,))


def untagged_png(path, stored: np.ndarray) -> Path:
    """What most renderers write: 8-bit values with no colour tag."""
    from PIL import Image

    Image.fromarray(np.round(np.clip(stored, 0, 1) * 255).astype(np.uint8)).save(path)
    return Path(path)


def _png(path, image: np.ndarray) -> Path:
    from .imageio import save_png

    return save_png(image, path)


def _objects(scene: Scene, **changes) -> Scene:
    return replace(scene, objects=tuple(replace(o, **changes) for o in scene.objects))


def _inverted_normals(scene: Scene) -> Scene:
    """The candidate's normals point inwards: its vertex normals negated (the seed's cross product)."""
    from .geometry import object_mesh
    from .meshes import Mesh
    from .normals import vertex_normals

    m = object_mesh(scene.objects[0], scene.base_dir, "objects[0]")
    N = -vertex_normals(m.vertices, m.faces, weighting="angle")
    return _objects(scene, mesh=Mesh(m.vertices, m.faces, N, None, "inverted"), normals="file")


def _falloff(scene: Scene) -> Scene:
    return replace(scene, lights=tuple(replace(L, falloff="inverse_square") for L in scene.lights))


def _render(**changes) -> Callable[[Scene], Scene]:
    return lambda s: s.with_render(**changes)


@dataclass(frozen=True)
class Mistake:
    """One id made on purpose: ``scene`` (what was asked), ``change`` (the scene the candidate
    rendered instead; None: the scene itself) and ``store`` (how it wrote the image: path, linear
    image → path)."""

    id: str
    scene: Scene
    change: Callable[[Scene], Scene] | None
    store: Callable[[Path, np.ndarray], Path] = _png


#: An open cylinder seen from above, back faces drawn: its inside shows through the top.
OPEN = {"mesh": {"generator": "cylinder", "radius": 0.7, "height": 1.2, "cols": 16}, "normals": "analytic",
        "cull": "none", "camera": {"eye": (0.0, 2.2, 2.4)}}
#: The demo's view under a parallel projection.
ORTHOGRAPHIC = {"projection": "orthographic", "ortho_height": 2.4}


def _mistakes(size: int) -> dict:
    from .imageio import encode, save_png

    def d(**kw):
        return demo_scene(size=size, **kw)

    table = (
        Mistake("srgb_vs_linear", d(), None, untagged_png),
        Mistake("gamma_2_2", d(), None, lambda p, img: untagged_png(p, encode(img, "gamma 2.2"))),
        Mistake("flipped_vertically", d(), None, lambda p, img: save_png(img[::-1], p)),
        Mistake("bgr_order", d(), None, lambda p, img: save_png(img[..., ::-1], p)),
        Mistake("half_pixel_offset", d(), _render(pixel_offset=0.0)),
        Mistake("blinn_vs_phong", d(), _render(specular="blinn")),
        Mistake("phong_vs_blinn", d(specular="blinn"), _render(specular="phong")),
        Mistake("missing_highlight_guard", d(light=(0.0, 3.0, -2.0)), _render(highlight_guard=False)),
        Mistake("not_renormalized", d(), _render(renormalize=False)),
        Mistake("gouraud_for_phong", d(), _render(shading="gouraud")),
        Mistake("phong_for_gouraud", d(shading="gouraud"), _render(shading="phong")),
        Mistake("flat_at_vertex", d(shading="flat"), _render(flat_at="last")),
        Mistake("inverted_normals", d(), _inverted_normals),
        Mistake("inverse_square_falloff", d(), _falloff),
        Mistake("other_normal_weighting", d(mesh={"generator": "torus", "rows": 6, "cols": 10}),
                lambda s: _objects(s, normals="uniform")),
        Mistake("flat_per_fragment", d(shading="flat"), _render(flat_at="fragment")),
        Mistake("two_sided_lighting", d(**OPEN), _render(two_sided=True)),
        Mistake("one_sided_lighting", d(**OPEN, two_sided=True), _render(two_sided=False)),
        Mistake("local_viewer", d(camera=ORTHOGRAPHIC), _render(viewer="local")),
        Mistake("infinite_viewer", d(), _render(viewer="infinite")),
        Mistake("normalized_specular", d(), _render(specular_normalization="energy")),
        Mistake("flat_for_smooth", d(), _render(shading="flat")),
        Mistake("smooth_for_flat", d(shading="flat"), _render(shading="phong")),
        Mistake("supersampled", d(), _render(ssaa=3)),
    )
    return {m.id: m for m in table}


#: id → :class:`Mistake`, on 64² scenes (what the tests inject).
MISTAKES = _mistakes(64)


def mistakes(size: int = 64) -> dict:
    """:data:`MISTAKES` on ``size``² scenes (the docs' pictures are 96²)."""
    return MISTAKES if size == 64 else _mistakes(size)


def candidate(mistake: Mistake, path) -> Path:
    """Render and store ``mistake``'s candidate image at ``path``; returns the path written."""
    from .backends import render

    scene = mistake.scene if mistake.change is None else mistake.change(mistake.scene)
    return mistake.store(Path(path), render(scene))
