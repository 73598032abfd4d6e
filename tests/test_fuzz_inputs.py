"""Fuzzing the inputs (issue 21): mutated scene files and mesh files keep the input contract.

Valid scene files (the suite's own, ``phongref/validation/scenes``) and small mesh files (OBJ,
ASCII and binary PLY, OFF) are mutated by Hypothesis — bytes flipped, the file cut short,
numbers replaced by extreme or non-finite ones, indices and counts made wrong, lines dropped,
repeated or swapped, bytes inserted — then loaded and rendered through the public API only
(:func:`phongref.load_scene`, :func:`phongref.render`, :func:`phongref.meshes.load_mesh_file`).
The contract: an image of finite values with the camera's shape, or one
:class:`~phongref.SceneError` that names a field. Any other exception, a hang (each example runs
under a timer, :data:`TIME_BOUND` seconds) or a dead process fails the test.

Each render is made small (camera sides at most :data:`SIDE`, SSAA at most 2) so the fuzzing is about
parsing and validation, not about frame size. CI runs a bounded derandomized sample; with
``PHONGREF_SLOW=1`` many more examples. The inputs that broke the contract once are kept below
as explicit examples.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
import signal
import struct
import tempfile
from contextlib import contextmanager
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, currently_in_test_context, event, example, given, settings, strategies as st

import phongref
from phongref import SceneError
from phongref.meshes import load_mesh_file

from conftest import SLOW

pytestmark = pytest.mark.filterwarnings("ignore::phongref.SceneWarning")

#: Seconds one example may take (load and render) before it counts as a hang.
TIME_BOUND = 30.0
#: Largest camera side (pixels) a fuzzed scene is rendered at.
SIDE = 24
#: Examples: CI, and with PHONGREF_SLOW=1.
N_CI, N_SLOW = 60, 3000

SCENES_DIR = Path(str(files("phongref") / "validation" / "scenes"))
MESHES_DIR = Path(str(files("phongref") / "validation" / "meshes"))
#: The suite's scenes that read only small files (the real_* scans are large).
SCENES = ("cube.toml", "cube_averaged.toml", "plane.toml", "quad.toml", "sphere.toml", "torus.toml",
          "two_lights.toml", "real_materials.toml")
SMALL_MESHES = ("cube_materials.obj", "cube_materials.mtl", "cube_shared.ply")


def _profile():
    return settings(derandomize=not SLOW, database=None, deadline=None, print_blob=True,
                    max_examples=N_SLOW if SLOW else N_CI,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# ---- small mesh files ---------------------------------------------------------------------------

_CUBE_V = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
_CUBE_Q = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
_CUBE_T = [t for a, b, c, d in _CUBE_Q for t in ((a, b, c), (a, c, d))]


def _obj() -> bytes:
    lines = ["# cube: quads, normals and texture coordinates"]
    lines += [f"v {x} {y} {z}" for x, y, z in _CUBE_V]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    lines += [f"vn {x} {y} {z}" for x, y, z in ((-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1))]
    for i, q in enumerate(_CUBE_Q):
        lines.append("f " + " ".join(f"{v + 1}/{t + 1}/{i + 1}" for t, v in enumerate(q)))
    lines.append("f 1 2 3")  # a corner-only face too
    return ("\n".join(lines) + "\n").encode()


def _off() -> bytes:
    lines = ["OFF", f"{len(_CUBE_V)} {len(_CUBE_Q)} 0"]
    lines += [f"{x} {y} {z}" for x, y, z in _CUBE_V]
    lines += [f"4 {a} {b} {c} {d}" for a, b, c, d in _CUBE_Q]
    return ("\n".join(lines) + "\n").encode()


def _ply_ascii() -> bytes:
    head = ["ply", "format ascii 1.0", f"element vertex {len(_CUBE_V)}", "property float x", "property float y",
            "property float z", "property float nx", "property float ny", "property float nz",
            f"element face {len(_CUBE_Q)}", "property list uchar int vertex_indices", "end_header"]
    body = [f"{x} {y} {z} {2 * x} {2 * y} {2 * z}" for x, y, z in _CUBE_V]
    body += [f"4 {a} {b} {c} {d}" for a, b, c, d in _CUBE_Q]
    return ("\n".join(head + body) + "\n").encode()


def _ply_binary(order: str = "<") -> bytes:
    fmt = "binary_little_endian" if order == "<" else "binary_big_endian"
    head = ["ply", f"format {fmt} 1.0", f"element vertex {len(_CUBE_V)}", "property float x", "property float y",
            "property float z", f"element face {len(_CUBE_T)}", "property list uchar int vertex_indices", "end_header"]
    data = b"".join(struct.pack(order + "3f", *v) for v in _CUBE_V)
    data += b"".join(struct.pack(order + "B3i", 3, *t) for t in _CUBE_T)
    return ("\n".join(head) + "\n").encode() + data


MESHES = {"cube.obj": _obj(), "cube.off": _off(), "ascii.ply": _ply_ascii(), "little.ply": _ply_binary("<"),
          "big.ply": _ply_binary(">")}

MESH_SCENE = """[camera]
eye = [1.6, 1.3, 2.2]
width = 16
height = 12

