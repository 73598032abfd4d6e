"""The reference cache: rendered images and measured cases, stored content-addressed on disk.

Contract
--------
An entry's key is a digest of everything that determines it, never of when or where it was
made, so a hit is the image a fresh render would draw (bit for bit) and a cached answer is
never a stale one:

- the scene as normalized data: every field of its nouns that takes part in equality (floats
  exactly, a :class:`~phongref.meshes.Mesh` built in Python by its arrays), the scene file's
  name and folder left out;
- each mesh file's content (and an OBJ's material libraries'), read and hashed on every
  lookup: an edit that keeps the modification time and the size still misses;
- the backend's registry row (:class:`~phongref.backends.Backend`: what it supports, its
  options) and the device;
- the versions of the libraries that draw (:func:`phongref.environment.versions`);
- phongref's own code that draws it (:func:`source_digest`): the backend's module (its registry
  row's factory and limits) and every module it imports, transitively (read with :mod:`ast`,
  imports inside functions too), with the shaders. An edit of the rasterizer's stages
  (``raster/pipeline.py``, ``coverage.py``, ``depth.py``) re-renders the images phongref's
  rasterizer drew — the image under test, the ``raster`` references — and no pyrender, Mitsuba
  or exact-surface reference; an edit of what a reference runs too (``shade.py``,
  ``geometry.py``, ``raster/interpolate.py`` whose ``Surface`` record the Mitsuba backends
  share) re-renders those as well; an edit of the report, the CLI or the benchmark re-renders nothing.

:func:`render` is :func:`phongref.backends.render` through the cache; :func:`coverage_mask` is
:func:`phongref.references.coverage_mask` through it; :func:`load_entry` / :func:`store_entry`
keep a measured case (its record and images) or a study's JSON under a key of its parts.

Storage: ``$PHONGREF_CACHE_DIR``, else ``$XDG_CACHE_HOME/phongref``, else
``~/.cache/phongref`` (:func:`directory`); one ``.npy`` / ``.npz`` file per entry, written to a
temporary name in its folder and renamed into place (:func:`os.replace` is atomic), so
concurrent writers (``validate --jobs``, Dask workers) never leave a torn entry and a reader
sees a whole file or none. A hit refreshes the entry's modification time; when a process's
writes take the folder past :func:`size_bound` (counted at its first write, then added to), the
least recently used entries are deleted until it is within
(:data:`DEFAULT_BOUND`, or ``$PHONGREF_CACHE_SIZE``: bytes, or with a K/M/G suffix). An entry
that cannot be read is a miss, and is deleted. ``$PHONGREF_NO_CACHE=1`` (what ``--no-cache``
sets for its command, worker processes included) neither reads nor writes.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
import uuid
from collections import Counter
from collections.abc import Mapping
from dataclasses import fields, is_dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import SceneError

__all__ = ["directory", "size_bound", "enabled", "disabled", "image_key", "source_digest", "library_versions",
           "scene_data", "digest", "render", "lookup", "coverage_mask", "entry_path", "entry_key", "load_entry",
           "store_entry", "produce", "info", "clear", "tally", "DEFAULT_BOUND", "DIR_ENV", "SIZE_ENV", "OFF_ENV", "CODE_SUFFIXES",
           "LAYOUT"]

#: The environment variables: the folder, the size bound, and "off" (``1``).
DIR_ENV, SIZE_ENV, OFF_ENV = "PHONGREF_CACHE_DIR", "PHONGREF_CACHE_SIZE", "PHONGREF_NO_CACHE"
#: The size bound without ``$PHONGREF_CACHE_SIZE``: 2 GiB (the default suite's images and cases
#: take about 0.7 GiB).
DEFAULT_BOUND = 2 << 30  # (docs/cache.md)
#: The files of the package that draw: its code and its shaders.
CODE_SUFFIXES = (".py", ".vert", ".frag", ".glsl")
#: The folder of this layout inside the cache directory (a new layout starts empty beside it).
LAYOUT = "v1"
#: Temporary files older than this (seconds) are a writer that died; eviction removes them.
STALE_TMP_S = 3600.0

_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
_TALLY: Counter = Counter()
#: This process's estimate of each cache folder's bytes: the folder is walked at its first write
#: and whenever the estimate passes the bound, not at every write.
_SIZE: dict = {}


# ---- where and how much ----------------------------------------------------------------------

def directory() -> Path:
    """The cache folder: ``$PHONGREF_CACHE_DIR``, else ``$XDG_CACHE_HOME/phongref``, else ``~/.cache/phongref``."""
    if os.environ.get(DIR_ENV):
        return Path(os.environ[DIR_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "phongref"


def size_bound() -> int:
    """The most bytes the cache keeps: ``$PHONGREF_CACHE_SIZE`` (``"500M"``, ``"4G"``, bytes), else
    :data:`DEFAULT_BOUND`. SceneError naming the variable when it is not a size."""
    text = os.environ.get(SIZE_ENV, "").strip()
    if not text:
        return DEFAULT_BOUND
    number, unit = text.rstrip("BbiI"), ""
    if number and number[-1].upper() in _UNITS:
        number, unit = number[:-1], number[-1].upper()
    try:
        value = float(number)
    except ValueError:
        value = float("nan")
    if not (value >= 0 and value != float("inf")):
        raise SceneError(SIZE_ENV, text, "expected a size in bytes, or with a K, M, G or T suffix (e.g. 500M)")
    return int(value * _UNITS[unit])


def enabled() -> bool:
    """Whether lookups and writes happen (not under ``$PHONGREF_NO_CACHE=1`` or :func:`disabled`)."""
    return os.environ.get(OFF_ENV, "") not in ("1", "true", "yes")


@contextlib.contextmanager
def disabled(off: bool = True):
    """Within the block (when ``off``), no lookups and no writes; worker processes started in
    it inherit that (the environment variable :data:`OFF_ENV`)."""
    if not off:
        yield
        return
    before = os.environ.get(OFF_ENV)
    os.environ[OFF_ENV] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(OFF_ENV, None)
        else:
            os.environ[OFF_ENV] = before


def tally() -> dict:
    """This process's lookups so far: ``{"hit": n, "miss": n, "off": n}``."""
    return {k: _TALLY[k] for k in ("hit", "miss", "off")}


