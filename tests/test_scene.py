"""Scene files and dataclasses: every bad input gets one ValueError naming the field and value."""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import phongref
from phongref import SceneError, load_scene, scene_from_dict

GOOD = {
    "camera": {"projection": "perspective", "eye": [0.0, 0.0, 3.0], "target": [0.0, 0.0, 0.0],
               "up": [0.0, 1.0, 0.0], "fov_y": 60.0, "ortho_height": 2.0, "near": 0.1, "far": 100.0,
               "width": 32, "height": 24},
    "render": {"shading": "phong", "specular": "phong", "interpolation": "perspective", "ssaa": 1,
               "precision": "single", "background": [0.0, 0.0, 0.0]},
    "lights": [{"kind": "point", "position": [2.0, 2.0, 3.0], "ambient": [0.2, 0.2, 0.2],
                "diffuse": [1.0, 1.0, 1.0], "specular": [1.0, 1.0, 1.0]},
               {"kind": "directional", "direction": [0.0, 0.0, -1.0]}],
    "objects": [{"mesh": {"generator": "icosphere", "subdivisions": 2}, "normals": "analytic",
                 "transform": {"translate": [0.0, 0.0, 0.0], "rotate_deg": [0.0, 0.0, 0.0], "scale": 1.0},
                 "material": {"ambient": [0.1, 0.1, 0.1], "diffuse": [0.7, 0.3, 0.3],
                              "specular": [0.5, 0.5, 0.5], "shininess": 32.0}}],
}

TOML = """
[camera]
projection = "orthographic"
eye = [0.0, 0.0, 3.0]
width = 20
height = 10

[render]
shading = "gouraud"

[[lights]]
kind = "directional"
direction = [0.0, 0.0, -1.0]

[[objects]]
mesh = { generator = "torus", rows = 8, cols = 12 }
normals = "angle"
transform = { rotate_deg = [30.0, 0.0, 0.0] }
[objects.material]
diffuse = [0.7, 0.3, 0.3]
"""


def _mutate(data, path, value):
    """Set (or, for ``KeyError``, delete) the entry at ``path`` in place."""
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value


def _with(path, value):
    data = copy.deepcopy(GOOD)
    _mutate(data, path, value)
    return data


def test01_good_dict_and_toml(tmp_path):
    scene = scene_from_dict(GOOD)
    assert scene.camera.width == 32 and scene.lights[1].kind == "directional"
    f = tmp_path / "s.toml"
    f.write_text(TOML)
    scene = load_scene(f)
    assert scene.render.shading == "gouraud" and scene.camera.projection == "orthographic"
    img = phongref.render(scene)
    assert img.shape == (10, 20, 3) and img.dtype == np.float32 and img.max() > 0


BAD = [
    (("camera", "fov_y"), -5.0, "camera.fov_y"),
    (("camera", "fov_y"), 180.0, "camera.fov_y"),
    (("camera", "eye"), [0.0, 0.0, 0.0], "camera.eye"),
    (("camera", "up"), [0.0, 0.0, 5.0], "camera.up"),
    (("camera", "width"), 0, "camera.width"),
    (("camera", "width"), -4, "camera.width"),
    (("camera", "width"), 10.5, "camera.width"),
    (("camera", "height"), "tall", "camera.height"),
    (("camera", "far"), 0.05, "camera.far"),
    (("camera", "eye"), [0.0, math.nan, 1.0], "camera.eye[1]"),
    (("camera", "zoom"), 2.0, "camera.zoom"),
    (("render", "shading"), "toon", "render.shading"),
    (("render", "ssaa"), 0, "render.ssaa"),
    (("render", "precision"), "half", "render.precision"),
    (("lights", 0, "kind"), "spot", "lights[0].kind"),
    (("lights", 0, "position"), KeyError, "lights[0].position"),
    (("lights", 1, "direction"), [0, 0, 0], "lights[1].direction"),
    (("lights", 0, "diffuse"), [1.0, -1.0, 1.0], "lights[0].diffuse[1]"),
    (("objects", 0, "material", "shininess"), -1.0, "objects[0].material.shininess"),
    (("objects", 0, "material", "diffuse"), [0.1, math.inf, 0.1], "objects[0].material.diffuse[1]"),
    (("objects", 0, "material", "gloss"), 1.0, "objects[0].material.gloss"),
    (("objects", 0, "normals"), "smooth", "objects[0].normals"),
    (("objects", 0, "mesh"), {"generator": "teapot"}, "objects[0].mesh.generator"),
    (("objects", 0, "mesh"), {"generator": "icosphere", "subdivisions": -1}, "objects[0].mesh.subdivisions"),
    (("objects", 0, "transform", "scale"), 0.0, "objects[0].transform.scale"),
    (("objects",), [], "objects"),
    (("lights",), {"kind": "point"}, "lights"),
    # the options of issue 27
    (("render", "gouraud_clamp"), "sample", "render.gouraud_clamp"),
    (("render", "flat_normal"), "vertex", "render.flat_normal"),  # needs flat_at = first | last
    (("render", "specular_nl"), 1, "render.specular_nl"),
    (("render", "fresnel"), "fresnel", "render.fresnel"),
    (("render", "specular_normalization"), "pbr", "render.specular_normalization"),
    (("render", "snap_bits"), 17, "render.snap_bits"),
    (("render", "snap_bits"), -1, "render.snap_bits"),
    (("render", "snap_bits"), 4.5, "render.snap_bits"),
    (("lights", 0, "attenuation"), [0.0, 0.0, 0.0], "lights[0].attenuation"),
    (("lights", 0, "attenuation"), [1.0, -0.1, 0.0], "lights[0].attenuation[1]"),
    (("lights", 0, "attenuation"), [1.0, 0.1], "lights[0].attenuation"),
    (("lights", 0, "attenuation"), [1e-30, 0.0, 0.0], "lights[0].attenuation[0]"),
    (("lights", 1, "attenuation"), [1.0, 0.0, 0.0], "lights[1].attenuation"),  # a directional light
    (("lights", 1, "attenuate_ambient"), True, "lights[1].attenuate_ambient"),
    (("lights", 0, "attenuate_ambient"), "yes", "lights[0].attenuate_ambient"),
]


