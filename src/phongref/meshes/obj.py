"""Wavefront OBJ: :func:`read_obj` reads vertices, normals, polygon faces (``v``, ``v/vt``,
``v//vn``, ``v/vt/vn``; negative indices count back), ``usemtl`` groups and ``mtllib``
libraries into a :class:`~phongref.meshes.Mesh` with one vertex per distinct corner.

The file is parsed in bulk: its lines are classified by their first token at once, then each
run of consecutive ``v``, ``vn`` or ``f`` lines is converted as one block of numbers
(:mod:`.text`); a block whose lines do not all have the common shape (``v x y z``, corners
of one form) is read line by line, and a malformed line raises a
:class:`~phongref.SceneError` naming its line number.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from .mesh import Mesh
from .mtl import read_mtl
from .polygons import triangulate
from .text import WHITESPACE, Lines, blocks, numbers, token_starts, tokens_per_line

__all__ = ["read_obj"]

#: Line classes by first token.
_SKIP, _V, _VT, _VN, _F, _OTHER = range(6)
_TAGS = {"v": _V, "vt": _VT, "vn": _VN, "f": _F}


def _classify(lines: Lines):
    """Each line's class; the (line, tag, rest) of lines that are neither of v/vt/vn/f nor blank."""
    c0, c1, c2 = (lines.head[:, k] for k in range(3))
    ws1, ws2 = WHITESPACE[c1], WHITESPACE[c2]
    cls = np.full(len(lines), _OTHER, dtype=np.uint8)
    cls[(c0 == ord("v")) & ws1] = _V
    cls[(c0 == ord("v")) & (c1 == ord("t")) & ws2] = _VT
    cls[(c0 == ord("v")) & (c1 == ord("n")) & ws2] = _VN
    cls[(c0 == ord("f")) & ws1] = _F
    cls[(c0 == ord("#")) | (c0 == 10)] = _SKIP
    others = []
    for i in np.flatnonzero(cls == _OTHER).tolist():  # rare: usemtl, mtllib, o, g, s, indented lines
        text = lines.text(i)
        parts = text.split()
        if not parts or parts[0].startswith("#"):
            cls[i] = _SKIP
        elif parts[0] in _TAGS:
            cls[i] = _TAGS[parts[0]]
        else:
            others.append((i, parts[0], parts, text))
    return cls, others


def _rows(lines: Lines, index: np.ndarray, tag: bytes, where: str, path: Path) -> np.ndarray:
    """The first three numbers of each line in ``index`` (``v`` or ``vn`` lines): [len, 3] float64."""
    out = np.empty((len(index), 3))
    for p, a, b in blocks(index):
        n = b - a + 1
        count = tokens_per_line(lines, a, b)
        block = lines.block(a, b)
        got = numbers(block.replace(tag, b" " * len(tag)), 3 * n) if (count == 4).all() else None
        if got is None:  # lines of another shape (a w, colours, a stray word): line by line
            got = np.empty((n, 3))
            for k, line in enumerate(block.split(b"\n")):
                parts = line.split()
                try:
                    got[k] = [float(x) for x in parts[1:4]]
                except ValueError:
                    raise SceneError(where, str(path), f"line {lines.number(a + k)}: "
                                     f"{line.decode('utf-8', errors='replace').strip()!r} holds a vertex that is "
                                     "not three numbers") from None
        out[p:p + n] = got.reshape(n, 3)
    return out


def _corner_fields(token: bytes) -> tuple[int, bytes]:
    """How many indices a corner token holds, and the separator to blank: ``a``, ``a/b``, ``a//c``, ``a/b/c``."""
    slashes = token.count(b"/")
    if slashes == 2 and b"//" in token:
        return 2, b"//"
    return slashes + 1, b"/"


