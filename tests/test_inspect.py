"""Per-pixel inspection and scanline profiles: closed-form terms first, then agreement with render."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import phongref
from phongref import Camera, Light, Material, SceneError, SceneObject
from phongref.inspection import inspect_image

from conftest import make_scene, triangle_mesh, unit
from test_shade import LIGHTS, MAT, N, P, W, hit_triangle, pixel_rays


def _closed_form(p, n, *, eye, specular):
    """Each light's l, n·l, r or h and the three terms at point p with unit normal n (numpy, float64)."""
    v = unit(eye - p)
    out = []
    for L in LIGHTS:
        l = unit(np.subtract(L.position, p)) if L.kind == "point" else -unit(np.asarray(L.direction, float))
        ndl = float(n @ l)
        rec = {"l": l, "n_dot_l": ndl, "ambient": np.multiply(MAT.ambient, L.ambient),
               "diffuse": np.multiply(MAT.diffuse, L.diffuse) * max(ndl, 0.0)}
        if specular == "phong":
            rec["r"] = 2 * ndl * n - l
            x = float(v @ rec["r"])
        else:
            rec["h"] = unit(l + v)
            x = float(n @ rec["h"])
        rec["specular"] = np.multiply(MAT.specular, L.specular) * (max(x, 0.0) ** MAT.shininess if ndl > 0 else 0.0)
        out.append(rec)
    return v, out


def _close(got, want, what):
    assert got is not None, what
    assert np.allclose(np.asarray(got, float), np.asarray(want, float), atol=1e-6, rtol=0), (what, got, want)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("specular", ["phong", "blinn"])
