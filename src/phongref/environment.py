"""What made an image: the versions of phongref, the libraries that draw and judge, Mesa and the platform.

A reference image depends on the libraries that drew it (Dr.Jit, Mitsuba, Mesa through pyrender,
numpy's reductions, scikit-image's SSIM). :func:`versions` lists them from the installed packages'
metadata (cheap: nothing is imported); :func:`gl_strings` asks Mesa's OSMesa for its renderer and
version strings in a child process (about a second, once per process); :func:`describe` is both,
the record written into the validation JSON, the HTML report, the reference pack and
``phongref env``. :data:`PINS_FILE` and :func:`pins` read the exact pins the set-up installs.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from functools import lru_cache
from importlib import metadata

from .version import __version__

__all__ = ["LIBRARIES", "SYSTEM_PACKAGES", "versions", "system_packages", "gl_strings", "describe", "text", "pins",
           "pin_mismatches"]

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


def _three_version() -> str:
    """three.js as installed for the peer (peers/node_modules, scripts/setup_peers.sh)."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "peers" / "node_modules" / "three" / "package.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))["version"]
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


def _canonical(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


def pin_mismatches(pinned: dict[str, str] | None = None) -> list[str]:
    """One line per pinned distribution whose installed version is not its pin (or is missing)."""
    pinned = pins() if pinned is None else pinned
    installed = {_canonical(d.metadata["Name"]): d.version for d in metadata.distributions()}
    out = []
    for name, version in sorted(pinned.items()):
        have = installed.get(_canonical(name))
        if have != version:
            out.append(f"{name}: pinned {version}, installed {have or 'nothing'}")
    return out
