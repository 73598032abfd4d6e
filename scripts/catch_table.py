"""Which pack cases catch which mistake: the per-id catch table of docs/checking-your-renderer.md.

    .venv/bin/python scripts/catch_table.py [PACK] [--json FILE]

Exports the default suite's reference pack (or reads PACK), then makes every id of the diagnosis
vocabulary on every pack case it applies to (:func:`phongref.testing.mistaken`: the scene
changed as a renderer with that mistake renders it, or the image stored the wrong way, an 8-bit
PNG), judges each candidate against the case's stored reference under the default verdict
(:func:`phongref.testing.catches`), and prints one Markdown row per id: the cases tried, how
many catch it, and which.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path


def main(argv) -> int:
    from phongref.export import export_suite, load_pack
    from phongref.testing import catches

    json_file = None
    if "--json" in argv:
        i = argv.index("--json")
        json_file = Path(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        pack = Path(argv[0]) if argv else Path(tmp) / "pack"
        if not argv:
            export_suite(pack)
        cases = load_pack(pack)
        table = catches(cases, out=Path(tmp) / "mistakes",
                        progress=lambda i, c: print(f"[{i + 1}/{len(cases)}] {c.id}", file=sys.stderr))
    tried = table.pop("tried")
    print(f"{len(cases)} pack cases; {time.perf_counter() - t0:.0f} s")
    print("| id | cases tried | cases that catch it | which (first six) |")
    print("|---|---|---|---|")
    for m, ids in table.items():
        print(f"| `{m}` | {tried[m]} | {len(ids)} | {', '.join(f'`{c}`' for c in ids[:6])}{' …' if len(ids) > 6 else ''} |")
    missed = [m for m, ids in table.items() if not ids]
    print("every id caught" if not missed else f"not caught: {', '.join(missed)}")
    if json_file:
        json_file.write_text(json.dumps({"caught": table, "tried": tried}, indent=1))
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