[[lights]]
kind = "point"
position = [2.0, 2.0, 3.0]
ambient = 0.2

[[objects]]
mesh = "{mesh}"
normals = "{normals}"
"""


# ---- mutations ----------------------------------------------------------------------------------

#: What a number may be replaced by: extreme, non-finite, negative, fractional, off-by-one counts.
NUMBERS = ["nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "5e-324", "1e-300", "1e-18", "0", "-0.0", "1e18",
           "1e19", "-1", "0.5", "2",
           "99999999999999999999", "4294967295", "4294967296", "-2147483649", "3e9", "16385", "9", "13", "1.5e2",
           "0x10", "1_000", "+1", ".5", "5.", "1e", "--1"]
#: Text worth inserting: TOML's escapes and structure, OBJ and PLY keywords.
SNIPPETS = [b"\\u0000", b"\\U0010FFFF", b'"', b"'", b"[", b"]]", b"\n[[objects]]\n", b"\n[render]\n", b" = ",
            b"\nf 1 2 3\n", b"\nv 1e308 0 0\n", b"\nmtllib \x00\n", b"\nusemtl nowhere\n", b"\nelement face 1\n",
            b"\n3 0 1 2\n", b"#"]
NUMBER = re.compile(rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")

ops = st.one_of(
    st.tuples(st.just("flip"), st.floats(0, 1, exclude_max=True), st.integers(1, 255)),
    st.tuples(st.just("cut"), st.floats(0, 1, exclude_max=True)),
    st.tuples(st.just("number"), st.floats(0, 1, exclude_max=True), st.sampled_from(NUMBERS)),
    st.tuples(st.just("drop"), st.floats(0, 1, exclude_max=True)),
    st.tuples(st.just("repeat"), st.floats(0, 1, exclude_max=True)),
    st.tuples(st.just("swap"), st.floats(0, 1, exclude_max=True), st.floats(0, 1, exclude_max=True)),
    st.tuples(st.just("insert"), st.floats(0, 1, exclude_max=True),
              st.one_of(st.binary(min_size=1, max_size=8), st.sampled_from(SNIPPETS))),
)
mutations = st.lists(ops, min_size=1, max_size=3)


def mutate(data: bytes, edits) -> bytes:
    """``data`` with each edit applied in turn (positions are fractions of the current length)."""
    for op, *args in edits:
        n = len(data)
        if op == "flip" and n:
            i = int(args[0] * n)
            data = data[:i] + bytes([data[i] ^ args[1]]) + data[i + 1:]
        elif op == "cut":
            data = data[:int(args[0] * n)]
        elif op == "number":
            found = list(NUMBER.finditer(data))
            if found:
                m = found[int(args[0] * len(found))]
                data = data[:m.start()] + args[1].encode() + data[m.end():]
        elif op in ("drop", "repeat", "swap"):
            lines = data.split(b"\n")
            i = int(args[0] * len(lines))
            if op == "drop":
                del lines[i]
            elif op == "repeat":
                lines.insert(i, lines[i])
            else:
                j = int(args[1] * len(lines))
                lines[i], lines[j] = lines[j], lines[i]
            data = b"\n".join(lines)
        elif op == "insert":
            i = int(args[0] * (n + 1))
            data = data[:i] + args[1] + data[i:]
    return data


# ---- the contract -------------------------------------------------------------------------------

class Hang(Exception):
    """An example ran past :data:`TIME_BOUND`."""


@contextmanager
def time_bound(seconds: float = TIME_BOUND):
    def expire(signum, frame):
        raise Hang(f"no answer within {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def small(scene):
    """The scene at a fuzzing size: camera sides ≤ SIDE, SSAA ≤ 2 (a frame of any valid size works,
    but the fuzzing is about reading input)."""
    cam = scene.camera
    f = min(1.0, SIDE / max(cam.width, cam.height))
    cam = dataclasses.replace(cam, width=max(1, int(cam.width * f)), height=max(1, int(cam.height * f)))
    return scene.changed(camera=cam, ssaa=min(scene.render.ssaa, 2))


def contract(load) -> str:
    """Load (``load()`` → Scene) and render: ``"image"`` or ``"error"`` (a SceneError naming its field);
    anything else fails."""
    with time_bound():
        try:
            scene = small(load())
            image = phongref.render(scene)
        except SceneError as exc:
            assert isinstance(exc.field, str) and exc.field.strip(), repr(exc)
            assert str(exc).startswith(exc.field)
            _event("SceneError: " + exc.field.split("[")[0].split(".")[0])
            return "error"
    cam = scene.camera
    assert image.shape == (cam.height, cam.width, 3)
    assert np.isfinite(image).all()
    _event("image")
    return "image"


def _event(text: str) -> None:
    """Count an outcome in Hypothesis' statistics (``--hypothesis-show-statistics``), inside a property."""
    if currently_in_test_context():
        event(text)


