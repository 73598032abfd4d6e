#!/usr/bin/env bash
# The GPU check, one prepared script (≤ 8 minutes on one NVIDIA GPU):
#   1. the CUDA variants of the tests (the `device` fixture's [cuda] cases, and every test named *cuda*),
#   2. the quick speed grid with PHONGREF_DEVICE=cuda (raster and the lean Mitsuba anchor on the GPU;
#      the lean OpenGL anchor stays on OSMesa, the CPU),
# and writes one JSON of results:  bash scripts/gpu-check.sh [OUT.json]   (default reports/gpu-check.json)
# Exit status: 0 when the CUDA tests passed and the grid ran, 1 otherwise (the JSON is written either way).
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-reports/gpu-check.json}
mkdir -p "$(dirname "$OUT")"
PY=.venv/bin/python
if [ ! -x "$PY" ]; then
  PHONGREF_BROWSER=0 bash scripts/setup.sh || exit 1
fi
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
GPU=$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null | head -1)

# 1. CUDA tests (≤ 4 min)
start=$(date +%s)
timeout 240 "$PY" -m pytest -q -k "cuda" -p no:cacheprovider --junitxml="$TMP/cuda.xml" tests >"$TMP/tests.log" 2>&1
tests_rc=$?
tests_s=$(( $(date +%s) - start ))

# 2. the quick grid on the GPU (≤ 3.5 min)
start=$(date +%s)
PHONGREF_DEVICE=cuda timeout 210 "$PY" - "$TMP/grid.json" >"$TMP/grid.log" 2>&1 <<'EOF'
import json, sys
from phongref.bench import anchor_grid, machine
cells = anchor_grid(runs=3, references=False)
json.dump({"machine": machine(), "grid": [c.as_json() for c in cells]}, open(sys.argv[1], "w"), indent=1)
for c in cells:
    print(f"{c.triangles:>7} {c.size:>5}²  prepared {c.prepared_ms:7.2f} ms  public {c.public_ms:7.2f} ms  "
          f"lean {c.lean_ms}  ratio {c.ratio:.2f}  public/prepared {c.public_ratio:.2f}  kernels {c.kernels_per_frame}")
EOF
grid_rc=$?
grid_s=$(( $(date +%s) - start ))

"$PY" - "$OUT" "$TMP" "$tests_rc" "$tests_s" "$grid_rc" "$grid_s" "$GPU" <<'EOF'
import json, sys, xml.etree.ElementTree as ET
from pathlib import Path
out, tmp, tests_rc, tests_s, grid_rc, grid_s, gpu = sys.argv[1:8]
tmp = Path(tmp)
tests = {}
if (tmp / "cuda.xml").is_file():
    root = ET.parse(tmp / "cuda.xml").getroot()
    suite = root if root.tag == "testsuite" else root.find("testsuite")
    tests = {k: int(suite.get(k, 0)) for k in ("tests", "failures", "errors", "skipped")}
grid = json.loads((tmp / "grid.json").read_text()) if (tmp / "grid.json").is_file() else None
result = {"gpu": gpu or None, "tests": {"exit": int(tests_rc), "seconds": int(tests_s), **tests,
                                        "log_tail": (tmp / "tests.log").read_text()[-3000:]},
          "grid": {"exit": int(grid_rc), "seconds": int(grid_s), **(grid or {}),
                   "log_tail": (tmp / "grid.log").read_text()[-3000:]}}
Path(out).write_text(json.dumps(result, indent=1))
print(f"gpu-check: {gpu or 'no GPU found'}; CUDA tests exit {tests_rc} {tests}; grid exit {grid_rc}; wrote {out}")
EOF
[ "$tests_rc" = 0 ] && [ "$grid_rc" = 0 ]
