"""Bulk parsing of text mesh files (OBJ, OFF, ASCII PLY): whole blocks of lines at numpy speed.

Contract. :class:`Lines` indexes a file's lines once (their byte ranges, vectorized).
:func:`token_starts` finds where a text's whitespace-separated tokens start,
:func:`tokens_per_line` counts each line's tokens in a block of consecutive lines,
:func:`numbers` converts a block of text to one flat array and says whether every token was
a number (never a partial array taken as whole), :func:`blocks` cuts a set of line indices
into runs of consecutive lines of bounded size. Nothing here
raises on malformed text: callers decide, and name the file's line (:meth:`Lines.number`).
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import SceneError

__all__ = ["Lines", "WHITESPACE", "token_starts", "tokens_per_line", "numbers", "indices", "blocks", "BLOCK_LINES"]

#: Bytes that separate tokens (C ``isspace``: what the number parser skips).
WHITESPACE = np.zeros(256, dtype=bool)
WHITESPACE[[9, 10, 11, 12, 13, 32]] = True

#: Lines parsed per block: bounds the temporary arrays (a few MB) whatever the file's size.
BLOCK_LINES = 1 << 17


class Lines:
    """The lines of ``data`` (bytes): ``starts[i]`` and ``ends[i]`` (the position of the line's
    newline, or the end of the data) per line, and the first three bytes of each line
    (``head``, [n, 3] uint8, zero-padded) for classifying lines by their first token.

    ``joined``: positions of line continuations (a backslash before the newline) that the
    caller replaced by spaces; :meth:`number` counts them back into file line numbers.
    """

    def __init__(self, data: bytes, joined: np.ndarray | None = None):
        buf = np.frombuffer(data, dtype=np.uint8)
        nl = np.flatnonzero(buf == 10)
        self.data = data
        self.starts = np.concatenate([[0], nl + 1]).astype(np.int64)
        self.ends = np.concatenate([nl, [len(buf)]]).astype(np.int64)
        padded = np.concatenate([buf, np.full(3, 10, dtype=np.uint8)])
        self.head = np.stack([padded[self.starts + k] for k in range(3)], axis=1)
        self.joined = np.zeros(0, dtype=np.int64) if joined is None else joined

    def __len__(self) -> int:
        return len(self.starts)

    def text(self, i: int) -> str:
        """Line ``i`` decoded (invalid UTF-8 replaced)."""
        return self.data[self.starts[i]:self.ends[i]].decode("utf-8", errors="replace")

    def block(self, a: int, b: int) -> bytes:
        """Lines ``a`` … ``b`` (inclusive) as one bytes object."""
        return self.data[self.starts[a]:self.ends[b]]

    def number(self, i: int) -> int:
        """The 1-based line number in the file of line ``i``."""
        return int(i) + 1 + int(np.searchsorted(self.joined, self.starts[i]))


def token_starts(text: bytes) -> np.ndarray:
    """Where each whitespace-separated token of ``text`` starts (byte positions, ascending)."""
    ws = WHITESPACE[np.frombuffer(text, dtype=np.uint8)]
    start = ~ws
    start[1:] &= ws[:-1]
    return np.flatnonzero(start)


def tokens_per_line(lines: Lines, a: int, b: int) -> np.ndarray:
    """Whitespace-separated tokens on each of the lines ``a`` … ``b``: [b − a + 1] int64."""
    first = token_starts(lines.block(a, b))
    newlines = lines.ends[a:b] - lines.starts[a]
    return np.bincount(np.searchsorted(newlines, first), minlength=b - a + 1).astype(np.int64)


def numbers(text: bytes, expected: int | None, dtype=np.float64) -> np.ndarray | None:
    """All of ``text``'s whitespace-separated numbers as one flat array, or None when some token
    is not a number of ``dtype`` (a word, a malformed number) or, with ``expected``, when the
    text does not hold exactly that many."""
    if expected == 0:
        return np.zeros(0, dtype=dtype)
    with warnings.catch_warnings():
        # numpy < 2.3 warns (and stops) at the first token that is not a number; later ones raise
        warnings.simplefilter("error", DeprecationWarning)
        try:
            out = np.fromstring(text, dtype=dtype, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
    return out if expected is None or len(out) == expected else None


def blocks(index: np.ndarray, size: int = BLOCK_LINES):
    """Runs of consecutive line indices in ``index`` (sorted), each at most ``size`` lines:
    yields (position in ``index`` of the run's first line, first line, last line)."""
    if len(index) == 0:
        return
    breaks = np.flatnonzero(np.diff(index) != 1) + 1
    run_starts = np.concatenate([[0], breaks])
    run_ends = np.concatenate([breaks, [len(index)]])
    for s, e in zip(run_starts.tolist(), run_ends.tolist()):
        for p in range(s, e, size):
            q = min(p + size, e)
            yield p, int(index[p]), int(index[q - 1])


def indices(values: np.ndarray, where: str, path, what: str) -> np.ndarray:
    """Vertex indices read as numbers, as int64: SceneError (naming ``what``) for one that is not
    an integer or is beyond any mesh (|i| ≥ 2⁶², where a cast would wrap)."""
    values = np.asarray(values)
    if values.dtype.kind == "f":
        ok = np.isfinite(values) & (values == np.round(values))
        if not ok.all():
            raise SceneError(where, str(path), f"{what} holds a vertex index that is not an integer")
        if len(values) and np.abs(values).max() >= 2.0 ** 62:
            raise SceneError(where, str(path), f"{what} holds a vertex index beyond any mesh ({np.abs(values).max():g})")
    return values.astype(np.int64)
