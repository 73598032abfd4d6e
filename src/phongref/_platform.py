"""Start-up checks: find a usable libLLVM for Dr.Jit before anything aborts.

Dr.Jit's CPU backend loads a system libLLVM. With only Debian's LLVM 14/15 it
initialises, but the first Mitsuba render aborts the whole process
(``LLVM ERROR: Cannot select ... fminimum``). We look first and say so in one
line instead.
"""

from __future__ import annotations

import glob
import os
import re

from .errors import PlatformError

MIN_LLVM = 16
_FIX = "fix: apt-get install libllvm19 (or point DRJIT_LIBLLVM_PATH at a libLLVM >= 16)"
_LIB_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib", "/usr/local/lib")
_checked = False


def _version_of(path: str) -> int | None:
    match = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)", os.path.basename(path))
    return int(match.group(1)) if match else None


def find_libllvm() -> tuple[str | None, int | None]:
    """Return ``(path, major_version)`` of the libLLVM Dr.Jit will pick, or ``(None, None)``."""
    override = os.environ.get("DRJIT_LIBLLVM_PATH")
    if override:
        return override, _version_of(os.path.realpath(override)) or _version_of(override)
    best = (None, None)
    for folder in _LIB_DIRS:
        for path in glob.glob(os.path.join(folder, "libLLVM*.so*")):
            version = _version_of(path)
            if version is not None and (best[1] is None or version > best[1]):
                best = (path, version)
    return best


def check_llvm() -> None:
    """Raise :class:`PlatformError` (one line, with the fix) unless Dr.Jit can use libLLVM >= 16."""
    global _checked
    if _checked:
        return
    path, version = find_libllvm()
    if path is None:
        raise PlatformError(f"phongref: Dr.Jit found no libLLVM; {_FIX}")
    if version is not None and version < MIN_LLVM:
        raise PlatformError(f"phongref: the newest libLLVM is {version} ({path}), Dr.Jit needs >= {MIN_LLVM}; {_FIX}")
    import drjit as dr

    if not dr.has_backend(dr.JitBackend.LLVM):
        raise PlatformError(f"phongref: Dr.Jit could not load {path}; {_FIX}")
    loaded = dr.detail.llvm_version()
    if loaded[0] < MIN_LLVM:
        raise PlatformError(f"phongref: Dr.Jit loaded LLVM {loaded[0]}, it needs >= {MIN_LLVM}; {_FIX}")
    _checked = True
