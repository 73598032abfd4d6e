#!/usr/bin/env bash
# One-shot set-up for a fresh Debian machine (run as root, or with the packages present).
# Idempotent: each step checks whether it is needed first.
set -euo pipefail
cd "$(dirname "$0")/.."

need_pkgs=()
# Mesa's off-screen OpenGL for the pyrender reference.
ldconfig -p | grep -q 'libOSMesa\.so\.8' || need_pkgs+=(libosmesa6)
# Dr.Jit/Mitsuba abort on Debian's default LLVM 14/15: they need libLLVM >= 16.
have_llvm=0
for f in /usr/lib/*/libLLVM-19.so* /usr/lib/*/libLLVM.so.19* /usr/lib/libLLVM-19.so*; do
  [ -e "$f" ] && have_llvm=1
done
[ "$have_llvm" = 1 ] || need_pkgs+=(libllvm19)
# Chromium: the three.js peer renders in it (WebGL2 on SwiftShader), and the report test opens the report.
command -v chromium >/dev/null 2>&1 || need_pkgs+=(chromium)
# node and npm install three.js at its exact pin (scripts/setup_peers.sh).
command -v npm >/dev/null 2>&1 || need_pkgs+=(nodejs npm)
if ((${#need_pkgs[@]})); then
  echo "setup: installing Debian packages: ${need_pkgs[*]}"
  if [ "$(id -u)" != 0 ]; then
    echo "setup: need root to install ${need_pkgs[*]} (apt-get install -y ${need_pkgs[*]})" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${need_pkgs[@]}" >/dev/null
fi

PY=${PYTHON:-python3.11}
# The uv the set-up installs where none is there (the package versions themselves are pinned in
# pyproject.toml's [tool.uv] constraint-dependencies, so any uv resolves to the same environment).
UV_VERSION=0.13.15
command -v "$PY" >/dev/null 2>&1 || PY=python3
if ! command -v uv >/dev/null 2>&1 && ! "$PY" -m uv --version >/dev/null 2>&1; then
  echo "setup: installing uv with pip"
  if ! "$PY" -m pip --version >/dev/null 2>&1; then
    [ "$(id -u)" = 0 ] && apt-get install -y -qq --no-install-recommends python3-pip >/dev/null
  fi
  # Debian's own Python is "externally managed" (PEP 668): uv is a standalone tool, allow it there
  "$PY" -m pip install -q "uv==$UV_VERSION" 2>/dev/null || "$PY" -m pip install -q --break-system-packages "uv==$UV_VERSION"
fi
UV="uv"
command -v uv >/dev/null 2>&1 || UV="$PY -m uv"

export UV_PYTHON_DOWNLOADS=never
# Exactly the pinned versions (uv sync also removes what they do not list).
# The interpreter by its real path (a pyenv shim, or a link, is another request to uv: it would remove
# and re-create the whole .venv on every set-up).
PY_EXE=$("$PY" -c 'import os, sys; print(os.path.realpath(sys.executable))')
$UV sync -q --python "$PY_EXE" --extra render --extra test --extra distributed --extra peers
# Compiled bytecode, so that a process started with PYTHONDONTWRITEBYTECODE=1 does not compile every
# module again: the installed packages once per change of what is installed (uv's --compile-bytecode
# would recompile all of them on every set-up, 17 s), and phongref's own sources (compileall skips
# what is up to date).
stamp=.venv/.phongref-bytecode
installed=$(ls -d .venv/lib/python*/site-packages/*.dist-info | sha1sum)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$installed" ]; then
  .venv/bin/python -m compileall -q -j 0 .venv/lib/python*/site-packages >/dev/null 2>&1 || true
  echo "$installed" > "$stamp"
fi
.venv/bin/python -m compileall -q src/phongref
# The npm side of the peers: three.js at the version peers/package.json pins.
bash scripts/setup_peers.sh >/dev/null