@pytest.mark.parametrize("path, value, field", BAD, ids=[b[2] + "=" + repr(b[1])[:12] for b in BAD])
def test02_bad_fields_name_field_and_value(path, value, field):
    with pytest.raises(SceneError) as info:
        scene = scene_from_dict(_with(path, value))
        phongref.render(scene)
    assert info.value.field == field
    assert str(info.value).startswith(field)
    assert "\n" not in str(info.value)


def test02b_attenuation_and_its_spellings():
    data = _with(("lights", 0, "falloff"), "inverse_square")
    _mutate(data, ("lights", 0, "attenuation"), [1.0, 0.0, 0.0])
    with pytest.raises(SceneError, match="disagrees with falloff") as info:
        scene_from_dict(data)
    assert info.value.field == "lights[0].attenuation"
    _mutate(data, ("lights", 0, "attenuation"), [0, 0, 1])  # the same attenuation twice: agreed
    light = scene_from_dict(data).lights[0]
    assert light.attenuation == (0.0, 0.0, 1.0) and light.attenuation_factors == (0.0, 0.0, 1.0)
    assert scene_from_dict(_with(("lights", 0, "falloff"), "inverse_square")).lights[0].attenuation_factors \
        == (0.0, 0.0, 1.0)
    assert scene_from_dict(GOOD).lights[0].attenuation_factors is None
    with pytest.warns(phongref.SceneWarning, match=r"lights\[0\]\.attenuate_ambient = true has no effect"):
        scene_from_dict(_with(("lights", 0, "attenuate_ambient"), True))
    scene = scene_from_dict(_with(("render", "flat_at"), "last"))
    assert phongref.RenderSettings(flat_at="first", flat_normal="vertex").flat_normal == "vertex"
    assert scene.render.snap_bits == 0 and isinstance(phongref.RenderSettings(snap_bits=8.0).snap_bits, int)
    # a colour of the wrong length says a grey number is allowed too; a position does not
    with pytest.raises(SceneError, match=r"material.diffuse = \[1, 2\]: expected a list of 3 numbers \(RGB\), or one number \(grey\)"):
        phongref.Material(diffuse=[1, 2])
    with pytest.raises(SceneError, match=r"expected a list of 3 numbers$"):
        phongref.Light(position=(1, 2))


def test03_resolution_over_the_memory_bound():
    data = _with(("camera", "width"), 8192)
    data["camera"]["height"] = 8192
    data["render"]["ssaa"] = 2
    with pytest.raises(SceneError, match="memory bound"):
        scene_from_dict(data)


def test04_files(tmp_path):
    with pytest.raises(SceneError, match="cannot be read"):
        load_scene(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[camera\n")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(bad)
    ref = tmp_path / "ref.toml"
    ref.write_text(TOML.replace('{ generator = "torus", rows = 8, cols = 12 }', '"meshes/none.ply"'))
    with pytest.raises(SceneError, match="not found") as info:
        phongref.render(load_scene(ref))
    assert info.value.field == "objects[0].mesh"


def test05_render_overrides_and_bad_backend():
    scene = scene_from_dict(GOOD)
    with pytest.raises(SceneError, match="render.shading"):
        phongref.render(scene, shading="toon")
    with pytest.raises(SceneError, match="backend"):
        phongref.render(scene, backend="vulkan")
    with pytest.raises(SceneError, match="render.shadows"):
        phongref.render(scene, shadows=True)


# ---- property: random malformed dictionaries either load or raise ValueError ----

json_leaf = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                      st.text(max_size=8), st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4))


def _mutations():
    paths = []

    def walk(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                paths.append(prefix + (k,))
                walk(v, prefix + (k,))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                paths.append(prefix + (i,))
                walk(v, prefix + (i,))

    walk(GOOD, ())
    return paths


PATHS = _mutations()


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(PATHS), st.one_of(json_leaf, st.just(KeyError))), min_size=1, max_size=3))
def test06_malformed_dictionaries_load_or_raise_value_error(mutations):
    data = copy.deepcopy(GOOD)
    for path, value in mutations:
        try:
            _mutate(data, path, value)
        except (KeyError, IndexError, TypeError):  # an earlier mutation removed the parent
            continue
    try:
        with warnings.catch_warnings():  # a suspicious but valid scene (no lights, ...) warns: also fine here
            warnings.simplefilter("ignore", phongref.SceneWarning)
            scene = scene_from_dict(data)
    except ValueError:
        return
    assert isinstance(scene, phongref.Scene)


_toml_leaf = st.one_of(st.booleans(), st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=False, allow_infinity=False),
                       st.text(max_size=20))
_toml_value = st.recursive(_toml_leaf, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(min_size=1, max_size=8), inner, max_size=3)), max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(_toml_value)
def test07_toml_text_reads_back_as_the_value(value):
    """``scene.toml_text`` is TOML that reads back as the value it wrote (any text: beyond the BMP,
    control characters, DEL; any key), and with ``bare`` a string reads back through ``--set``'s
    parser as the same string (never a bool or a number)."""
    import tomllib

    from phongref.scene import toml_text
    from phongref.validate import parse_value

    assert tomllib.loads("x = " + toml_text(value))["x"] == value
    if isinstance(value, str):
        assert parse_value(toml_text(value, bare=True)) == value
