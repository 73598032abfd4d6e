"""What made an image: the versions of phongref, the libraries that draw and judge, Mesa and the platform.

A reference image depends on the libraries that drew it (Dr.Jit, Mitsuba, Mesa through pyrender,
numpy's reductions, scikit-image's SSIM). :func:`versions` lists them from the installed packages'
metadata (cheap: nothing is imported); :func:`gl_strings` asks Mesa's OSMesa for its renderer and
version strings in a child process (about a second, once per process); :func:`describe` is both,
the record written into the validation JSON, the HTML report, the reference pack and
``phongref env``. :data:`PINS_FILE` and :func:`pins` read the exact pins the set-up installs.

:data:`EXTRAS` says which optional part of the install each library comes with: the core (``pip install
phongref``: numpy, the image readers, the metrics, the report) checks images against a pack's stored
references; rendering needs the ``render`` extra. :func:`missing_extra` turns the import error of a
library the install lacks into one :class:`~phongref.errors.PlatformError` naming the extra.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from functools import lru_cache
from importlib import metadata

from .errors import PlatformError
from .version import __version__

__all__ = ["EXTRAS", "importable", "missing_extra", "canonical_name", "LIBRARIES", "SYSTEM_PACKAGES", "versions", "system_packages", "gl_strings", "describe", "text", "pins",
           "pin_mismatches", "three_dir", "peers_dir"]

#: The optional parts of the install (pyproject.toml's extras) → the top-level modules they bring, by
#: import name, and what needs them. The core install (``pip install phongref``) has none of them.
EXTRAS = {
    "render": {"modules": {"drjit": "drjit", "mitsuba": "mitsuba", "pyrender": "pyrender", "OpenGL": "PyOpenGL",
                           "trimesh": "trimesh", "fast_simplification": "fast-simplification", "scipy": "scipy",
                           "skimage": "scikit-image"},
               "for": "rendering (phongref's rasterizer, the pyrender and Mitsuba references, mesh files, surfaces)"},
    "peers": {"modules": {"vtk": "vtk"}, "for": "the VTK peer"},
    "distributed": {"modules": {"dask": "dask", "distributed": "distributed"}, "for": "running cases on a Dask cluster"},
}


def importable(module: str) -> bool:
    """Whether top-level ``module`` can be imported here (found on the path; nothing is imported)."""
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # not importable as it stands (blocked, or a broken parent)
        return False


def missing_extra(exc: ImportError) -> PlatformError | None:
    """The :class:`PlatformError` for ``exc`` where it is the import of a module an extra of
    :data:`EXTRAS` brings and this install lacks (None for any other import error): one line naming
    the module, what needs it and the install command. A library that is there but fails to import
    (a broken or mismatched install) is not "missing": None, so that its own error shows."""
    name = (getattr(exc, "name", None) or "").split(".")[0]
    if not isinstance(exc, ModuleNotFoundError) or not name or importable(name):
        return None
    for extra, part in EXTRAS.items():
        if name in part["modules"]:
            dist = part["modules"][name]
            line = (f"{part['for']} needs phongref's '{extra}' extra, and {dist} is not installed here: "
                    f"pip install 'phongref[{extra}]'")
            if extra == "render":
                line += (" (checking images against a pack's stored references needs none: "
                         "phongref validate --candidates DIR --pack PACK)")
            return PlatformError(line)
    return None


#: Distribution name → the key it has in :func:`versions` (the libraries a reference depends on).
LIBRARIES = {"drjit": "drjit", "mitsuba": "mitsuba", "pyrender": "pyrender", "PyOpenGL": "pyopengl",
             "numpy": "numpy", "scikit-image": "scikit-image", "scipy": "scipy", "trimesh": "trimesh",
             "flip-evaluator": "flip-evaluator", "vtk": "vtk"}

#: The Debian packages the set-up installs (scripts/setup.sh): Mesa's OSMesa, the LLVM Dr.Jit loads, the
#: browser of the report test. Debian's archive keeps only its current builds, so they are recorded, not pinned.
SYSTEM_PACKAGES = ("libosmesa6", "libllvm19", "chromium")

_GL_PROBE = r"""
import ctypes, os
os.environ["PYOPENGL_PLATFORM"] = "osmesa"
from OpenGL import GL, osmesa
ctx = osmesa.OSMesaCreateContextAttribs([osmesa.OSMESA_FORMAT, osmesa.OSMESA_RGBA, osmesa.OSMESA_DEPTH_BITS, 24,
    osmesa.OSMESA_PROFILE, osmesa.OSMESA_CORE_PROFILE, osmesa.OSMESA_CONTEXT_MAJOR_VERSION, 3,
    osmesa.OSMESA_CONTEXT_MINOR_VERSION, 3, 0], None)
buf = (ctypes.c_ubyte * 16)()
osmesa.OSMesaMakeCurrent(ctx, buf, GL.GL_UNSIGNED_BYTE, 2, 2)
for name in ("GL_VENDOR", "GL_RENDERER", "GL_VERSION", "GL_SHADING_LANGUAGE_VERSION"):
    print(name + "=" + GL.glGetString(getattr(GL, name)).decode())
