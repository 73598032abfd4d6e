"""Backends declare the option values they honour (``Backend.honours``, issue 27): every backend ×
every option of ``phongref.scene.OPTIONS`` × each of its non-default values is either honoured or
refused up front with one SceneError naming that option and the backend."""

from __future__ import annotations

import copy
import warnings

import pytest
from conftest import backend_missing

from phongref import SceneError, SceneWarning, scene_from_dict
from phongref.backends import BACKENDS
from phongref.profiles import PROFILES
from phongref.scene import OPTIONS

#: option path → (its non-default values, the other settings under which it acts visibly on the
#: small scene below). A row for every option: test00 fails when an option is added without one.
CASES = {
    "render.shading": (("flat", "gouraud"), {}),
    "render.specular": (("blinn",), {}),
    "render.interpolation": (("affine",), {}),
    "render.ssaa": ((2,), {}),
    "render.precision": (("double",), {}),
    "render.background": (((0.2, 0.3, 0.4),), {}),
    "render.cull": (("none",), {}),
    "render.renormalize": ((False,), {}),
    "render.clamp": ((False,), {}),
    "render.highlight_guard": ((False,), {}),
    "render.depth": (("reversed", "linear"), {}),
    "render.flat_at": (("first", "last", "fragment"), {"render.shading": "flat"}),
    "render.pixel_offset": ((0.0,), {}),
    "render.origin": (("world",), {}),
    "render.two_sided": ((True,), {"render.cull": "none"}),
    "render.viewer": (("local", "infinite"), {}),
    "render.specular_normalization": (("energy", "brdf"), {}),
    "render.gouraud_clamp": (("vertex",), {"render.shading": "gouraud", "lights.diffuse": 2.5}),
    "render.flat_normal": (("vertex",), {"render.shading": "flat", "render.flat_at": "last"}),
    "render.specular_nl": ((True,), {"lights.position": [2.5, 0.5, 0.5], "lights.direction": [-2.5, -0.5, -0.5]}),
    "render.fresnel": (("schlick",), {"lights.position": [2.0, 1.5, -1.0], "lights.direction": [-2.0, -1.5, 1.0]}),
    "render.snap_bits": ((1, 4, 8, 16), {}),
    "camera.projection": (("orthographic",), {}),
    "lights.kind": (("directional",), {}),
    "lights.falloff": (("inverse_square",), {"lights.kind": "point"}),
    "lights.attenuation": (((1.0, 0.5, 0.25), (0.0, 0.0, 1.0)), {"lights.kind": "point"}),
    "lights.attenuate_ambient": ((True,), {"lights.kind": "point", "lights.attenuation": (1.0, 0.5, 0.25),
                                           "lights.ambient": 1.0}),
}

LIGHT = {"kind": "point", "position": [1.5, 1.0, 2.5], "direction": [-0.5, -0.4, -1.0], "ambient": 0.2}


def _base(backend: str) -> dict:
    """A small scene ``backend`` renders at its defaults (mitsuba-bsdf: a directional light, no ambient term;
    a peer of issue 28: under its profile, gl-fixed in Gouraud shading)."""
    light = dict(LIGHT, kind="directional", ambient=0.0) if backend == "mitsuba-bsdf" else dict(LIGHT)
    render = {"profile": backend} if backend in PROFILES else {}
    if backend == "gl-fixed":
        render["shading"] = "gouraud"
    return {"camera": {"width": 24, "height": 24}, "render": render, "lights": [light],
            "objects": [{"mesh": {"generator": "icosphere", "subdivisions": 1}, "normals": "analytic"}]}


def _scene(backend: str, settings: dict):
    data = copy.deepcopy(_base(backend))
    for path, value in settings.items():
        noun, name = path.split(".")
        table = data["lights"][0] if noun == "lights" else data.setdefault(noun, {})
        table[name] = list(value) if isinstance(value, tuple) else value
    with warnings.catch_warnings():  # an option without effect in the base's mode warns: refusals are tested here
        warnings.simplefilter("ignore", SceneWarning)
        return scene_from_dict(data)


def _where(path: str) -> str:
    noun, name = path.split(".")
    return f"lights[0].{name}" if noun == "lights" else path