# ---- keys ------------------------------------------------------------------------------------

def _blake(data: bytes) -> str:
    return hashlib.blake2b(data, digest_size=20).hexdigest()


# the content is read for every key (blake2b: about 1 GB/s): a file edited in place with its size and
# modification time kept is a new file, never a stale hit (tests/test_cache.py test02)
def _file_digest(path: Path) -> str:
    h = hashlib.blake2b(digest_size=20)
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _array(a) -> dict:
    a = np.ascontiguousarray(a)
    return {"dtype": a.dtype.str, "shape": list(a.shape), "data": _blake(a.tobytes())}


def _normal(value):
    """``value`` as JSON-able data that names what it is (dataclasses by their compared fields)."""
    if is_dataclass(value) and not isinstance(value, type):
        return {type(value).__name__: {f.name: _normal(getattr(value, f.name)) for f in fields(value) if f.compare}}
    if isinstance(value, np.ndarray):
        return _array(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _normal(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_normal(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return sorted((_normal(v) for v in value), key=repr)
    if isinstance(value, float):
        return repr(value)  # exact (and inf / nan spelled)
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, (str, int, bool)):
        return value
    return {type(value).__name__: repr(value)}  # (a marker such as backends.EVERY: its repr names it)


def _mesh_files(scene) -> list:
    """Per object: the content digest of its mesh file and of an OBJ's material libraries."""
    from .sources import mesh_key

    out = []
    for i, obj in enumerate(scene.objects):
        if isinstance(obj.mesh, str):
            key = mesh_key(obj, scene.base_dir, f"objects[{i}]")  # ("file", path, stamp, ((lib, stamp), ...))
            libs = [_file_digest(Path(lib)) if stamp is not None else None for lib, stamp in key[3]]
            out.append({"suffix": Path(key[1]).suffix.lower(), "content": _file_digest(Path(key[1])),
                        "libraries": libs})
        else:
            out.append(None)
    return out


def scene_data(scene) -> dict:
    """The scene as normalized data, with its mesh files' content digests (what an image of it depends on)."""
    return {"scene": {k: v for k, v in _normal(scene)["Scene"].items() if k != "name"}, "files": _mesh_files(scene)}


def _module_of(rel: str) -> str:
    """``raster/pipeline.py`` → ``phongref.raster.pipeline`` (a package's ``__init__.py`` is the package)."""
    parts = ["phongref", *rel[:-3].split("/")]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@lru_cache(maxsize=8)
def _code(root: Path) -> dict:
    """rel path → (content digest, text) of the package's code files (:data:`CODE_SUFFIXES`) under ``root``."""
    out = {}
    for path in sorted(root.rglob("*")):
        if path.suffix in CODE_SUFFIXES and "__pycache__" not in path.parts and path.is_file():
            data = path.read_bytes()
            out[path.relative_to(root).as_posix()] = (_blake(data), data)
    return out


def _imports(rel: str, data: bytes, modules: set) -> list:
    """The package's modules that the module in ``rel`` imports, anywhere in it but under
    ``if TYPE_CHECKING:`` (relative imports resolved)."""
    import ast

    module = _module_of(rel)
    package = module if rel.endswith("__init__.py") else module.rpartition(".")[0]
    found = set()
    stack = [ast.parse(data, rel)]
    while stack:  # every node but those under ``if TYPE_CHECKING:`` (they never run)
        node = stack.pop()
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", "")) == "TYPE_CHECKING":
            stack += node.orelse
            continue
        stack += ast.iter_child_nodes(node)
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[:len(package.split(".")) - (node.level - 1)] if node.level else []
            source = ".".join(base + ([node.module] if node.module else [])) if node.level else (node.module or "")
            found.add(source)
            found |= {f"{source}.{a.name}" for a in node.names}
    return sorted(m for m in found if m in modules and m != module)


@lru_cache(maxsize=8)
def _graph(root: Path) -> dict:
    """module → the package's modules it imports (read with :mod:`ast`), kept in the cache under the
    digest of every code file (a first call after an edit reads the package; later ones do not)."""
    code = _code(root)
    modules = {_module_of(rel) for rel in code if rel.endswith(".py")}
    key = digest({"kind": "imports", "files": {rel: d for rel, (d, _) in code.items()}})
    stored = load_entry("imports", key, count=False)
    if stored is None:
        stored = {_module_of(rel): _imports(rel, data, modules) for rel, (_, data) in code.items()
                  if rel.endswith(".py")}
        store_entry("imports", key, stored)
    return stored


def source_digest(*roots: str, package: Path | None = None) -> str:
    """A digest of phongref's code that the modules ``roots`` run: their files, those of every module
    they import (transitively, imports inside functions too) and of the packages holding them, and
    the shaders (``.vert``, ``.frag``, ``.glsl``). ``package``: the package folder (default: this one)."""
    root = Path(__file__).resolve().parent if package is None else Path(package)
    code, graph = _code(root), _graph(root)
    files = {_module_of(rel): rel for rel in code if rel.endswith(".py")}
    seen, stack = set(), list(roots)
    while stack:
        m = stack.pop()
        if m in seen or m not in files:
            continue
        seen.add(m)
        stack += graph.get(m, [])
        stack += [".".join(m.split(".")[:i]) for i in range(1, m.count(".") + 1)]  # the packages holding it
    drawn = sorted({files[m] for m in seen} | {rel for rel in code if not rel.endswith(".py")})
    return _blake("\n".join(f"{rel} {code[rel][0]}" for rel in drawn).encode())


def _factory_module(path: str) -> str:
    module = path.partition(":")[0]
    return "phongref" + module if module.startswith(".") else module


@lru_cache(maxsize=1)
def library_versions() -> dict:
    """:func:`phongref.environment.versions` and the system's libraries that draw (Mesa's OSMesa,
    the LLVM Dr.Jit compiles with: :func:`~phongref.environment.system_packages` without the
    report's browser), read once per process: part of every key."""
    from .environment import system_packages, versions

    return {**versions(), "system": {k: v for k, v in system_packages().items() if k != "chromium"}}


def digest(parts: dict) -> str:
    """The key of ``parts`` (JSON-able data, normalized: :func:`image_key` builds one)."""
    return _blake(json.dumps(_normal(parts), sort_keys=True, separators=(",", ":")).encode())


def image_key(scene, backend: str = "raster", device: str | None = None) -> str:
    """The key of ``scene``'s image by ``backend`` on ``device`` (module docstring: what it covers)."""
    from .backends import get_backend

    spec = get_backend(backend)
    roots = ["phongref.backends"] + [_factory_module(p) for p in (spec.factory, spec.limits) if p]
    return digest({"kind": "image", **scene_data(scene), "backend": spec, "device": spec.device(device),
                   "versions": library_versions(), "phongref": source_digest(*roots)})


# ---- entries ---------------------------------------------------------------------------------

def entry_path(kind: str, key: str, suffix: str) -> Path:
    """The file of an entry: ``directory()/v1/<kind>/<first two of key>/<key><suffix>``."""
    return directory() / LAYOUT / kind / key[:2] / f"{key}{suffix}"


def _read(path: Path):
    try:
        data = np.load(path, allow_pickle=False)
        if isinstance(data, np.lib.npyio.NpzFile):
            with data:
                data = {k: data[k] for k in data.files}
        os.utime(path)  # least recently used: a hit is a use
        return data
    except FileNotFoundError:
        return None
    except Exception:  # a damaged entry (a full disk, a file cut short outside phongref): a miss, and removed
        with contextlib.suppress(OSError):
            path.unlink()
        return None


def _write(path: Path, save) -> None:
    """``save(file)`` into a temporary file beside ``path``, renamed into place; then the bound."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex}.tmp")
        try:
            with open(tmp, "wb") as f:
                save(f)
            size = tmp.stat().st_size
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(OSError):
                tmp.unlink()
    except OSError:  # a read-only or full cache is no cache: the answer is rendered all the same
        return
    bound, where = size_bound(), str(directory())
    if where in _SIZE:
        _SIZE[where] += size
    if where not in _SIZE or _SIZE[where] > bound:
        _SIZE[where] = _evict(bound)


def _entries(root: Path):
    """(path, stat) of every file under ``root``."""
    for folder, _, names in os.walk(root):
        for name in names:
            p = Path(folder) / name
            try:
                yield p, p.stat()
            except OSError:
                continue


def _evict(bound: int) -> int:
    """Delete the least recently used entries until the cache holds at most ``bound`` bytes
    (and temporary files a dead writer left); the bytes it then holds."""
    root = directory() / LAYOUT
    now = time.time()
    files = []
    for p, st in _entries(root):
        if p.name.endswith(".tmp"):
            if now - st.st_mtime > STALE_TMP_S:
                with contextlib.suppress(OSError):
                    p.unlink()
            continue
        files.append((st.st_mtime, st.st_size, p))
    total = sum(s for _, s, _ in files)
    for _, size, p in sorted(files):
        if total <= bound:
            break
        with contextlib.suppress(OSError):  # (another process may have removed it first)
            p.unlink()
        total -= size
    return total


def lookup(scene, *, backend: str = "raster", device: str | None = None) -> tuple[np.ndarray, bool]:
    """(``scene``'s image by ``backend``, whether it came from the cache): a hit, or a render stored for next time."""
    from .backends import render as render_scene

    if not enabled():
        _TALLY["off"] += 1
        return render_scene(scene, backend=backend, device=device), False
    key = image_key(scene, backend, device)
    path = entry_path("image", key, ".npy")
    image = _read(path)
    if isinstance(image, np.ndarray):
        _TALLY["hit"] += 1
        return image, True
    _TALLY["miss"] += 1
    image = render_scene(scene, backend=backend, device=device)
    _write(path, lambda f: np.save(f, image, allow_pickle=False))
    return image, False


def render(scene, *, backend: str = "raster", device: str | None = None) -> np.ndarray:
    """:func:`phongref.backends.render` through the cache (:func:`lookup` without the flag)."""
    return lookup(scene, backend=backend, device=device)[0]


def coverage_mask(scene, backend: str) -> tuple[np.ndarray, bool]:
    """(:func:`phongref.references.coverage_mask` of ``scene``, whether its image came from the cache)."""
    from .references import coverage_request

    cover, name = coverage_request(scene, backend)
    image, hit = lookup(cover, backend=name)
    return image[..., 0] > 0.5, hit


def _flatten(value, arrays: dict, prefix: str):
    """``value`` as JSON-able data, its arrays moved into ``arrays`` (by path) and named in their place."""
    if isinstance(value, np.ndarray):
        arrays[prefix] = value
        return {"__array__": prefix}
    if isinstance(value, dict):
        return {"__dict__": [[k, _flatten(v, arrays, f"{prefix}/{k}")] for k, v in value.items()]}
    if isinstance(value, (list, tuple)):
        return [_flatten(v, arrays, f"{prefix}/{i}") for i, v in enumerate(value)]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _unflatten(value, arrays: dict):
    if isinstance(value, dict):
        if "__array__" in value:
            return arrays[value["__array__"]]
        return {k: _unflatten(v, arrays) for k, v in value["__dict__"]}
    if isinstance(value, list):
        return [_unflatten(v, arrays) for v in value]
    return value


def load_entry(kind: str, key: str, *, count: bool = True):
    """The data stored under ``key`` by :func:`store_entry` (arrays as they were), or None.
    ``count``: tally the look-up (:func:`tally`)."""
    tally = _TALLY if count else Counter()
    if not enabled():
        tally["off"] += 1
        return None
    data = _read(entry_path(kind, key, ".npz"))
    if not isinstance(data, dict) or "__json__" not in data:
        tally["miss"] += 1
        return None
    try:
        value = _unflatten(json.loads(data.pop("__json__").tobytes().decode("utf-8")), data)
    except (ValueError, KeyError, TypeError):
        tally["miss"] += 1
        return None
    tally["hit"] += 1
    return value


def store_entry(kind: str, key: str, value) -> None:
    """Keep ``value`` (nested dicts and lists of JSON values and arrays) under ``key`` (one file, renamed into place)."""
    if not enabled():
        return
    arrays: dict = {}
    text = json.dumps(_flatten(value, arrays, ""))
    arrays["__json__"] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    _write(entry_path(kind, key, ".npz"), lambda f: np.savez(f, **arrays))


def entry_key(kind: str, parts: dict, *, code: tuple = ()) -> str:
    """The key of a stored measurement of ``parts`` made by these libraries and the phongref modules
    ``code`` (with what they import: :func:`source_digest`)."""
    return digest({"kind": kind, **parts, "versions": library_versions(), "phongref": source_digest(*code)})


def produce(path: Path, parts: dict, make, *, code: tuple = ()) -> Path | None:
    """The file ``make(path)`` writes (it returns the path, or None for no file), or the same
    bytes from the cache when ``parts`` and the modules ``code`` are unchanged (:func:`entry_key`)."""
    if not enabled():
        return make(path)
    key = entry_key("file", parts, code=code)
    stored = load_entry("file", key, count=False)
    if stored is not None:
        Path(path).write_bytes(stored["bytes"].tobytes())
        return Path(path)
    out = make(path)
    if out is not None:
        store_entry("file", key, {"bytes": np.frombuffer(Path(out).read_bytes(), dtype=np.uint8)})
    return out


# ---- the command's view ----------------------------------------------------------------------

def info() -> dict:
    """``{"directory", "entries": {kind: n}, "bytes", "bound"}`` of the cache."""
    root = directory() / LAYOUT
    entries: Counter = Counter()
    total = 0
    for p, st in _entries(root):
        if not p.name.endswith(".tmp"):
            entries[p.relative_to(root).parts[0]] += 1
            total += st.st_size
    return {"directory": str(directory()), "entries": dict(sorted(entries.items())), "bytes": total,
            "bound": size_bound()}


def clear() -> int:
    """Delete every entry (and the layout's folders); the number of files removed."""
    import shutil

    root = directory() / LAYOUT
    n = sum(1 for _ in _entries(root))
    shutil.rmtree(root, ignore_errors=True)
    _SIZE.pop(str(directory()), None)
    return n