def _face_block(lines: Lines, a: int, b: int, where: str, path: Path):
    """Corners of the ``f`` lines ``a`` … ``b``: per line its corner count, and per corner
    its raw (v, vt, vn) indices as written (0: not given)."""
    block = lines.block(a, b)
    buf = np.frombuffer(block, dtype=np.uint8)
    first = token_starts(block)
    line = np.searchsorted(lines.ends[a:b] - lines.starts[a], first)
    count = np.bincount(line, minlength=b - a + 1)
    corners = count - 1
    tag = np.cumsum(count) - count  # index (among tokens) of each line's "f"
    fields, sep = (1, b"/") if len(first) <= 1 else _corner_fields(block[first[1]:].split(None, 1)[0])
    nc = int(corners.sum())
    raw = None
    if len(first) and b"/" in block:
        slashes = np.add.reduceat((buf == ord("/")).astype(np.int32), first)
    else:
        slashes = np.zeros(len(first), dtype=np.int32)
    slashes[tag] = fields - 1 if sep == b"/" else 2  # the "f" tokens take the common count
    if fields <= 3 and (slashes == (fields - 1 if sep == b"/" else 2)).all() \
            and block.count(b"//") == (nc if sep == b"//" else 0):
        text = block.replace(b"f", b" ").replace(sep, b" " * len(sep))
        got = numbers(text, fields * nc, np.int64)
        if got is not None:
            got = got.reshape(nc, fields)
            zero = np.zeros(nc, dtype=np.int64)
            raw = (got[:, 0], got[:, 1] if fields == 3 or (fields == 2 and sep == b"/") else zero,
                   got[:, -1] if (fields == 2 and sep == b"//") or fields == 3 else zero)
    if raw is None:  # corners of mixed forms, or a malformed one: line by line, the error names the line
        v, t, n = [], [], []
        for k, text in enumerate(block.split(b"\n")):
            for c in text.split()[1:]:
                parts = c.split(b"/")
                try:
                    v.append(int(parts[0]))
                    t.append(int(parts[1]) if len(parts) > 1 and parts[1] else 0)
                    n.append(int(parts[2]) if len(parts) > 2 and parts[2] else 0)
                except ValueError:
                    raise SceneError(where, str(path), f"line {lines.number(a + k)}: face corner "
                                     f"{c.decode('utf-8', errors='replace')!r} is not a vertex index "
                                     "(v, v/vt, v//vn or v/vt/vn)") from None
        raw = tuple(np.array(x, dtype=np.int64) for x in (v, t, n))
    return corners.astype(np.int64), raw


def _resolve(raw: np.ndarray, before, optional: bool) -> np.ndarray:
    """0-based indices from the file's 1-based ones; negative ones count back from the last
    one read before the face (``before()``: per corner, computed only when some index is
    negative); 0 is "none" (−1) where the index is optional."""
    if optional and not raw.any():
        return np.full(len(raw), -1, dtype=np.int64)
    if (raw > 0).all():
        return raw - 1
    out = np.where(raw > 0, raw - 1, before() + raw)
    if optional:
        out[raw == 0] = -1
    return out