"""


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def versions() -> dict[str, str]:
    """``{"phongref", "python", "platform", "drjit", "mitsuba", "pyrender", "pyopengl", "numpy", …}``:
    the installed versions (``"not installed"`` where a library is absent), from package metadata."""
    out = {"phongref": __version__, "python": platform.python_version(),
           "platform": f"{platform.system()} {platform.release()} {platform.machine()}"}
    libc = platform.libc_ver()
    if libc[0]:
        out["libc"] = f"{libc[0]} {libc[1]}"
    for dist, key in LIBRARIES.items():
        out[key] = _version(dist) or "not installed"
    out["three"] = _three_version()
    return out


def peers_dir():
    """The checkout's ``peers/`` folder: the npm project (``package.json``, the pins) that
    ``scripts/setup_peers.sh`` installs three.js into."""
    from pathlib import Path

    return Path(__file__).resolve().parents[2] / "peers"


def three_dir():
    """The three.js package the ``three`` peer runs: ``$PHONGREF_THREE_DIR``, else
    ``peers/node_modules/three`` (:func:`peers_dir`)."""
    from pathlib import Path

    env = os.environ.get("PHONGREF_THREE_DIR")
    return Path(env) if env else peers_dir() / "node_modules" / "three"


def _three_version() -> str:
    """The version of :func:`three_dir`'s three.js."""
    import json

    try:
        return json.loads((three_dir() / "package.json").read_text(encoding="utf-8"))["version"]
    except (OSError, ValueError, KeyError):
        return "not installed"


@lru_cache(maxsize=1)
def system_packages() -> dict[str, str]:
    """``{package: version}`` of :data:`SYSTEM_PACKAGES` as dpkg has them (``"not installed"``); ``{}``
    where there is no dpkg (not a Debian machine)."""
    try:
        done = subprocess.run(["dpkg-query", "-W", "-f", "${Package}=${Version}\\n", *SYSTEM_PACKAGES],
                              capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return {}
    found = dict(line.split("=", 1) for line in done.stdout.splitlines() if "=" in line)
    return {name: found.get(name) or "not installed" for name in SYSTEM_PACKAGES}


@lru_cache(maxsize=1)
def gl_strings() -> dict[str, str]:
    """Mesa's ``GL_VENDOR``, ``GL_RENDERER``, ``GL_VERSION`` and ``GL_SHADING_LANGUAGE_VERSION`` as
    OSMesa reports them for the core-profile context pyrender uses (keys ``vendor``, ``renderer``,
    ``version``, ``shading_language_version``); ``{"error": …}`` where no context opens."""
    if not importable("OpenGL"):  # the light install: nothing here draws with GL
        return {"error": "not asked: PyOpenGL is not installed (it comes with the 'render' extra)"}
    env = dict(os.environ, PYOPENGL_PLATFORM="osmesa")
    try:
        done = subprocess.run([sys.executable, "-c", _GL_PROBE], capture_output=True, text=True, env=env,
                              timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        return {"error": f"no OSMesa context: {e}"}
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": f"no OSMesa context: {last}"}
    pairs = (line.partition("=") for line in done.stdout.splitlines() if "=" in line)
    return {k.lower().removeprefix("gl_"): v for k, _, v in pairs}


def describe(*, gl: bool = True) -> dict:
    """:func:`versions`, ``"system"``: :func:`system_packages`, and ``"gl"``: :func:`gl_strings` (unless
    ``gl=False``)."""
    out = versions()
    out["system"] = system_packages()
    if gl:
        out["gl"] = gl_strings()
    return out


def text(record: dict) -> str:
    """``record`` (:func:`describe` or :func:`versions`) as aligned ``name  version`` lines."""
    flat = {k: v for k, v in record.items() if not isinstance(v, dict)}
    for group in ("system", "gl"):
        flat.update({f"{group} {k}": v for k, v in record.get(group, {}).items()})
    width = max(map(len, flat))
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in flat.items())


def pins(pyproject=None) -> dict[str, str]:
    """The exact pins the set-up installs: ``[tool.uv] constraint-dependencies`` of ``pyproject.toml``
    (the repository's, next to the package's source), as ``{distribution: version}``; ``{}`` where the
    file is not there (an installed wheel)."""
    import tomllib
    from pathlib import Path

    path = Path(pyproject) if pyproject else Path(__file__).resolve().parents[2] / "pyproject.toml"
    if not path.is_file():
        return {}
    spec = tomllib.loads(path.read_text(encoding="utf-8")).get("tool", {}).get("uv", {})
    out = {}
    for line in spec.get("constraint-dependencies", []):
        name, sep, version = line.partition("==")
        if sep:
            out[name.strip()] = version.split(";")[0].strip()
    return out


def canonical_name(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


def pin_mismatches(pinned: dict[str, str] | None = None) -> list[str]:
    """One line per pinned distribution whose installed version is not its pin (or is missing)."""
    pinned = pins() if pinned is None else pinned
    installed = {canonical_name(d.metadata["Name"]): d.version for d in metadata.distributions()}
    out = []
    for name, version in sorted(pinned.items()):
        have = installed.get(canonical_name(name))
        if have != version:
            out.append(f"{name}: pinned {version}, installed {have or 'nothing'}")
    return out
