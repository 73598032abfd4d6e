"""What a comparison's diagnosis returns: :class:`Diagnosis` entries and :class:`Tried`, the record
of what the search tried. Plain frozen data with their JSON; no measuring, no search."""

from __future__ import annotations

import math
import shlex
from dataclasses import dataclass, replace

from ..metrics import METRICS
from ..verdict import recheck_command

__all__ = ["Diagnosis", "Tried", "json_metrics", "entry_head"]


def json_metrics(m: dict) -> dict:
    """The metrics of :data:`phongref.metrics.METRICS`, infinities spelled for JSON."""
    out = {}
    for k in METRICS:
        v = m.get(k)
        if isinstance(v, float) and not math.isfinite(v):
            v = None if math.isnan(v) else ("inf" if v > 0 else "-inf")
        out[k] = v
    return out


def entry_head(causes, explains: bool, detail: str = "") -> str:
    """How a diagnosis entry (a :class:`Diagnosis` or its JSON) starts where the CLI and
    :mod:`phongref.testing` print it: ``"a + b (detail): explains"`` or ``"…: does not explain"``."""
    return f"{' + '.join(causes)}{f' ({detail})' if detail else ''}: {'explains' if explains else 'does not explain'}"


@dataclass(frozen=True)
class Diagnosis:
    """One tried explanation: the causes, the corrected comparison's metrics, and whether it passes.

    ``explained`` is the fraction of the squared difference the correction removes, over the pixels
    the verdict judges (:func:`phongref.comparison.measuring.judged`); ``detail`` names the variant
    tried where a cause has several (``"first"``, ``"uniform"``, ...).
    """

    causes: tuple[str, ...]
    metrics: dict
    explains: bool
    explained: float
    detail: str = ""
    #: The ``phongref compare`` argv tokens (``"--encoding", "gamma 2.2"``, ``"--set", "render.ssaa=4"``)
    #: that make phongref render and read the candidate under its conventions, for the causes that are
    #: scene options or encodings (row and channel order are not: they have none).
    reproduce: tuple[str, ...] = ()
    #: The complete command that re-checks the image under those conventions, as argv
    #: (``phongref compare SCENE IMAGE`` with the comparison's own flags); empty where no file names
    #: the scene and the image, or nothing reproduces the causes.
    command: tuple[str, ...] = ()
    #: The named profile (:data:`phongref.profiles.PROFILES`) this entry stands for: the image passes
    #: under that renderer's conventions (``causes`` is then ``("profile NAME",)``, or ``("profile NAME",
    #: ID)`` with a row changing only the shading, e.g. ``gouraud_for_phong``); "" for ids.
    profile: str = ""

    @property
    def command_line(self) -> str:
        """:attr:`command` as one shell-quoted string ("" when there is none)."""
        return shlex.join(self.command) if self.command else ""

    def with_command(self, command) -> "Diagnosis":
        """This entry with :attr:`command` filled in: ``command`` (the ``phongref compare`` argv of
        the comparison: scene, image, its flags) with :attr:`reproduce` put in
        (:func:`phongref.verdict.recheck_command`); the entry as it is where ``command`` is empty or
        nothing reproduces the causes. The one place a recheck command is made."""
        if not (command and self.reproduce):
            return self
        return replace(self, command=recheck_command(command, self.reproduce))

    def as_json(self) -> dict:
        return {"causes": list(self.causes), "metrics": json_metrics(self.metrics), "explains": self.explains,
                "explained": round(self.explained, 6), "detail": self.detail, "reproduce": list(self.reproduce),
                "command": list(self.command), "command_line": self.command_line, "profile": self.profile}


@dataclass(frozen=True)
class Tried:
    """What a diagnosis tried: the single ids that apply to the scene (``singles``; ``inapplicable``:
    those it cannot show), how many pairs of independent ids (``pairs``, every one; ``dependent``: the
    pairs of ids touching the same setting, not tried), and which triples, with the seconds it took."""

    singles: tuple[str, ...] = ()
    inapplicable: tuple[str, ...] = ()
    pairs: int = 0
    dependent: int = 0
    triples: tuple[tuple[str, ...], ...] = ()
    seconds: float = 0.0
    #: Single ids that explain the difference alone: then only the pairs holding one of them are tried.
    explaining: tuple[str, ...] = ()
    #: Pairs tried besides: an id that cannot show alone after each id it needs (``shows_with``).
    partnered: int = 0
    #: The named profiles tried first (those that change the scene).
    profiles: tuple[str, ...] = ()
    #: Ids not tried because they need a render and the search had none (``image_only``: the light install).
    not_tried: tuple[str, ...] = ()

    def sentence(self, *, triples_shown: int | None = None) -> str:
        """One sentence for the CLI and the report: what was tried. ``triples_shown``: name at most this
        many triples and count the rest (the CLI's line), None: all."""
        n = len(self.singles)
        named = self.triples if triples_shown is None else self.triples[:triples_shown]
        triples = "; ".join(" + ".join(t) for t in named)
        if len(named) < len(self.triples):
            triples += f"{'; ' if named else ''}{len(self.triples) - len(named)} more"
        scope = (f"the {self.pairs} independent pairs with {' or '.join(self.explaining)} (which explains alone)"
                 if self.explaining else f"all {self.pairs} pairs of independent ids")
        more = f", {self.partnered} pairs of an id after the one it needs to show" if self.partnered else ""
        profiles = f"the profiles {', '.join(self.profiles)}, " if self.profiles else ""
        skipped = (f"; {len(self.not_tried)} ids that need a render were not tried (no renderer installed)"
                   if self.not_tried else "")
        return (f"tried {profiles}{n} single ids ({', '.join(self.singles) or 'none'}), {scope} "
                f"({self.dependent} pairs touch the same setting and were not tried){more}, "
                f"{len(self.triples)} triples{f' ({triples})' if triples else ''}{skipped}")

    def as_json(self) -> dict:
        return {"singles": list(self.singles), "inapplicable": list(self.inapplicable), "pairs": self.pairs,
                "dependent_pairs": self.dependent, "explaining": list(self.explaining), "partnered": self.partnered,
                "triples": [list(t) for t in self.triples], "profiles": list(self.profiles),
                "not_tried": list(self.not_tried),
                "seconds": round(self.seconds, 3)}