def _workspace(tmp: Path) -> Path:
    """A copy of the scene folder's neighbours (the small meshes) under ``tmp``; returns its scenes folder."""
    (tmp / "scenes").mkdir()
    (tmp / "meshes").mkdir()
    for name in SMALL_MESHES:
        shutil.copy(MESHES_DIR / name, tmp / "meshes" / name)
    return tmp / "scenes"


# ---- the tests ----------------------------------------------------------------------------------

def test01_every_source_file_renders_unmutated():
    """The sources are valid: each scene and mesh file keeps the contract with an image."""
    with tempfile.TemporaryDirectory() as tmp:
        scenes = _workspace(Path(tmp))
        for name in SCENES:
            (scenes / name).write_bytes((SCENES_DIR / name).read_bytes())
            assert contract(lambda: phongref.load_scene(scenes / name)) == "image", name
        for name, data in MESHES.items():
            (scenes / name).write_bytes(data)
            (scenes / "m.toml").write_text(MESH_SCENE.format(mesh=name, normals="auto"))
            assert contract(lambda: phongref.load_scene(scenes / "m.toml")) == "image", name
            assert len(load_mesh_file(scenes / name).faces) >= 12, name


@_profile()
@given(source=st.sampled_from(SCENES), edits=mutations)
# found by a sweep of extreme numbers, now drawn here too: camera numbers too small to divide by
# (ZeroDivisionError building the orthographic matrix for ortho_height = 5e-324; overflow and
# inf·0 = NaN in the matrices for 1e-320): now one SceneError naming the field
@example(source="quad.toml", edits=[("number", 3.5 / 20, "5e-324")])
@example(source="quad.toml", edits=[("number", 3.5 / 20, "1e-320")])
@example(source="cube.toml", edits=[("number", 3.5 / 20, "1e-320")])
def test02_mutated_scene_files(source, edits):
    """A mutated scene file: an image or one SceneError naming the field."""
    data = mutate((SCENES_DIR / source).read_bytes(), edits)
    with tempfile.TemporaryDirectory() as tmp:
        path = _workspace(Path(tmp)) / source
        path.write_bytes(data)
        contract(lambda: phongref.load_scene(path))


