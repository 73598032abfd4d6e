#!/usr/bin/env bash
# `make upgrade`: move the pins forward as one tested step.
#   1. re-resolve every dependency to the newest version pyproject.toml's ranges allow (pins cleared);
#   2. run the whole test suite at those versions;
#   3. the pins are written as candidates (scripts/pins.py write) before the suite runs, so that the pin
#      test checks them too; only if the suite passes do they stay, and what moved is printed;
#      otherwise put pyproject.toml back, re-install the old pins and exit 1.
# PYTEST_ARGS passes extra arguments to pytest (as `make test` does).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh          # the pinned environment first: the old pins work
old=$(mktemp)
cp pyproject.toml "$old"
restore() {
  cp "$old" pyproject.toml
  echo "upgrade: the suite failed at the new versions; pyproject.toml is unchanged, re-installing the pins" >&2
  bash scripts/setup.sh
}
.venv/bin/python scripts/pins.py clear
UV="uv"; command -v uv >/dev/null 2>&1 || UV="python3 -m uv"
export UV_PYTHON_DOWNLOADS=never
PY=${PYTHON:-python3.11}; command -v "$PY" >/dev/null 2>&1 || PY=python3
PY_EXE=$("$PY" -c 'import os, sys; print(os.path.realpath(sys.executable))')   # as scripts/setup.sh asks for it
if ! $UV sync -q --upgrade --python "$PY_EXE" \
      --extra render --extra test --extra distributed --extra peers; then
  restore; exit 1
fi
.venv/bin/python scripts/pins.py write          # the candidates, so that the pin test checks them too
# shellcheck disable=SC2086
if ! .venv/bin/python -m pytest -q ${PYTEST_ARGS:-}; then
  restore; exit 1
fi
.venv/bin/python scripts/pins.py diff "$old"
rm -f "$old"
echo "upgrade: the suite passed at the new versions; review and commit pyproject.toml"
