#!/usr/bin/env bash
# The npm side of phongref's peers (issue 28): three.js at the exact version peers/package.json pins,
# into peers/node_modules (git-ignored). Idempotent: does nothing when that version is installed.
# VTK comes from the Python extra `phongref[peers]`; Chromium and OSMesa are Debian packages
# (chromium, libosmesa6) that scripts/setup.sh installs.
set -euo pipefail
cd "$(dirname "$0")/../peers"
want=$(node -e 'console.log(require("./package.json").dependencies.three)')
have=$(node -e 'try { console.log(require("./node_modules/three/package.json").version) } catch (e) { console.log("") }')
if [ "$have" = "$want" ]; then
  echo "three.js $want already installed (peers/node_modules)"
  exit 0
fi
command -v npm >/dev/null || { echo "npm is missing: apt-get install -y nodejs npm" >&2; exit 1; }
# no lock file is kept in git (it would record the registry's addresses): the exact pin is the lock
npm install --no-package-lock --no-audit --no-fund --loglevel=error
echo "three.js $(node -e 'console.log(require("./node_modules/three/package.json").version)') installed (peers/node_modules)"
