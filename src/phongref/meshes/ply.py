"""Stanford PLY: :func:`read_ply` reads ASCII and binary (either byte order) files, their
``vertex`` positions and normals, ``face`` polygons and ``tristrips`` strips.

At numpy speed: a binary element is one ``np.frombuffer`` with a structured dtype where its
lists have one length (the common fixed-count triangle or quad lists, and each run of equal
lengths in a mixed file); lists of mixed lengths are walked item by item over their counts
only, then gathered in one vectorized step. An ASCII body is converted to numbers at once
and read the same way, in tokens. A truncated file, a negative list length or a token that
is not a number raises one :class:`~phongref.SceneError` naming the element or the line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from .mesh import Mesh
from .polygons import triangulate
from .text import indices, numbers

__all__ = ["read_ply"]


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def _strips(counts: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """Triangles of triangle strips (index −1 restarts a strip); odd triangles are flipped to keep
    the strip's winding, and degenerate ones (a repeated index, used to join strips) dropped.
    ``counts`` and ``flat``: the strips' lengths and their indices one strip after another."""
    out = []
    for strip in np.split(np.asarray(flat, dtype=np.int64), np.cumsum(counts)[:-1]) if len(counts) else []:
        for run in np.split(strip, np.nonzero(strip < 0)[0]):
            run = run[run >= 0]
            if len(run) < 3:
                continue
            a, b, c = run[:-2], run[1:-1], run[2:]
            odd = np.arange(len(a)) % 2 == 1
            t = np.stack([np.where(odd, b, a), np.where(odd, a, b), c], axis=1)
            out.append(t[(t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])])
    return np.concatenate(out) if out else np.zeros((0, 3), dtype=np.int64)


def _ply_header(data: bytes, where: str, path: Path):
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise SceneError(where, str(path), "cannot be read as a mesh (no PLY header)")
    body = data.index(b"\n", end) + 1
    fmt, elements = None, []
    for lineno, line in enumerate(data[:end].decode("ascii", errors="replace").splitlines()[1:], 2):
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            if len(parts) < 3 or not parts[2].isdigit():
                raise SceneError(where, str(path), f"header line {lineno}: {line.strip()!r} is not "
                                 "'element <name> <count>'")
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property" and elements:
            is_list = parts[1:2] == ["list"]
            types = parts[2:4] if is_list else parts[1:2]
            if len(parts) < (5 if is_list else 3) or any(t not in _PLY_TYPES for t in types):
                raise SceneError(where, str(path), f"header line {lineno}: {line.strip()!r} is not a property "
                                 f"of the known types ({', '.join(_PLY_TYPES)})")
            if is_list:
                elements[-1][2].append((parts[4], _PLY_TYPES[parts[2]], _PLY_TYPES[parts[3]]))
            else:
                elements[-1][2].append((parts[2], _PLY_TYPES[parts[1]], None))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise SceneError(where, str(path), f"unsupported PLY format {fmt!r}")
    return fmt, elements, body


#: Items a run of equal-length lists is first viewed with (doubled while the lists stay equal).
_RUN = 4096
#: A run shorter than this sends the next :data:`_WALK` items through the item-by-item walk
#: (lists of mixed lengths: a Python loop over their counts only, then one vectorized gather).
_SHORT = 16
_WALK = 1 << 15


class _Binary:
    """Items of a binary PLY body: positions and sizes in bytes."""

    def __init__(self, data: bytes, order: str):
        self.data, self.order = data, order
        self.buf = np.frombuffer(data, dtype=np.uint8)
        self.end = len(data)

    @staticmethod
    def size(t: str) -> int:
        return np.dtype(t).itemsize

    def count_at(self, pos: int, t: str):
        if pos + self.size(t) > self.end:
            return None
        return int(np.frombuffer(self.data, dtype=self.order + t, count=1, offset=pos)[0])

    def at(self, offsets: np.ndarray, t: str) -> np.ndarray:
        """Values of type ``t`` at byte ``offsets`` (any alignment)."""
        n = self.size(t)
        idx = np.asarray(offsets, dtype=np.int64)[:, None] + np.arange(n)
        return self.buf[idx].copy().view(self.order + t).reshape(-1)

    def uniform(self, pos: int, n: int, props, k: int | None) -> dict:
        """``n`` items from ``pos`` whose list (if any) all have ``k`` entries, as columns."""
        fields = []
        for name, t, lt in props:
            if lt is None:
                fields.append((name, self.order + t))
            else:
                fields.append((name + "#n", self.order + t))
                if k:
                    fields.append((name, self.order + lt, (k,)))
        arr = np.frombuffer(self.data, dtype=np.dtype(fields), count=n, offset=pos)
        out = {}
        for name, t, lt in props:
            if lt is None:
                out[name] = arr[name]
            else:
                flat = arr[name].reshape(-1) if k else np.zeros(0, dtype=self.order + lt)
                out[name] = (arr[name + "#n"].astype(np.int64), flat)
        return out

    def walk(self, pos: int, n: int, pre: int, t: str, step: int, base: int):
        """Start and list length of the next ``n`` items, one by one (lists of mixed lengths)."""
        data, end, c = self.data, self.end, self.size(t)
        signed = t.startswith("i")
        byteorder = "little" if self.order == "<" else "big"
        starts, counts = [], []
        o = pos
        for _ in range(n):
            if o + pre + c > end:
                break
            k = data[o + pre] if t == "u1" else int.from_bytes(data[o + pre:o + pre + c], byteorder, signed=signed)
            if k < 0:
                break
            starts.append(o)
            counts.append(k)
            o += base + k * step
        if o > end and starts:  # the last item runs past the end
            starts.pop()
            counts.pop()
        return np.array(starts, dtype=np.int64), np.array(counts, dtype=np.int64)