@_profile()
@given(source=st.sampled_from(sorted(MESHES)), edits=mutations,
       normals=st.sampled_from(["auto", "file", "face", "angle"]))
# found by this test (PHONGREF_SLOW=1): an OFF polygon count of 4294967295 (a 32 GiB allocation,
# MemoryError, in the fan triangulation); integers beyond int64 in OBJ, OFF and ASCII PLY faces
# and a PLY element count beyond ssize_t (OverflowError): now one SceneError naming the mesh
@example(source="cube.off", edits=[("number", 0.75, "4294967295")], normals="auto")
@example(source="cube.off", edits=[("number", 0.5, "99999999999999999999")], normals="auto")
@example(source="cube.obj", edits=[("number", 0.5, "99999999999999999999")], normals="auto")
@example(source="big.ply", edits=[("number", 0.5, "99999999999999999999")], normals="auto")
@example(source="ascii.ply", edits=[("number", 0.75, "99999999999999999999")], normals="auto")
# and (a second PHONGREF_SLOW=1 run) a file normal of 1e308: its norm overflowed (RuntimeWarning, an
# error under the test suite's warning filter); the normals are scaled before they are normalized
@example(source="ascii.ply", edits=[("number", 0.625, "1e308")], normals="auto")
# and (PHONGREF_SLOW=1 on the bulk readers) an ASCII PLY list length of nan: cast to an integer
# before the run of equal lengths was checked (RuntimeWarning); lengths other than the run's are
# now marked without a cast
@example(source="ascii.ply", edits=[("number", 0.703125, "nan")], normals="auto")
def test03_mutated_mesh_files(source, edits, normals):
    """A mutated OBJ, PLY (ASCII, binary either endian) or OFF file, read alone and through a scene."""
    data = mutate(MESHES[source], edits)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / source).write_bytes(data)
        with time_bound():
            try:
                mesh = load_mesh_file(folder / source)
                assert np.isfinite(mesh.vertices).all() and len(mesh.faces) > 0
                assert mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices)
            except SceneError as exc:
                assert exc.field.strip()
        (folder / "m.toml").write_text(MESH_SCENE.format(mesh=source, normals=normals))
        contract(lambda: phongref.load_scene(folder / "m.toml"))


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e308", "1e-320", "-0.0"])
@pytest.mark.parametrize("source", ["cube.obj", "cube.off", "ascii.ply"])
def test04_non_finite_and_extreme_coordinates(source, value):
    """Every vertex coordinate replaced by an extreme value, in each text format: an image, or an
    error naming the mesh (non-finite values) — never a NaN image."""
    text = MESHES[source].decode()
    head, sep, body = text.partition("end_header\n") if source.endswith(".ply") else ("", "", text)
    lines = body.split("\n")
    for i, line in enumerate(lines):
        parts = line.split()
        if source == "cube.obj" and parts[:1] == ["v"]:
            lines[i] = f"v {value} {parts[2]} {parts[3]}"
        elif source == "cube.off" and len(parts) == 3 and i > 1:
            lines[i] = f"{value} {parts[1]} {parts[2]}"
        elif source == "ascii.ply" and len(parts) == 6:
            lines[i] = " ".join([value] + parts[1:])
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / source).write_text(head + sep + "\n".join(lines))
        (folder / "m.toml").write_text(MESH_SCENE.format(mesh=source, normals="auto"))
        outcome = contract(lambda: phongref.load_scene(folder / "m.toml"))
        assert outcome == ("error" if value in ("nan", "inf", "-inf") else outcome)


