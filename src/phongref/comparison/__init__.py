"""Checking another renderer's image against phongref's reference of a scene, and naming its conventions.

One module per job:

- :mod:`.thresholds` — the default verdict for a renderer that is not phongref, the references, the
  snapping a conformant GPU may do;
- :mod:`.measuring` — the metrics of a candidate on the pixels the verdict judges, with the edge
  tolerance;
- :mod:`.conventions` — the conventions table: one row per diagnosis id (meaning, the option that
  states it, how the diagnosis tries it, how to make it on purpose);
- :mod:`.results` — :class:`Diagnosis` entries and :class:`Tried`;
- :mod:`.search` — the search over single ids, every independent pair and triples;
- :mod:`.compare` — :func:`compare_image` and :class:`Comparison` (``phongref compare``).

The names below are the public ones, imported from those modules.
"""

from __future__ import annotations

from ..metrics import METRICS, RECORDED
from .compare import Comparison, compare_command, compare_image, encoding_flag
from .conventions import BY_ID, CONVENTIONS, DIAGNOSES, UNREPRODUCIBLE, Convention, Variant
from .measuring import EdgeTolerance, edge_tolerance, measure
from .results import Diagnosis, Tried, entry_head
from .search import MIN_EXPLAINED, TRIPLE_POOL, diagnose_image, search
from .thresholds import DEFAULT_THRESHOLDS, REFERENCES, SNAP_BITS, parse_threshold, snap_tolerance, thresholds_with

__all__ = ["compare_image", "diagnose_image", "search", "measure", "Comparison", "Diagnosis", "Tried",
           "DEFAULT_THRESHOLDS", "DIAGNOSES", "CONVENTIONS", "BY_ID", "Convention", "Variant", "REFERENCES",
           "METRICS", "RECORDED", "parse_threshold", "thresholds_with", "MIN_EXPLAINED", "UNREPRODUCIBLE",
           "TRIPLE_POOL", "encoding_flag", "compare_command", "SNAP_BITS", "snap_tolerance", "EdgeTolerance",
           "edge_tolerance", "entry_head"]
