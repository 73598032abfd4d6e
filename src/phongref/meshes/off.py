"""Object File Format: :func:`read_off` reads ``OFF`` (and its ``C``/``N``/``ST`` variants)
polygons into a :class:`~phongref.meshes.Mesh`.

In bulk: comments (``#`` to the end of the line) and blank lines are dropped, the body's
lines are counted and converted to numbers in one step (:mod:`.text`), then vertices (the
first three numbers of each of the ``nv`` vertex lines; normals the next three with ``N``)
and faces (``k i1 … ik``, trailing colour values ignored) are gathered with index arithmetic.
A malformed line raises one :class:`~phongref.SceneError` naming its line number.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import SceneError
from .mesh import Mesh
from .polygons import triangulate
from .text import Lines, blocks, indices, numbers, tokens_per_line

__all__ = ["read_off"]


def read_off(path: Path, where: str) -> Mesh:
    """The OFF at ``path`` as a :class:`~phongref.meshes.Mesh` (see the module's contract)."""
    data = path.read_bytes()
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    if b"#" in data:
        data = re.sub(rb"#[^\n]*", b"", data)
    lines = Lines(data)
    count = np.zeros(len(lines), dtype=np.int64)
    for _, a, b in blocks(np.arange(len(lines))):
        count[a:b + 1] = tokens_per_line(lines, a, b)
    full = np.flatnonzero(count)  # the lines that hold something
    if not len(full) or not lines.text(full[0]).split()[0].endswith("OFF"):
        raise SceneError(where, str(path), "cannot be read as a mesh (no OFF header)")
    first = lines.text(full[0]).split()
    head = first[0]
    if head.lstrip("STCN") != "OFF":
        raise SceneError(where, str(path), f"unsupported OFF variant {head!r}")
    body = 1
    rest = first[1:]
    if not rest:
        if len(full) < 2:
            raise SceneError(where, str(path), "the file ends before the vertex and face counts")
        rest, body = lines.text(full[1]).split(), 2
    try:
        nv, nf = int(rest[0]), int(rest[1])
    except (IndexError, ValueError):
        raise SceneError(where, str(path), f"line {lines.number(full[body - 1])}: expected the vertex and face "
                         f"counts, found {' '.join(rest)!r}") from None
    if nv < 0 or nf < 0:
        raise SceneError(where, str(path), f"negative counts ({nv} vertices, {nf} faces)")
    used = full[body:body + nv + nf]
    if len(used) < nv:
        raise SceneError(where, str(path), f"the header promises {nv} vertices, the file has {len(used)}")
    per_line = count[used]
    offset = np.cumsum(per_line) - per_line
    text = lines.data[lines.starts[used[0]]:lines.ends[used[-1]]] if len(used) else b""
    tokens = numbers(text, int(per_line.sum()))
    if tokens is None:  # name the line of the first token that is not a number
        for i in used.tolist():
            for token in lines.text(i).split():
                try:
                    float(token)
                except ValueError:
                    raise SceneError(where, str(path), f"line {lines.number(i)}: {token!r} is not a number") from None
        raise SceneError(where, str(path), "the body holds something that is not a number")
    need = 6 if "N" in head else 3
    short = per_line[:nv] < need
    if short.any():
        i = int(used[np.argmax(short)])
        raise SceneError(where, str(path), f"line {lines.number(i)}: {lines.text(i).strip()!r} holds a vertex that "
                         f"is not {need} numbers")
    at = offset[:nv, None] + np.arange(need)
    V = tokens[at[:, :3]]
    normals = tokens[at[:, 3:6]] if need == 6 else None
    k = tokens[offset[nv:]]
    bad = (k < 0) | (k != np.round(k)) | (k + 1 > per_line[nv:])
    if bad.any():
        i = int(used[nv + np.argmax(bad)])
        raise SceneError(where, str(path), f"line {lines.number(i)}: {lines.text(i).strip()!r} is not a face "
                         "(a corner count k, then k vertex indices)")
    counts = k.astype(np.int64)
    first_corner = np.repeat(offset[nv:] + 1, counts)
    within = np.arange(int(counts.sum()), dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    corners = indices(tokens[first_corner + within], where, path, "a face")
    faces, polygon = triangulate(corners, counts)
    return Mesh(V, faces, normals, None, path.stem, None if (counts == 3).all() else polygon)