def _corner_vertices(keys: np.ndarray, n_vertices: int):
    """One vertex per distinct (v, vt, vn) corner, in sorted order: (unique keys [u, 3], corner → vertex)."""
    if (keys[:, 1:] == -1).all():  # positions only: the identity, less the vertices no face uses
        used = np.bincount(keys[:, 0], minlength=n_vertices) > 0
        if used.all():
            ids = np.arange(n_vertices, dtype=np.int64)
            return np.stack([ids, np.full(n_vertices, -1), np.full(n_vertices, -1)], axis=1), keys[:, 0].copy()
        remap = np.cumsum(used) - 1
        ids = np.flatnonzero(used)
        return np.stack([ids, np.full(len(ids), -1), np.full(len(ids), -1)], axis=1), remap[keys[:, 0]]
    lo = keys.min(axis=0)
    span = keys.max(axis=0) - lo + 1
    if float(span[0]) * float(span[1]) * float(span[2]) < 2.0 ** 62:  # one int64 key: a 1-D sort
        k = keys - lo
        packed = (k[:, 0] * span[1] + k[:, 1]) * span[2] + k[:, 2]
        unique, inverse = np.unique(packed, return_inverse=True)
        rows = np.stack([unique // (span[1] * span[2]), (unique // span[2]) % span[1], unique % span[2]], axis=1)
        return rows + lo, inverse.ravel()
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    return unique, inverse.ravel()


def read_obj(path: Path, where: str) -> Mesh:
    """The OBJ at ``path`` as a :class:`~phongref.meshes.Mesh` (see the module's contract)."""
    from ..scene import Material

    data = path.read_bytes()
    if b"\r" in data:  # Windows and old Mac line ends: one newline each
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    joined = None
    if b"\\\n" in data:  # line continuations: one logical line (line numbers still count them)
        buf = np.frombuffer(data, dtype=np.uint8)
        nl = np.flatnonzero(buf[1:] == 10) + 1
        joined = nl[buf[nl - 1] == ord("\\")]
        data = data.replace(b"\\\n", b"  ")
    lines = Lines(data, joined)
    cls, others = _classify(lines)
    v_lines = np.flatnonzero(cls == _V)
    vn_lines = np.flatnonzero(cls == _VN)
    vt_lines = np.flatnonzero(cls == _VT)
    f_lines = np.flatnonzero(cls == _F)
    if not len(f_lines):
        raise SceneError(where, str(path), "the file holds no faces")
    libs, events = [], []  # events: (line, material name) of each usemtl
    for i, tag, parts, text in others:
        if tag == "usemtl":
            events.append((i, " ".join(parts[1:])))
        elif tag == "mtllib":
            libs.append(text.split(None, 1)[1].strip())
    V = _rows(lines, v_lines, b"v", where, path)
    counts, vs, ts, ns = [], [], [], []
    for _, a, b in blocks(f_lines):
        c, (v, t, n) = _face_block(lines, a, b, where, path)
        counts.append(c)
        vs.append(v)
        ts.append(t)
        ns.append(n)
    counts = np.concatenate(counts)

    def before(x):
        """Per corner, how many of the lines ``x`` came before its face: negative indices count back from there."""
        return lambda: np.repeat(np.searchsorted(x, f_lines), counts)

    keys = np.empty((int(counts.sum()), 3), dtype=np.int64)
    for j, (raw, x) in enumerate(((vs, v_lines), (ts, vt_lines), (ns, vn_lines))):
        keys[:, j] = _resolve(np.concatenate(raw), before(x), j > 0)
        raw.clear()
    bad = (keys[:, 0] < 0) | (keys[:, 0] >= len(V))
    if bad.any():
        raise SceneError(where, str(path), f"a face refers to vertex {int(keys[np.argmax(bad), 0]) + 1}, "
                         f"but the file has {len(V)} vertices")
    # the file's split: one vertex per distinct (v, vt, vn) corner
    unique, corner_vertex = _corner_vertices(keys, len(V))
    del keys
    notes = []
    normals = None
    has_n = unique[:, 2] >= 0
    if has_n.any():
        VN = _rows(lines, vn_lines, b"vn", where, path)
        if has_n.all():
            if unique[:, 2].max() >= len(VN):
                raise SceneError(where, str(path), f"a face refers to normal {int(unique[:, 2].max()) + 1}, "
                                 f"but the file has {len(VN)}")
            normals = VN[unique[:, 2]]
        else:
            notes.append(("normals", f"{path.name}: {int((~has_n).sum())} of {len(unique)} vertices have no normal "
                          "in the file; averaged normals (angle-weighted) are used instead"))
    # usemtl groups: slots in the order faces first use them (None: faces before any usemtl)
    slots, face_slot = [None], np.zeros(len(counts), dtype=np.int64)
    if events:
        names = [None] + [name for _, name in events]
        event = np.searchsorted(np.array([i for i, _ in events]), f_lines)  # 0: before the first usemtl
        slot_of: dict = {}
        name_id = np.array([slot_of.setdefault(nm, len(slot_of)) for nm in names])[event]
        first_use = np.unique(name_id, return_index=True)[1]
        order = name_id[np.sort(first_use)]
        rank = np.empty(len(slot_of), dtype=np.int64)
        rank[order] = np.arange(len(order))
        by_id = list(slot_of)
        slots = [by_id[k] for k in order]
        face_slot = rank[name_id]
    faces, polygon = triangulate(corner_vertex, np.array(counts))
    counts = np.array(counts)
    if (counts < 3).any():
        short = int((counts < 3).sum())
        notes.append(("mesh", f"{path.name}: {short} face{'s' if short != 1 else ''} with fewer than 3 corners "
                              f"{'were' if short != 1 else 'was'} skipped"))
    materials, face_material = (), None
    if libs:
        found, mtl_notes, lost = {}, [], False
        for lib in libs:
            candidates = [lib] + (lib.split() if " " in lib else [])
            hit = next((path.parent / c for c in candidates if (path.parent / c).is_file()), None)
            if hit is None:
                mtl_notes.append(f"{path.name} names the material library {lib!r}, which is not there")
                lost = True
                continue
            mats, more = read_mtl(hit, where)
            found.update(mats)
            mtl_notes += more
        named = [s for s in slots if s is not None]
        if named and found:
            undefined = [s for s in named if s not in found]
            if undefined and not lost:
                mtl_notes.append(f"{path.name} uses materials its library does not define ("
                                 + ", ".join(repr(m) for m in undefined) + "); their faces use the default material")
            # faces before any usemtl, or with an undefined name: the default material
            materials = tuple(found.get(s) or Material(where=f"{where} (default)") for s in slots)
            face_material = np.array(face_slot, dtype=np.int64)[polygon]
        notes += [("material", n) for n in mtl_notes]
    return Mesh(V[unique[:, 0]], faces, normals, None, path.stem,
                None if (counts == 3).all() else polygon, materials, face_material, tuple(notes), bool(libs))