class _Ascii:
    """Items of an ASCII PLY body: every token a float64, positions and sizes in tokens."""

    def __init__(self, tokens: np.ndarray):
        self.tokens = tokens
        self.end = len(tokens)

    @staticmethod
    def size(t: str) -> int:
        return 1

    def count_at(self, pos: int, t: str):
        if pos >= self.end:
            return None
        k = self.tokens[pos]
        return int(k) if np.isfinite(k) and k == np.floor(k) else -1  # −1: not a length (nan, inf, 2.5)

    def at(self, offsets: np.ndarray, t: str) -> np.ndarray:
        return self.tokens[offsets]

    def uniform(self, pos: int, n: int, props, k: int | None) -> dict:
        width = len(props) + (k or 0)
        arr = self.tokens[pos:pos + n * width].reshape(n, width)
        out, j = {}, 0
        for name, t, lt in props:
            if lt is None:
                out[name] = arr[:, j]
                j += 1
            else:
                # the lengths as k where they are k, else −1 (the caller ends the run there): a
                # NaN or huge token never reaches an integer cast
                lengths = np.where(arr[:, j] == k, k, -1).astype(np.int64)
                out[name] = (lengths, arr[:, j + 1:j + 1 + k].reshape(-1))
                j += 1 + k
        return out

    def walk(self, pos: int, n: int, pre: int, t: str, step: int, base: int):
        tokens, end = self.tokens, self.end
        starts, counts = [], []
        o = pos
        for _ in range(n):
            if o + pre >= end:
                break
            k = tokens[o + pre]
            if not np.isfinite(k) or k < 0 or k != np.floor(k):
                break
            k = int(k)
            starts.append(o)
            counts.append(k)
            o += base + k * step
        if o > end and starts:
            starts.pop()
            counts.pop()
        return np.array(starts, dtype=np.int64), np.array(counts, dtype=np.int64)


def _gather(src, starts: np.ndarray, counts: np.ndarray, props, li: int) -> dict:
    """Columns of the items at ``starts`` (their one list, property ``li``, of ``counts`` entries)."""
    out, off = {}, np.zeros(len(starts), dtype=np.int64)
    for j, (name, t, lt) in enumerate(props):
        if lt is None:
            out[name] = src.at(starts + off, t)
            off = off + src.size(t)
        else:
            c, s = src.size(t), src.size(lt)
            first = np.cumsum(counts) - counts
            within = np.arange(int(counts.sum()), dtype=np.int64) - np.repeat(first, counts)
            out[name] = (counts, src.at(np.repeat(starts + off + c, counts) + within * s, lt))
            off = off + c + counts * s
    return out


def _concat(pieces: list, props) -> dict:
    out = {}
    for name, t, lt in props:
        if lt is None:
            out[name] = np.concatenate([p[name] for p in pieces]) if pieces else np.zeros(0)
        else:
            out[name] = (np.concatenate([p[name][0] for p in pieces]) if pieces else np.zeros(0, np.int64),
                         np.concatenate([p[name][1] for p in pieces]) if pieces else np.zeros(0, np.int64))
    return out