@pytest.mark.parametrize("value", ["1e308", "-1e308", "1e-320", "0"])
@pytest.mark.parametrize("normals", ["auto", "file"])
def test09_extreme_file_normals(value, normals):
    """A vertex normal of any finite length (found by test03: 1e308 overflowed its norm) is a
    direction: the image equals the one with that normal at unit length (a zero normal stays zero)."""
    def image(n):
        text = MESHES["ascii.ply"].decode().replace("0.5 0.5 0.5 1.0 1.0 1.0", "0.5 0.5 0.5 " + n)
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            (folder / "n.ply").write_text(text)
            (folder / "m.toml").write_text(MESH_SCENE.format(mesh="n.ply", normals=normals) +
                                           '\n[render]\nshading = "phong"\n')
            assert contract(lambda: phongref.load_scene(folder / "m.toml")) == "image"
            return phongref.render(phongref.load_scene(folder / "m.toml"))

    assert "0.5 0.5 0.5 1.0 1.0 1.0" in MESHES["ascii.ply"].decode()
    got = image(f"{value} 0.0 0.0")
    v = float(value)
    assert np.allclose(got, image(f"{np.sign(v)} 0.0 0.0" if v else "0.0 0.0 0.0"), atol=1e-6)
    if abs(v) > 1:  # (1e308, 1, 1) points along x, as (1, 0, 0) does
        assert np.allclose(image(f"{value} 1.0 1.0"), got, atol=1e-6)


@pytest.mark.parametrize("index", ["0", "-1", "9", "99999999999", "-99999999999", "1.5", "99999999999999999999"])
@pytest.mark.parametrize("source", ["cube.obj", "cube.off", "ascii.ply"])
def test05_bad_indices(source, index):
    """A face corner replaced by a bad index (0 is OBJ's invalid one; -1 is OBJ's last vertex):
    one SceneError, or, where the format defines it, an image."""
    text = MESHES[source].decode().split("\n")
    for i, line in enumerate(text):
        if source == "cube.obj" and line.startswith("f "):
            text[i] = "f " + index + line[line.index(" ", 2):]
            break
        if source != "cube.obj" and line.startswith("4 "):
            text[i] = "4 " + index + line[line.index(" ", 2):]
            break
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / source).write_text("\n".join(text))
        (folder / "m.toml").write_text(MESH_SCENE.format(mesh=source, normals="auto"))
        contract(lambda: phongref.load_scene(folder / "m.toml"))


@pytest.mark.parametrize("mesh", ["cube\\u0000.obj", "../meshes/cube_materials.obj\\u0000", "\\u0000"])
def test11_a_nul_character_in_a_mesh_path(mesh, tmp_path):
    """TOML can spell a NUL character (\\u0000): in a mesh path it is one SceneError naming the
    field (it was ValueError: embedded null byte, from the file's modification time)."""
    (tmp_path / "s.toml").write_text(f'[[objects]]\nmesh = "{mesh}"\n')
    with pytest.raises(SceneError) as err:
        phongref.load_scene(tmp_path / "s.toml")
    assert err.value.field == "objects[0].mesh" and "NUL" in err.value.reason


@pytest.mark.parametrize("count", ["4294967295", "99999999999999999999", "-1", "5", "2", "0"])
@pytest.mark.parametrize("source, where", [("cube.off", "face"), ("ascii.ply", "face"), ("cube.off", "header"),
                                           ("ascii.ply", "header"), ("little.ply", "header")])