def test01_terms_equal_the_closed_form_on_one_triangle(shading, specular):
    camera = Camera(projection="perspective", eye=(0.2, 0.1, 3.0), target=(0, 0, 0), fov_y=45.0, width=W, height=W)
    obj = SceneObject(mesh=triangle_mesh(P, N), normals="file", material=MAT)
    scene = make_scene(objects=(obj,), lights=LIGHTS, camera=camera, shading=shading, specular=specular,
                       clamp=False, precision="double")
    X, b = hit_triangle(*pixel_rays(camera))
    inside = np.argwhere((b > 0.05).all(-1))
    eye = np.array(camera.eye)
    picked = inside[np.linspace(0, len(inside) - 1, 5).astype(int)]
    for y, x in picked:
        got = phongref.inspect(scene, int(x), int(y))
        assert got["triangle"] == 0 and got["evaluated_at"] == {"flat": "face", "gouraud": "vertex",
                                                                "phong": "fragment"}[shading]
        _close(got["barycentrics"], b[y, x], "barycentrics")
        if shading == "flat":
            points, normals = [P.mean(0)], [unit(np.cross(P[1] - P[0], P[2] - P[0]))]
            _close(got["position"], points[0], "position")
            _close(got["normal"], normals[0], "normal")
        elif shading == "phong":
            points, normals = [b[y, x] @ P], [unit(b[y, x] @ N)]
            _close(got["position"], points[0], "position")
            _close(got["normal"], normals[0], "normal")
        else:
            points, normals = list(P), list(N)
            _close(got["position"], b[y, x] @ P, "position")
            _close(got["normal"], N, "normal (at the three vertices)")
        evals = [_closed_form(p, n, eye=eye, specular=specular) for p, n in zip(points, normals)]
        weights = [1.0] if shading != "gouraud" else list(b[y, x])
        _close(got["view"], [v for v, _ in evals] if shading == "gouraud" else evals[0][0], "view")
        total = np.zeros(3)
        for i, rec in enumerate(got["lights"]):
            for name in ("l", "n_dot_l", "r" if specular == "phong" else "h"):
                want = [e[1][i][name] for e in evals]
                _close(rec[name], want if shading == "gouraud" else want[0], f"light {i} {name}")
            for name in ("ambient", "diffuse", "specular"):
                want = sum(w * e[1][i][name] for w, e in zip(weights, evals))
                _close(rec[name], want, f"light {i} {name}")
                total += want
        _close(got["colour"], total, "colour")


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test02_inspection_agrees_with_render_at_every_pixel(shading):
    """The colour of every covered pixel's inspection is the rendered pixel (same shading code)."""
    scene = make_scene(mesh={"generator": "icosphere", "subdivisions": 1}, shading=shading,
                       lights=(Light(kind="point", position=(2.0, 2.0, 3.0), ambient=(0.2, 0.2, 0.2)),
                               Light(kind="directional", direction=(0.5, 0.2, -1.0), diffuse=(0.3, 0.3, 0.3))))
    image = phongref.render(scene)
    data = inspect_image(scene)
    pix = data["pixel"]
    assert len(pix) > 0.2 * image.shape[0] * image.shape[1]
    colour = np.clip(data["columns"]["colour"], 0, 1)
    flat = image.reshape(-1, 3)
    assert np.abs(colour - flat[pix]).max() < 1e-6
    summed = sum(data["columns"][f"light{i}.{t}"] for i in range(2) for t in ("ambient", "diffuse", "specular"))
    assert np.abs(summed - data["columns"]["colour"]).max() < 1e-5
    # single pixels, and the background
    for k in (0, len(pix) // 2, len(pix) - 1):
        y, x = divmod(int(pix[k]), image.shape[1])
        got = phongref.inspect(scene, x, y)
        assert np.abs(np.asarray(got["pixel_value"]) - image[y, x]).max() < 1e-6
    bg = phongref.inspect(scene, 0, 0)
    assert bg["triangle"] is None and bg["pixel_value"] == (0.0, 0.0, 0.0) and not image[0, 0].any()


def test03_what_the_scene_does_not_need_is_not_computed():
    """No specular term: no view vector and no reflection vector; a pixel outside the image is an error."""
    obj = SceneObject(mesh={"generator": "icosphere", "subdivisions": 1}, normals="analytic",
                      material=Material(specular=(0.0, 0.0, 0.0)))
    scene = make_scene(objects=(obj,), shading="phong")
    got = phongref.inspect(scene, 32, 32)
    assert got["triangle"] is not None and got["view"] is None
    assert "r" not in got["lights"][0] and got["lights"][0]["specular"] == (0.0, 0.0, 0.0)
    assert got["lights"][0]["n_dot_l"] > 0
    with pytest.raises(SceneError, match="x"):
        phongref.inspect(scene, 64, 0)
    with pytest.raises(SceneError, match="backend"):
        phongref.inspect(scene, 1, 1, backend="mitsuba")


def _slope_jumps(y: np.ndarray, at, w: int = 4) -> np.ndarray:
    """Change of slope at each position in ``at``: line fits over ``w`` pixels on either side."""
    x = np.arange(w)
    return np.array([np.polyfit(x, y[e:e + w], 1)[0] - np.polyfit(x, y[e - w:e], 1)[0] for e in at])


def test04_profile_shows_mach_bands(tmp_path):
    """`phongref profile` on a coarse sphere without specular: Gouraud's curve has slope
    discontinuities at triangle edges (the Mach bands) several times larger than any of Phong's,
    inside the lit region, away from the terminator and the silhouette."""
    from click.testing import CliRunner

    from phongref.cli import main
    from phongref.validate import DEFAULT_SUITE

    scene = DEFAULT_SUITE.parent / "scenes" / "sphere.toml"
    png, table = tmp_path / "profile.png", tmp_path / "profile.csv"
    result = CliRunner().invoke(main, ["profile", str(scene), "--row", "80", "--shadings", "gouraud,phong",
                                       "--reference", "truth", "--set", "objects.0.mesh.subdivisions=1",
                                       "--set", "objects.0.material.specular=[0.0, 0.0, 0.0]",
                                       "-o", str(png), "--csv", str(table)])
    assert result.exit_code == 0, result.output
    assert png.stat().st_size > 10_000
    with table.open() as fh:
        rows = list(csv.DictReader(fh))
    assert [k for k in rows[0]] == ["x", "triangle", "gouraud", "phong", "reference"]
    tri = np.array([int(r["triangle"]) for r in rows])
    g, p, ref = (np.array([float(r[k]) for r in rows]) for k in ("gouraud", "phong", "reference"))
    # the lit region, away from the terminator and the silhouette: every curve well above the
    # ambient floor (0.065 here) on both sides of the position
    w = 4
    lit = np.minimum(np.minimum(g, p), ref) > 0.2
    ok = np.array([e >= w and e + w <= len(rows) and lit[e - w:e + w].all() for e in range(len(rows))])
    edges = np.flatnonzero((tri[1:] != tri[:-1]) & (tri[1:] >= 0) & (tri[:-1] >= 0)) + 1
    at = edges[ok[edges]]
    # inside triangles: positions w or more pixels from any edge
    far = np.array([e for e in np.flatnonzero(ok) if np.min(np.abs(edges - e)) >= w])
    assert len(at) >= 3 and len(far) >= 10, (at, far)
    jg, jp = np.abs(_slope_jumps(g, at, w)), np.abs(_slope_jumps(p, at, w))
    # Gouraud's slope jumps sit at the triangle edges (inside a triangle its colour is linear) ...
    assert jg.max() > 5 * np.abs(_slope_jumps(g, far, w)).max()
    # ... and are several times larger than any of the Phong curve's (whose slope also changes
    # at edges, its interpolated normal being only continuous, but far less)
    assert jg.max() > 3 * jp.max(), (jg, jp)


def test05_cli_inspect_and_set(tmp_path):
    """`phongref inspect SCENE X Y` prints the terms; `--set` edits the scene on every command that takes one."""
    import json
    import subprocess
    import sys

    from click.testing import CliRunner

    from phongref.cli import main
    from phongref.validate import DEFAULT_SUITE

    scene = str(DEFAULT_SUITE.parent / "scenes" / "sphere.toml")
    out = CliRunner().invoke(main, ["inspect", scene, "80", "70", "--json", "--set", "render.renormalize=false",
                                    "--set", "objects.0.mesh.subdivisions=1"])
    assert out.exit_code == 0, out.output
    data = json.loads(out.output)
    want = phongref.inspect(phongref.load_scene(scene).with_render(renormalize=False), 80, 70)
    assert data["renormalize"] is False and data["triangle"] != want["triangle"]  # a coarser mesh: other triangles
    assert np.linalg.norm(data["normal"]) < 0.999  # interpolated, not renormalized
    text = CliRunner().invoke(main, ["inspect", scene, "80", "70"]).output
    assert "triangle:" in text and "n_dot_l:" in text and "specular:" in text
    # render --set: the same image as the edited scene in Python
    png = tmp_path / "a.png"
    out = CliRunner().invoke(main, ["render", scene, "-o", str(png), "--linear", "--set", "objects.0.normals=face"])
    assert out.exit_code == 0, out.output
    from PIL import Image

    from phongref.imageio import to_uint8

    edited = phongref.load_scene(scene)
    import dataclasses

    edited = dataclasses.replace(edited, objects=(dataclasses.replace(edited.objects[0], normals="face"),))
    assert np.array_equal(np.asarray(Image.open(png)), to_uint8(phongref.render(edited)))
    # bad --set: one line, exit 2; renormalize = false with Gouraud: one warning line, not silence
    for args, needle in ((["--set", "objects.5.normals=face"], "objects.5.normals"),
                         (["--set", "render.renormalise=false"], "render.renormalise"), (["--set", "oops"], "PATH=VALUE")):
        proc = subprocess.run([sys.executable, "-m", "phongref", "render", scene, "-o", str(png), *args],
                              capture_output=True, text=True)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and needle in lines[0], proc.stderr
    proc = subprocess.run([sys.executable, "-m", "phongref", "render", scene, "-o", str(png), "--shading", "gouraud",
                           "--set", "render.renormalize=false"], capture_output=True, text=True)
    assert proc.returncode == 0
    assert proc.stderr.strip().splitlines() == [
        "phongref: warning: render.renormalize = false has no effect in gouraud shading: only a mode that "
        "interpolates normals (phong) renormalizes them"]


def test06_inspect_takes_render_fields_and_says_what_it_samples(tmp_path):
    """``phongref.inspect(scene, x, y, shading=...)`` takes ``[render]`` values as ``render`` does (a teacher's
    trial tried it); the CLI's text names the viewer and, under SSAA, that the pixel value is one
    sample; ``profile`` of a scene the exact surface cannot draw names the way out."""
    from click.testing import CliRunner

    from phongref.cli import main
    from phongref.validate import DEFAULT_SUITE

    scenes = DEFAULT_SUITE.parent / "scenes"
    sphere = phongref.load_scene(scenes / "sphere.toml")
    got = phongref.inspect(sphere, 80, 70, shading="gouraud")
    assert got == phongref.inspect(sphere.with_render(shading="gouraud"), 80, 70) and got["evaluated_at"] == "vertex"
    text = CliRunner().invoke(main, ["inspect", str(scenes / "sphere.toml"), "80", "70", "--set", "render.ssaa=2"]).output
    assert "viewer: local" in text and "(one sample at the pixel's centre; the image averages render.ssaa = 2²)" in text
    out = CliRunner().invoke(main, ["profile", str(scenes / "cube.toml"), "-o", str(tmp_path / "p.png")])
    assert out.exit_code == 2 and "--reference raster, --no-reference" in out.output and "Traceback" not in out.output


def test07_an_attenuated_light_shows_its_distance_and_factor():
    """A point light with an attenuation shows the distance d and the factor 1/(kc + kl·d + kq·d²)
    (a teacher's trial rebuilt them by hand); per corner under Gouraud; absent without attenuation."""
    from phongref.validate import DEFAULT_SUITE, scene_with_overrides

    path = DEFAULT_SUITE.parent / "scenes" / "sphere.toml"
    scene = scene_with_overrides(path, {"lights.0.attenuation": [1.0, 0.1, 0.05]})
    got = phongref.inspect(scene, 80, 70)
    light = got["lights"][0]
    d = float(np.linalg.norm(np.asarray(scene.lights[0].position) - np.asarray(got["position"])))
    assert abs(light["distance"] - d) < 1e-5 and abs(light["attenuation"] - 1 / (1 + 0.1 * d + 0.05 * d * d)) < 1e-6
    assert len(phongref.inspect(scene, 80, 70, shading="gouraud")["lights"][0]["attenuation"]) == 3
    assert "distance" not in phongref.inspect(path, 80, 70)["lights"][0]
    # Schlick's Fresnel weight is shown as documented (it was recorded but never listed): (1 − v·h)^5
    got = phongref.inspect(scene_with_overrides(path, {"render.fresnel": "schlick", "render.specular": "blinn"}), 80, 70)
    light = got["lights"][0]
    h = np.asarray(light["h"])
    assert abs(light["fresnel"] - (1 - float(np.clip(np.dot(got["view"], h), 0, 1))) ** 5) < 1e-5
