"""Pictures and the table of each convention mistake `phongref compare` names (docs/checking-your-renderer.md).

    .venv/bin/python scripts/diagnosis_pictures.py [OUT_DIR]     (default docs/img)

For every row of the conventions table (:data:`phongref.comparison.CONVENTIONS`; the injections of
:mod:`phongref.mistakes`, on 96² scenes): the scene's reference (left) and the candidate with that
mistake, as its file is read (right), written as ``diagnosis-<id>.png`` (sRGB, for a browser).
Prints, as a Markdown table, each row's meaning and what states it, the candidate's SSIM, its share
of pixels within one code of the reference (all, interior, silhouettes), the default verdict, and
what the diagnosis names first.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from phongref import render
from phongref.comparison import BY_ID, CONVENTIONS, compare_image
from phongref.imageio import save_png
from phongref.mistakes import candidate, mistakes

SIZE = 96


def main(out: Path) -> None:
    table = mistakes(SIZE)
    assert list(table) == [c.id for c in CONVENTIONS]
    out.mkdir(parents=True, exist_ok=True)
    print("| id | the mistake | stated by | SSIM | within 1 code | interior within 1 code | silhouettes within 1 code "
          "| default verdict | named first | picture |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for cause, mistake in table.items():
            ref = render(mistake.scene)
            c = compare_image(mistake.scene, candidate(mistake, Path(tmp) / f"{cause}.png"), diagnose=True)
            first = c.diagnosis[0] if c.diagnosis else None
            gap = np.ones((SIZE, 2, 3), np.float32)
            save_png(np.concatenate([ref, gap, c.maps["candidate"]], axis=1), out / f"diagnosis-{cause}.png")
            m = c.metrics
            named = f"{' + '.join(first.causes)}{', explains' if first.explains else ''}" if first else "—"
            row = BY_ID[cause]
            print(f"| `{cause}` | {row.meaning} | {row.states.replace('|', '/')} | {m['ssim']:.4f} | "
                  f"{100 * m['within_1lsb']:.1f} % | {100 * m['within_1lsb_interior']:.1f} % | "
                  f"{100 * m['within_1lsb_silhouette']:.1f} % | {'pass' if c.passed else 'FAIL'} | {named} | "
                  f"![](img/diagnosis-{cause}.png) |")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/img"))