def test00_every_option_has_a_row_and_every_declaration_names_an_option():
    assert set(CASES) == set(OPTIONS)
    # a declaration names options only: a misspelt one is refused when the row is made
    from phongref.backends import EVERY, Backend

    with pytest.raises(SceneError, match="render.nope"):
        Backend("x", "m:a", "", ("llvm",), honours={"render.nope": EVERY})
    for b in BACKENDS.values():  # an option left out is honoured at its default only
        for path in set(OPTIONS) - set(b.honours):
            assert OPTIONS[path] in b.honoured(path) and len(tuple(b.honoured(path))) == 1, (b.name, path)
    # the new options of issue 27 are refused by a backend that has not declared them
    assert "render.fresnel" not in BACKENDS["pyrender-seed"].honours
    assert BACKENDS["pyrender-seed"].honoured("render.fresnel") == ("none",)


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test01_every_option_is_honoured_or_refused_by_name(backend):
    b = BACKENDS[backend]
    b.check(_scene(backend, {}))
    honoured = refused = 0
    for path, (values, context) in CASES.items():
        try:
            b.check(_scene(backend, context))
        except SceneError:  # the setting the option acts under is refused itself: unreachable here
            continue
        for value in values:
            scene = _scene(backend, {**context, path: value})
            declared = value in b.honoured(path)
            try:
                b.check(scene)
            except SceneError as e:
                assert e.field == _where(path), (path, value, str(e))
                assert backend in str(e)
                refused += 1
                # refused by the declaration, which names the option and what it honours (a declared
                # value may still be refused by a combination limit, with its own reason)
                assert declared or ("honours" in e.reason and path.split(".")[1] in e.reason), (path, e.reason)
                continue
            assert declared, f"{backend} accepted {path} = {value!r} without declaring it"
            honoured += 1
    assert honoured >= 5 and (refused >= 1 or backend == "raster"), (honoured, refused)


def test02_refusals_name_the_option_the_backend_and_what_it_honours():
    with pytest.raises(SceneError, match=r"render\.clamp = False: backend 'pyrender' honours render\.clamp = true only"):
        BACKENDS["pyrender"].check(_scene("pyrender", {"render.clamp": False}))
    # the seed's shaders silently rendered these before the declarations: now each is refused
    for path, value in (("render.clamp", False), ("render.interpolation", "affine"), ("render.depth", "linear"),
                        ("lights.falloff", "inverse_square"), ("render.viewer", "infinite")):
        with pytest.raises(SceneError, match="backend 'pyrender-seed' honours " + path.replace(".", r"\.")) as e:
            BACKENDS["pyrender-seed"].check(_scene("pyrender-seed", {path: value}))
        assert e.value.field == _where(path)
    with pytest.raises(SceneError, match=r"honours render\.renormalize = true only"):
        BACKENDS["mitsuba-bsdf"].check(_scene("mitsuba-bsdf", {"render.renormalize": False}))
    with pytest.raises(SceneError, match=r"lights\[0\]\.attenuation = .*honours lights\.attenuation = none"):
        BACKENDS["pyrender-seed"].check(_scene("pyrender-seed", {"lights.attenuation": (1.0, 0.0, 0.0)}))


@pytest.mark.parametrize("backend", sorted(set(BACKENDS) - {"raster"}))
def test03_an_honoured_option_acts_where_it_acts_on_the_rasterizer(backend):
    """Honoured means rendered: a backend's image changes with each option it declares wherever the
    rasterizer's does (an option it silently ignored would leave its image as it was)."""
    import numpy as np

    import phongref

    missing = backend_missing(backend)
    if missing:
        pytest.skip(missing)
    b = BACKENDS[backend]
    acted = []
    for path, (values, context) in CASES.items():
        value = next((v for v in values if v in b.honoured(path)), None)
        if value is None or path in b.fixed:
            continue
        try:
            before, after = _scene(backend, context), _scene(backend, {**context, path: value})
            b.check(before)
            b.check(after)
        except SceneError:  # refused by a limit: not rendered, so nothing to compare
            continue
        ours = np.abs(phongref.render(after).astype(float) - phongref.render(before)).max()
        if ours < 0.02:  # no visible effect in this scene (depth, origin, culling a closed mesh, ...)
            continue
        theirs = np.abs(phongref.render(after, backend=backend).astype(float)
                        - phongref.render(before, backend=backend)).max()
        assert theirs > 0.3 * ours, f"{backend} ignores {path} = {value!r}: its image moved {theirs:.3g}, ours {ours:.3g}"
        acted.append(path)
    # how many options act visibly here (today: pyrender and mitsuba 18, truth 13, mitsuba-bsdf 8, the seed 4)
    assert len(acted) >= {"pyrender": 16, "mitsuba": 16, "truth": 12, "mitsuba-bsdf": 8}.get(backend, 4), acted