def _element(src, pos: int, element, where: str, path: Path):
    """One element's ``count`` items from ``pos``: ({scalar: [count] array, list: (counts,
    entries)}, the position after it). Lists of one length are viewed in runs (a structured
    dtype over the bytes, a reshape of the tokens); lists of mixed lengths are walked."""
    name, count, props = element

    def short(done):
        raise SceneError(where, str(path), f"the file ends inside element {name!r}: the header promises "
                         f"{count} items, {done} are complete")

    lists = [j for j, p in enumerate(props) if p[2] is not None]
    sizes = [src.size(t) for _, t, _ in props]
    if not lists:
        width = sum(sizes)
        if pos + width * count > src.end:
            short((src.end - pos) // max(width, 1))
        return src.uniform(pos, count, props, None), pos + width * count
    if len(lists) > 1:  # several lists per item (rare): item by item
        pieces = []
        for done in range(count):
            item = {}
            for pname, t, lt in props:
                if lt is None:
                    if pos + src.size(t) > src.end:
                        short(done)
                    item[pname] = src.at(np.array([pos]), t)
                    pos += src.size(t)
                else:
                    k = src.count_at(pos, t)
                    if k is None or k < 0 or pos + src.size(t) + k * src.size(lt) > src.end:
                        short(done)
                    at = pos + src.size(t) + np.arange(k, dtype=np.int64) * src.size(lt)
                    item[pname] = (np.array([k], dtype=np.int64), src.at(at, lt))
                    pos += src.size(t) + k * src.size(lt)
            pieces.append(item)
        return _concat(pieces, props), pos
    li = lists[0]
    ct, lt = props[li][1], props[li][2]
    pre = sum(sizes[:li])
    base = sum(sizes)  # the scalars and the count
    step = src.size(lt)
    pieces, done, window = [], 0, _RUN
    while done < count:
        k = src.count_at(pos + pre, ct)
        if k is None:
            short(done)
        if k < 0:
            raise SceneError(where, str(path), f"element {name!r} item {done}: list {props[li][0]!r} has "
                             "a negative or fractional length")
        width = base + k * step
        n = min(count - done, window, (src.end - pos) // width)
        if n <= 0:
            short(done)
        cols = src.uniform(pos, n, props, k)
        lengths = cols[props[li][0]][0]
        m = n if (lengths == k).all() else int(np.argmax(lengths != k))
        if m < n:
            cols = {key: (v[0][:m], v[1][:m * k]) if isinstance(v, tuple) else v[:m] for key, v in cols.items()}
        pieces.append(cols)
        done += m
        pos += m * width
        window = window * 2 if m == n else _RUN
        if m < _SHORT and done < count:  # lists of mixed lengths: walk the next items one by one
            starts, lengths = src.walk(pos, min(_WALK, count - done), pre, ct, step, base)
            if len(starts) == 0:
                continue  # the loop above names the problem
            pieces.append(_gather(src, starts, lengths, props, li))
            done += len(starts)
            pos = int(starts[-1] + base + lengths[-1] * step)
    return _concat(pieces, props), pos


def _ascii_tokens(body: bytes, where: str, path: Path, first_line: int) -> np.ndarray:
    tokens = numbers(body, None)
    if tokens is not None:
        return tokens
    for k, line in enumerate(body.split(b"\n")):  # name the line of the first token that is not a number
        for token in line.split():
            try:
                float(token)
            except ValueError:
                raise SceneError(where, str(path), f"line {first_line + k}: {token.decode('ascii', 'replace')!r} "
                                 "is not a number") from None
    raise SceneError(where, str(path), "the body holds something that is not a number")


def read_ply(path: Path, where: str) -> Mesh:
    """The PLY at ``path`` as a :class:`~phongref.meshes.Mesh` (see the module's contract)."""
    data = path.read_bytes()
    fmt, elements, offset = _ply_header(data, where, path)
    if fmt == "ascii":
        src = _Ascii(_ascii_tokens(data[offset:], where, path, data[:offset].count(b"\n") + 1))
        pos = 0
    else:
        src = _Binary(data, "<" if fmt.endswith("little_endian") else ">")
        pos = offset
    read = {}
    for element in elements:
        read[element[0]], pos = _element(src, pos, element, where, path)
    vertex = read.get("vertex", {})
    if not all(k in vertex and not isinstance(vertex[k], tuple) for k in "xyz"):
        raise SceneError(where, str(path), "the file holds no vertex positions (x, y, z)")
    V = np.stack([np.asarray(vertex[k], dtype=np.float64) for k in "xyz"], axis=1)
    normals = None
    if all(k in vertex and not isinstance(vertex[k], tuple) for k in ("nx", "ny", "nz")):
        normals = np.stack([np.asarray(vertex[k], dtype=np.float64) for k in ("nx", "ny", "nz")], axis=1)
    face = read.get("face", {})
    lists = face.get("vertex_indices", face.get("vertex_index"))
    counts, corners = lists if isinstance(lists, tuple) else (np.zeros(0, np.int64), np.zeros(0, np.int64))
    strips = read.get("tristrips", {}).get("vertex_indices")
    corners = indices(corners, where, path, "element 'face'")
    if isinstance(strips, tuple):
        strips = (strips[0], indices(strips[1], where, path, "element 'tristrips'"))
    faces, polygon = triangulate(corners, counts)
    strips = _strips(*strips) if isinstance(strips, tuple) else np.zeros((0, 3), dtype=np.int64)
    if len(strips):
        n_poly = len(counts)
        polygon = np.concatenate([polygon, n_poly + np.arange(len(strips))])
        faces = np.concatenate([faces, strips])
        counts = np.concatenate([counts, np.full(len(strips), 3)])
    if len(faces) == 0:
        raise SceneError(where, str(path), "the file holds no faces (neither `face` nor `tristrips`)")
    return Mesh(V, faces, normals, None, path.stem, None if (counts == 3).all() else polygon)
