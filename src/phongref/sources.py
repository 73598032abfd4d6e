"""A scene object's mesh: what it depends on, and the validated mesh, read once.

Contract
--------
:func:`mesh_key` names what an object's mesh depends on (the generator table; the file,
its modification time and its OBJ material libraries'; or the identity of a
:class:`~phongref.meshes.Mesh` built in Python); :func:`object_mesh` returns the validated
mesh in object space through a small cache on that key (a file is read again when it
changes). Both sit between mesh reading (:mod:`phongref.meshes`) and its users — the scene
checks (:mod:`phongref.checks`) and assembly (:mod:`phongref.geometry`) — and import no
engine.
"""

from __future__ import annotations

from pathlib import Path

from .errors import SceneError
from .meshes import Mesh, generate, load_mesh_file, validate_mesh

__all__ = ["mesh_key", "object_mesh"]

_CACHE: dict = {}  # mesh key -> the validated Mesh

_MTLLIBS: dict = {}  # (OBJ path, mtime) -> the material library files it names


def _stamp(path: Path) -> tuple:
    """What says a file changed: its modification time and its size (one stat; the size catches
    an edit within a coarse clock's tick)."""
    st = path.stat()
    return st.st_mtime_ns, st.st_size


def _library_stamps(path: Path, stamp: tuple) -> tuple:
    """An OBJ's ``mtllib`` files with their modification times (None: missing): its materials
    depend on them too. The names are read once per version of the OBJ; the stats are per call."""
    if path.suffix.lower() != ".obj":
        return ()
    key = (str(path), stamp)
    if key not in _MTLLIBS:
        libs = []
        with open(path, "rb") as f:
            for line in f:
                line = line.lstrip()  # (indented, as the OBJ reader accepts it)
                if line.startswith(b"mtllib"):
                    lib = line.decode("utf-8", errors="replace").split(None, 1)[1:]
                    names = [lib[0].strip()] + (lib[0].split() if lib and " " in lib[0].strip() else []) if lib else []
                    libs += [path.parent / n for n in names]
        if len(_MTLLIBS) > 256:
            _MTLLIBS.clear()
        _MTLLIBS[key] = tuple(libs)
    out = []
    for lib in _MTLLIBS[key]:
        try:
            out.append((str(lib), _stamp(lib)))
        except (OSError, ValueError):  # missing, or not a path at all (a NUL byte in the name)
            out.append((str(lib), None))
    return tuple(out)


def mesh_key(obj, base_dir: Path, where: str = "object") -> tuple:
    """What an object's mesh depends on: the generator table, the file and its modification
    time (with its OBJ material libraries'), or the identity of a :class:`Mesh` built in Python."""
    if isinstance(obj.mesh, Mesh):
        # the object itself (hashed by identity): a key that holds it cannot outlive it and be reused
        return ("mesh", obj.mesh)
    if isinstance(obj.mesh, dict):
        return ("gen", repr(sorted(obj.mesh.items())))
    path = Path(obj.mesh)
    path = path if path.is_absolute() else Path(base_dir) / path
    try:
        stamp = _stamp(path)
    except (OSError, ValueError):  # (ValueError: not a path this system can name)
        raise SceneError(f"{where}.mesh", str(path), "mesh file not found") from None
    return ("file", str(path), stamp, _library_stamps(path, stamp))


def object_mesh(obj, base_dir: Path, where: str) -> Mesh:
    """The validated mesh of one scene object, in object space (cached per file/generator)."""
    if isinstance(obj.mesh, Mesh):
        return validate_mesh(obj.mesh, f"{where}.mesh")
    key = mesh_key(obj, base_dir, where)
    if key[0] == "gen":
        make = lambda: generate(obj.mesh, f"{where}.mesh")  # noqa: E731
    else:
        make = lambda: load_mesh_file(Path(key[1]), f"{where}.mesh")  # noqa: E731
    if key not in _CACHE:
        if key[0] == "file":  # an edited file: its older versions are dropped, not kept beside it
            for old in [k for k in _CACHE if k[0] == "file" and k[1] == key[1]]:
                del _CACHE[old]
        if len(_CACHE) > 64:
            _CACHE.clear()
        _CACHE[key] = make()
    return _CACHE[key]
