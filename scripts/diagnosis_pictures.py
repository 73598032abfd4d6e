"""Pictures of each convention mistake `phongref compare --diagnose` names (docs/checking-your-renderer.md).

    .venv/bin/python scripts/diagnosis_pictures.py [OUT_DIR]     (default docs/img)

For every diagnosis id: the scene's reference (left) and the same scene rendered with that mistake,
as the candidate file is read (right), written as ``diagnosis-<id>.png`` (sRGB, for a browser).
Prints each candidate's SSIM and what the diagnosis names first, as a Markdown table.
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from phongref import Camera, Light, Material, RenderSettings, Scene, SceneObject, render
from phongref.comparison import DEFAULT_THRESHOLDS, DIAGNOSES, compare_image
from phongref.geometry import object_mesh
from phongref.imageio import encode, save_png
from phongref.meshes import Mesh
from phongref.normals import vertex_normals

SIZE = 96


def make(*, normals="angle", light=(1.5, 2.5, 1.0), mesh=None, **render_settings) -> Scene:
    obj = SceneObject(mesh=mesh or {"generator": "icosphere", "subdivisions": 1}, normals=normals,
                      material=Material(ambient=(0.2, 0.1, 0.05), diffuse=(0.8, 0.4, 0.2), specular=(0.6, 0.6, 0.6),
                                        shininess=12.0))
    L = Light(kind="point", position=light, ambient=(0.3, 0.3, 0.3), diffuse=(0.9, 0.85, 0.8))
    return Scene(camera=Camera(eye=(0.0, 0.3, 3.0), width=SIZE, height=SIZE, fov_y=45.0),
                 render=RenderSettings(**render_settings), lights=(L,), objects=(obj,))


def untagged(path, stored):
    from PIL import Image

    Image.fromarray(np.round(np.clip(stored, 0, 1) * 255).astype(np.uint8)).save(path)
    return path


def inverted(scene):
    m = object_mesh(scene.objects[0], scene.base_dir, "objects[0]")
    N = -vertex_normals(m.vertices, m.faces, weighting="angle")
    return replace(scene, objects=(replace(scene.objects[0], mesh=Mesh(m.vertices, m.faces, N, None, "inv"),
                                           normals="file"),))


def objects(scene, **changes):
    return replace(scene, objects=tuple(replace(o, **changes) for o in scene.objects))


# id -> (scene asked for, the candidate's scene, how the candidate stored its image)
png = lambda p, img: save_png(img, p)  # noqa: E731
MISTAKES = {
    "srgb_vs_linear": (make(), None, untagged),
    "gamma_2_2": (make(), None, lambda p, img: untagged(p, encode(img, "gamma 2.2"))),
    "flipped_vertically": (make(), None, lambda p, img: save_png(img[::-1], p)),
    "bgr_order": (make(), None, lambda p, img: save_png(img[..., ::-1], p)),
    "half_pixel_offset": (make(), lambda s: s.with_render(pixel_offset=0.0), png),
    "blinn_vs_phong": (make(), lambda s: s.with_render(specular="blinn"), png),
    "phong_vs_blinn": (make(specular="blinn"), lambda s: s.with_render(specular="phong"), png),
    "missing_highlight_guard": (make(light=(0.0, 3.0, -2.0)), lambda s: s.with_render(highlight_guard=False), png),
    "not_renormalized": (make(), lambda s: s.with_render(renormalize=False), png),
    "gouraud_for_phong": (make(), lambda s: s.with_render(shading="gouraud"), png),
    "phong_for_gouraud": (make(shading="gouraud"), lambda s: s.with_render(shading="phong"), png),
    "flat_at_vertex": (make(shading="flat"), lambda s: s.with_render(flat_at="last"), png),
    "inverted_normals": (make(), inverted, png),
    "inverse_square_falloff": (make(), lambda s: replace(s, lights=tuple(replace(L, falloff="inverse_square")
                                                                         for L in s.lights)), png),
    "other_normal_weighting": (make(mesh={"generator": "torus", "rows": 6, "cols": 10}),
                               lambda s: objects(s, normals="uniform"), png),
}


def main(out: Path) -> None:
    assert set(MISTAKES) == set(DIAGNOSES)
    out.mkdir(parents=True, exist_ok=True)
    thresholds = {**DEFAULT_THRESHOLDS, "within_1lsb": 0.99}
    print("| id | candidate SSIM | within 1 code | named first | explains |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for cause, (scene, mistake, store) in MISTAKES.items():
            ref = render(scene)
            path = store(Path(tmp) / f"{cause}.png", render(mistake(scene)) if mistake else ref)
            c = compare_image(scene, path, thresholds=thresholds, diagnose=True)
            first = c.diagnosis[0] if c.diagnosis else None
            gap = np.ones((SIZE, 2, 3), np.float32)
            save_png(np.concatenate([ref, gap, c.maps["candidate"]], axis=1), out / f"diagnosis-{cause}.png")
            print(f"| `{cause}` | {c.metrics['ssim']:.4f} | {100 * c.metrics['within_1lsb']:.1f} % | "
                  f"{' + '.join(first.causes) if first else '—'} | {first.explains if first else '—'} |")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/img"))
