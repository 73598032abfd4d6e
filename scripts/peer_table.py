"""The measured table of the established renderers' conventions (docs/established-renderers.md).

    .venv/bin/python scripts/peer_table.py [OUT_MD] [IMG_DIR]
        (defaults: docs/established-renderers.md, docs/img)

For every convention (a row) and every peer (gl-fixed, vtk, three): one probe scene under the
peer's profile, drawn by the peer with its own API; phongref renders the same scene once per
value of the convention's option (all else the profile's); the value whose image agrees best
(share of interior pixels within one 8-bit code) is what the peer does. The table gives that
value with its share and the runner-up's, so every entry comes from renders, not from docs.
Where the peer can be set either way by its API (GL's local viewer, two-sided lighting), the
probe leaves the API at its default. Writes the peer's image of each probe as
``peer-<peer>-<row>.png`` (sRGB, for a browser).
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import phongref
from phongref import Camera, Light, Material, RenderSettings, Scene, SceneError, SceneObject
from phongref.imageio import save_png
from phongref.metrics import compare
from phongref.profiles import PROFILES, apply_profile
from phongref.references import gl_fixed, peers, three_peer, vtk_peer

SIZE = 96
SPHERE = SceneObject(mesh={"generator": "icosphere", "subdivisions": 3}, normals="analytic",
                     material=Material(ambient=(0.14, 0.06, 0.06), diffuse=(0.7, 0.3, 0.3), specular=0.6,
                                       shininess=24.0))
COARSE = replace(SPHERE, mesh={"generator": "icosphere", "subdivisions": 1})
CYLINDER = SceneObject(mesh={"generator": "cylinder", "radius": 0.7, "height": 1.2, "cols": 24, "rows": 2},
                       normals="analytic", material=Material(ambient=(0.06, 0.12, 0.14), diffuse=(0.3, 0.6, 0.7),
                                                            specular=0.5, shininess=16.0))
PERSP = Camera(width=SIZE, height=SIZE, eye=(0.0, 0.4, 3.2), fov_y=45.0)
ORTHO = replace(PERSP, projection="orthographic", ortho_height=2.4)
INSIDE = Camera(width=SIZE, height=SIZE, eye=(0.0, 2.2, 2.4), fov_y=45.0)
POINT = Light(kind="point", position=(2.0, 2.0, 3.0), ambient=0.15, diffuse=0.9, specular=0.9)
BRIGHT = replace(POINT, diffuse=1.6, specular=1.6)
NEAR = Light(kind="point", position=(1.0, 3.0, 2.0), ambient=0.4, diffuse=6.0, specular=6.0, falloff="inverse_square")
RIM = Light(kind="directional", direction=(-0.35, -0.3, 1.0), diffuse=2.5, specular=2.5)


def _scene(obj, camera, lights, **render):
    return Scene(camera=camera, render=RenderSettings(**render), lights=tuple(lights), objects=(obj,))


#: row → (what it measures, the option, its values, the probe scene before the profile, shadings per peer)
ROWS = {
    "viewer-perspective": ("viewer (perspective camera)", "render.viewer", ("local", "infinite"),
                           _scene(SPHERE, PERSP, [POINT])),
    "viewer-orthographic": ("viewer (orthographic camera)", "render.viewer", ("local", "infinite"),
                            _scene(SPHERE, ORTHO, [POINT])),
    "specular": ("specular lobe", "render.specular", ("phong", "blinn"), _scene(SPHERE, PERSP, [POINT])),
    "gouraud-clamp": ("Gouraud: clamp (a saturating light)", "render.gouraud_clamp", ("pixel", "vertex"),
                      _scene(SPHERE, PERSP, [BRIGHT])),
    "flat-at": ("flat shading: evaluation point", "render.flat_at", ("centroid", "first", "last", "fragment"),
                _scene(COARSE, PERSP, [replace(POINT, position=(1.0, 0.6, 1.6))], shading="flat")),
    "two-sided": ("back faces (open cylinder, cull none)", "render.two_sided", (False, True),
                  _scene(CYLINDER, INSIDE, [replace(POINT, position=(1.0, 3.0, 2.0))], cull="none")),
    "attenuated-ambient": ("attenuation scales the ambient", "lights.attenuate_ambient", (False, True),
                           _scene(SPHERE, PERSP, [replace(NEAR, position=(1.2, 1.2, 1.6))])),
    "specular-nl": ("highlight × n·l", "render.specular_nl", (False, True), _scene(SPHERE, PERSP, [POINT])),
    "fresnel": ("Fresnel (grazing light, Rs = 0.05)", "render.fresnel", ("none", "schlick"),
                _scene(replace(SPHERE, material=replace(SPHERE.material, specular=0.05, shininess=8.0)), PERSP,
                       [RIM])),
    "normalization": ("specular normalization", "render.specular_normalization", ("none", "energy", "brdf"),
                      _scene(SPHERE, PERSP, [POINT])),
    "clamp": ("output clamped (a saturating light)", "render.clamp", (True, False), _scene(SPHERE, PERSP, [BRIGHT])),
    "snap": ("sub-pixel snapping (bits)", "render.snap_bits", (0, 4, 8),
             _scene(replace(SPHERE, material=replace(SPHERE.material, shininess=96.0)), PERSP, [POINT])),
}
#: the shading each peer draws the probes in (gl-fixed has no Phong, VTK's and three's Gouraud is Phong)
SHADING = {"gl-fixed": "gouraud", "vtk": "phong", "three": "phong"}


def _set(scene, path, value):
    noun, name = path.split(".")
    if noun == "lights":
        return replace(scene, lights=tuple(replace(L, **{name: value}) if L.kind == "point" else L
                                           for L in scene.lights))
    return scene.with_render(**{name: value})


def _score(ours, ref, raw=False):
    """Interior pixels within one code; ``raw``: covered pixels within 1/255 of the unclamped values."""
    bg = np.zeros(3, dtype=np.float32)
    cover_ours, cover_ref = (ours != bg).any(axis=-1), (ref != bg).any(axis=-1)
    if raw:
        either = cover_ours | cover_ref
        return float((np.abs(ours - ref).max(axis=-1)[either] <= 1.0 / 255).mean())
    return compare(ours, ref, mask_test=cover_ours, mask_reference=cover_ref)["within_1lsb_interior"]


def measure(peer, row):
    what, path, values, probe = ROWS[row]
    if row in ("gouraud-clamp",) and peer != "gl-fixed":
        return None, "no per-vertex lighting", None
    shading = "flat" if probe.render.shading == "flat" else SHADING[peer]
    sc = apply_profile(probe.with_render(shading=shading), peer)
    if row == "flat-at":  # every evaluation point with the face normal (flat_normal = "vertex" needs a corner)
        sc = sc.with_render(flat_normal="face")
    try:
        ref = phongref.render(sc, backend=peer)
    except SceneError as err:
        return None, f"refused: {err.reason}", None
    scores = {}
    for v in values:
        try:
            scores[v] = _score(phongref.render(_set(sc, path, v)), ref, raw=path == "render.clamp")
        except SceneError:
            continue
    best = sorted(scores, key=lambda v: -scores[v])
    return best, scores, ref


def _shown(v):
    return ("true" if v else "false") if isinstance(v, bool) else str(v)


def main(out_md: Path, img_dir: Path) -> None:
    t0 = time.perf_counter()
    versions = {"gl-fixed": gl_fixed.versions(), "vtk": vtk_peer.versions(), "three": three_peer.versions()}
    lines = []
    cells = {}
    for row in ROWS:
        for peer in PROFILES:
            best, scores, ref = measure(peer, row)
            if best is None:
                cells[row, peer] = f"— ({scores})"
                continue
            tied = [v for v in best if scores[v] == scores[best[0]]]
            if len(tied) > 1:  # the probe cannot tell these apart
                cells[row, peer] = f"any of {', '.join(_shown(v) for v in tied)} ({scores[best[0]]:.3f})"
            else:
                runner = f"; {_shown(best[1])} {scores[best[1]]:.3f}" if len(best) > 1 else ""
                cells[row, peer] = f"**{_shown(best[0])}** ({scores[best[0]]:.3f}{runner})"
            save_png(np.clip(ref, 0, 1), img_dir / f"peer-{peer}-{row}.png", srgb=True)
    gouraud = {"gl-fixed": "per vertex (GL_SMOOTH)", "vtk": "per fragment (= its Phong, measured: test06)",
               "three": "none (Lambert and Phong per fragment)"}
    v_gl, v_vtk, v_three = versions["gl-fixed"], versions["vtk"], versions["three"]
    lines += [
        "# The established renderers' conventions, measured",
        "",
        "Generated by `.venv/bin/python scripts/peer_table.py` (this file and `docs/img/peer-*.png`) from renders of",
        "today's code; do not edit by hand. For every convention (row) and every peer, one probe scene under the",
        "peer's profile is drawn by the peer with its own API (docs/references.md, \"Peers\"); phongref renders it",
        "once per value of the convention's option; the value whose image agrees best (share of interior pixels",
        "within one 8-bit code, in parentheses, then the runner-up's) is what the peer does. Where a peer's API",
        "can be set either way (GL's local viewer, two-sided lighting and provoking vertex), the probe sets it to",
        "the profile's value, which is the API's default. The clamp row compares unclamped values (all covered",
        "pixels within 1/255); \"any of\" means the probe cannot tell those values apart.",
        "",
        "Versions:",
        f"- gl-fixed: OpenGL {v_gl['GL_VERSION']}, {v_gl['GL_RENDERER']}, PyOpenGL {v_gl['PyOpenGL']}",
        f"- vtk: VTK {v_vtk['VTK']} ({v_vtk['window']}), OpenGL {v_vtk['GL_VERSION']}, {v_vtk['GL_RENDERER']}",
        f"- three: three.js r{v_three['three']}, Chromium {v_three['chromium']}, {v_three['webgl']}, "
        f"{v_three['renderer']}",
        "",
        "| convention | option | " + " | ".join(PROFILES) + " |",
        "|---|---|" + "---|" * len(PROFILES),
        "| Gouraud interpolation | render.shading | " + " | ".join(gouraud[p] for p in PROFILES) + " |",
    ]
    for row, (what, path, values, _) in ROWS.items():
        lines.append(f"| {what} | {path} | " + " | ".join(cells[row, p] for p in PROFILES) + " |")
    lines += ["", f"Images: `docs/img/peer-<peer>-<row>.png` (the peer's own image of each probe). "
              f"Run time {time.perf_counter() - t0:.0f} s."]
    out_md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    peers.close()


if __name__ == "__main__":
    args = sys.argv[1:]
    main(Path(args[0]) if args else Path("docs/established-renderers.md"),
         Path(args[1]) if len(args) > 1 else Path("docs/img"))