def test08_bad_counts(source, where, count):
    """A polygon's corner count, or a header's element count, made wrong (found by test03: an OFF
    count of 4294967295 allocated 32 GiB; −1 would shift every later polygon's corners): an image
    where the rest of the file still makes sense of it, else one SceneError naming the mesh."""
    data = MESHES[source]
    if where == "face":
        lines = data.decode().split("\n")
        i = next(i for i, line in enumerate(lines) if line.startswith("4 "))
        lines[i] = count + lines[i][1:]
        data = "\n".join(lines).encode()
    elif source.endswith(".ply"):
        data = data.replace(b"element vertex 8", b"element vertex " + count.encode())
    else:
        data = data.replace(b"8 6 0", count.encode() + b" 6 0")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / source).write_bytes(data)
        (folder / "m.toml").write_text(MESH_SCENE.format(mesh=source, normals="auto"))
        outcome = contract(lambda: phongref.load_scene(folder / "m.toml"))
        if source == "cube.off" and where == "face" and count in ("4294967295", "-1", "5"):
            with pytest.raises(SceneError, match="is not a face") as err:
                load_mesh_file(folder / source, where="objects[0].mesh")
            assert err.value.field == "objects[0].mesh" and outcome == "error"


@pytest.mark.parametrize("field, value", [("camera.ortho_height", 5e-324), ("camera.ortho_height", 1e-320),
                                          ("camera.fov_y", 1e-320), ("camera.fov_y", 5e-324),
                                          ("camera.near", 1e-300), ("objects[0].transform.scale", 1e-300),
                                          ("objects[0].transform.scale[1]", [1.0, -1e-19, 1.0])])
def test06_numbers_too_small_to_divide_by(field, value):
    """Found by a sweep of extreme scene numbers (test02 now draws them too): a positive camera
    number or a non-zero scale so small that its reciprocal overflows (or is a division by zero)
    is one SceneError naming it; 1e-18 still renders."""
    camera = {"projection": "orthographic" if "ortho" in field else "perspective", "width": 8, "height": 6}
    data = {"camera": camera, "lights": [{"kind": "directional", "direction": [0, 0, -1], "ambient": 0.2}],
            "objects": [{"mesh": {"generator": "cube"}, "normals": "face"}]}
    section, _, name = field.partition(".")
    if section == "camera":
        camera[name] = value
    else:
        data["objects"][0]["transform"] = {"scale": value}
    with pytest.raises(SceneError) as err:
        phongref.scene_from_dict(data)
    assert err.value.field == field and "1e-18" in err.value.reason
    if section == "camera":
        camera[name] = 1e-18
    else:
        data["objects"][0]["transform"] = {"scale": 1e-18}
    image = phongref.render(phongref.scene_from_dict(data))
    assert np.isfinite(image).all()


@_profile()
@given(which=st.sampled_from(["cube_materials.obj", "cube_materials.mtl"]), edits=mutations,
       material=st.sampled_from([None, "file"]), shading=st.sampled_from(["flat", "gouraud", "phong"]))
# found by this test (PHONGREF_SLOW=1): a NUL byte in the mtllib name (ValueError: embedded null
# byte, from the material library's modification time in the cache key)
@example(which="cube_materials.obj", edits=[("insert", 0.375, b"\x00")], material=None, shading="flat")
def test10_mutated_obj_with_materials(which, edits, material, shading):
    """The suite's OBJ with an MTL (two materials, usemtl groups): either file mutated."""
    with tempfile.TemporaryDirectory() as tmp:
        scenes = _workspace(Path(tmp))
        target = scenes.parent / "meshes" / which
        target.write_bytes(mutate(target.read_bytes(), edits))
        text = (SCENES_DIR / "real_materials.toml").read_text()
        text = text.replace("[[objects]]", f'[render]\nshading = "{shading}"\n\n[[objects]]')
        if material:
            text += f'material = "{material}"\n'
        (scenes / "m.toml").write_text(text)
        contract(lambda: phongref.load_scene(scenes / "m.toml"))


@pytest.mark.slow
def test07_exhaustive_profile_is_active():
    assert _profile().max_examples == N_SLOW
