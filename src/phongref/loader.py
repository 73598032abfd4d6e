"""Scene files and dictionaries read into a validated :class:`~phongref.scene.Scene`, with its warnings.

Contract
--------
:func:`load_scene` reads a TOML file, :func:`scene_from_dict` a dictionary of the same
shape; both validate every field through the nouns of :mod:`phongref.scene` and raise
:class:`~phongref.errors.SceneError` (a ``ValueError``) naming the field and the value
(an unknown key names the allowed ones). A scene that loads is checked at once: each
finding of :func:`phongref.checks.scene_warnings` (no lights, a missing MTL, inconsistent
winding, ...) is one :class:`~phongref.SceneWarning`. The loader sits above the nouns and
the checks, which know nothing of it; it loads the scene's meshes (for the checks), never
the rendering engine.
"""

from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path

from .checks import warn_scene
from .errors import SceneError
from .profiles import fill_light, fill_render, get_profile
from .scene import Camera, Light, Material, RenderSettings, Scene, SceneObject, Transform

__all__ = ["load_scene", "scene_from_dict", "read_scene_data"]


def _table(path: str, value) -> dict:
    if not isinstance(value, dict):
        raise SceneError(path, value, "expected a table")
    return value


def _known(path: str, table: dict, cls, extra=()) -> dict:
    allowed = {f.name for f in fields(cls) if f.name not in ("where", "base_dir")} | set(extra)
    for key in table:
        if key not in allowed:
            where = f"{path}.{key}" if path else str(key)
            raise SceneError(where, table[key], "unknown key; allowed: " + ", ".join(sorted(allowed)))
    return dict(table)


def scene_from_dict(data: dict, *, base_dir: str | Path | None = None, name: str = "scene") -> Scene:
    """Build and validate a :class:`Scene` from a dictionary shaped like the TOML file.

    Suspicious but renderable input (no lights, a missing MTL, inconsistent winding, ...)
    gives one :class:`~phongref.SceneWarning` each (see :mod:`phongref.checks`).

    Raises
    ------
    SceneError
        For any unknown key, wrong type or invalid value, naming the field.
    """
    data = _table("scene", data)
    _known("", data, Scene, extra=("name",))
    camera = Camera(**_known("camera", _table("camera", data.get("camera", {})), Camera))
    render_in = _known("render", _table("render", data.get("render", {})), RenderSettings, extra=("profile",))
    profile = None
    if "profile" in render_in:  # the profile's values under the table's own keys
        profile = get_profile(render_in.pop("profile"))
        render_in = fill_render(profile, render_in)
    render = RenderSettings(**render_in)
    lights_in = data.get("lights", [])
    if not isinstance(lights_in, list):
        raise SceneError("lights", lights_in, "expected an array of tables ([[lights]])")
    lights = []
    for i, t in enumerate(lights_in):
        t = _known(f"lights[{i}]", _table(f"lights[{i}]", t), Light)
        if profile is not None:
            t = fill_light(profile, t)
        lights.append(Light(**t, where=f"lights[{i}]"))
    objects_in = data.get("objects", [])
    if not isinstance(objects_in, list):
        raise SceneError("objects", objects_in, "expected an array of tables ([[objects]])")
    objects = []
    for i, t in enumerate(objects_in):
        p = f"objects[{i}]"
        t = _known(p, _table(p, t), SceneObject)
        if "mesh" not in t:
            raise SceneError(f"{p}.mesh", None, "every object needs a mesh")
        mat = t.pop("material", None)
        if mat is not None and mat != "file":
            mat = Material(**_known(f"{p}.material", _table(f"{p}.material", mat), Material), where=f"{p}.material")
        xf = _known(f"{p}.transform", _table(f"{p}.transform", t.pop("transform", {})), Transform)
        objects.append(SceneObject(
            material=mat,
            transform=Transform(**xf, where=f"{p}.transform"),
            where=p, **t,
        ))
    scene_name = data.get("name", name)
    if not isinstance(scene_name, str):
        raise SceneError("name", scene_name, "expected a string")
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    scene = Scene(camera=camera, render=render, lights=tuple(lights), objects=tuple(objects),
                  base_dir=base, name=scene_name)
    warn_scene(scene, loaded=True)  # loads the meshes: their warnings come with the scene
    return scene


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file (TOML).

    Parameters
    ----------
    path : str or Path
        The scene file. Mesh paths inside it are relative to its folder.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        Missing or unreadable file, TOML syntax error, or any invalid field.
    """
    path = Path(path)
    return scene_from_dict(read_scene_data(path), base_dir=path.resolve().parent, name=path.stem)


#: Files that are not scene files, and what to say about each (a scene file is TOML).
_NOT_SCENES = {".json": "is JSON; phongref reads TOML scene files (a pack folder's scene.toml, beside its scene.json)",
               ".png": "is an image, not a scene file (the scene file comes first: compare SCENE_FILE IMAGE)",
               ".exr": "is an image, not a scene file (the scene file comes first: compare SCENE_FILE IMAGE)",
               ".npy": "is an image array, not a scene file (the scene file comes first: compare SCENE_FILE IMAGE)"}


def read_scene_data(path: str | Path) -> dict:
    """The TOML data of a scene file, or one :class:`SceneError` saying what the path is instead
    (missing, a folder, JSON, an image, not UTF-8, not TOML)."""
    path = Path(path)
    if path.is_dir():
        hint = " (it holds scene.toml)" if (path / "scene.toml").is_file() else ""
        raise SceneError("scene file", str(path), f"is a folder; expected a TOML scene file{hint}")
    if path.suffix.lower() in _NOT_SCENES and path.is_file():
        raise SceneError("scene file", str(path), _NOT_SCENES[path.suffix.lower()])
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError("scene file", str(path), "cannot be read: no such file") from None
    except UnicodeDecodeError:
        raise SceneError("scene file", str(path), "is not text (a binary file); expected a TOML scene file") from None
    except OSError as exc:
        raise SceneError("scene file", str(path), f"cannot be read ({exc.__class__.__name__}: {exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError("scene file", str(path), f"is not valid TOML ({exc})") from None
