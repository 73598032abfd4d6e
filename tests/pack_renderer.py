"""A small renderer that is not phongref: numpy only, reading a pack folder's ``scene.json`` and OBJ files.

It stands for a user's renderer in the tests of the reference pack (``tests/test_pack.py``) and
in the documented CI example (``docs/checking-your-renderer.md``): it knows nothing of phongref
but what the pack says (``scene.json``'s matrices, viewport, conventions, model and options; the
OBJ's world-space positions, per-vertex normals, ``usemtl material-<k>`` slots and polygon faces).
It rasterizes with its own rules — a bounding box of samples per triangle, inclusive edges, the
smallest NDC depth wins (ties: the first triangle), clipping at the near plane — and evaluates the
model in float64.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def read_obj(path: Path):
    """Positions [n, 3], normals [n', 3], and per triangle: corners, normal indices, material slot, polygon."""
    lines = Path(path).read_text().splitlines()
    V = np.array(" ".join(ln[2:] for ln in lines if ln.startswith("v ")).split(), dtype=np.float64).reshape(-1, 3)
    N = np.array(" ".join(ln[3:] for ln in lines if ln.startswith("vn ")).split(), dtype=np.float64).reshape(-1, 3)
    faces, face_slot, slot = [], [], 0
    for ln in lines:
        if ln.startswith("f "):
            faces.append(ln[2:].strip())
            face_slot.append(slot)
        elif ln.startswith("usemtl "):
            slot = int(ln.split()[1].rsplit("-", 1)[1])
    counts = np.array([f.count(" ") + 1 for f in faces])  # the pack writes "f a//a b//b c//c ..."
    corners = np.array(" ".join(faces).replace("//", " ").split(), dtype=np.int64).reshape(-1, 2) - 1
    polys = np.repeat(np.arange(len(counts)), counts - 2)  # a fan from each face's first corner
    start = np.repeat(np.cumsum(counts) - counts, counts - 2)
    j = np.arange(len(polys)) - np.repeat(np.cumsum(counts - 2) - (counts - 2), counts - 2) + 1
    fan = np.stack([start, start + j, start + j + 1], axis=1)
    return V, N, corners[fan, 0], corners[fan, 1], np.array(face_slot, dtype=np.int64)[polys], polys


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def shade(info: dict, p, n, mat):
    """The model of scene.json at positions ``p`` with unit normals ``n`` [m, 3], materials ``mat`` [m]."""
    r = info["render"]
    cam = info["camera"]
    M = info["materials"]
    Ra, Rd, Rs = (np.array([m[k] for m in M])[mat] for k in ("ambient", "diffuse", "specular"))
    alpha = np.array([m["shininess"] for m in M], dtype=np.float64)[mat]
    eye, target = np.array(cam["eye"]), np.array(cam["target"])
    local = r["viewer"] == "local" or (r["viewer"] == "auto" and cam["projection"] == "perspective")
    v = _unit(eye - p) if local else np.broadcast_to(_unit(eye - target), p.shape)
    out = np.zeros_like(p)
    energy = {"none": 1.0, "energy": (alpha + (2.0 if r["specular"] == "phong" else 8.0))
              / ((2.0 if r["specular"] == "phong" else 8.0) * np.pi), "brdf": (alpha + 2.0) / 8.0}[
        r.get("specular_normalization", "none")]
    for L in info["lights"]:
        att = 1.0
        if L["kind"] == "point":
            d = np.array(L["position"]) - p
            l = _unit(d)
            k = L.get("attenuation") or ((0.0, 0.0, 1.0) if L.get("falloff") == "inverse_square" else None)
            if k is not None:
                dist = np.sqrt(_dot(d, d))
                att = (1.0 / (k[0] + k[1] * dist + k[2] * dist * dist))[:, None]
        else:
            l = np.broadcast_to(-_unit(np.array(L["direction"])), p.shape)
        out += Ra * np.array(L["ambient"]) * (att if L.get("attenuate_ambient") else 1.0)
        ndl = _dot(n, l)
        h = _unit(l + v)
        s = _dot(v, 2 * ndl[:, None] * n - l) if r["specular"] == "phong" else _dot(n, h)
        spec = np.where(alpha == 0, 1.0, np.maximum(s, 0.0) ** np.where(alpha == 0, 1.0, alpha))
        if r["highlight_guard"]:
            spec = np.where(ndl > 0, spec, 0.0)
        if r.get("specular_nl"):
            spec = spec * np.maximum(ndl, 0.0)
        Rs_eff = Rs
        if r.get("fresnel") == "schlick":  # Rs -> F = Rs + (1 - Rs)(1 - v.h)^5
            w = ((1.0 - np.clip(_dot(v, h), 0.0, 1.0)) ** 5)[:, None]
            Rs_eff = Rs * (1 - w) + w
        lit = Rd * np.array(L["diffuse"]) * np.maximum(ndl, 0.0)[:, None] \
            + Rs_eff * np.array(L["specular"]) * (energy * spec)[:, None]
        out += lit * att
    return out


def _clip_near(clip, tri):
    """Triangles (corner indices into ``clip``) cut at the near plane z = −w: pieces as
    barycentric weights of their triangle's corners ([m, 3, 3]) and the triangle of each piece."""
    inside = clip[tri][..., 2] + clip[tri][..., 3] >= 0  # [t, 3]
    keep = inside.all(1)
    pieces = [np.broadcast_to(np.eye(3), (int(keep.sum()), 3, 3))]
    owner = [np.nonzero(keep)[0]]
    eye = np.eye(3)
    for t in np.nonzero(inside.any(1) & ~keep)[0]:
        d = clip[tri[t]][:, 2] + clip[tri[t]][:, 3]
        poly = []
        for i in range(3):  # Sutherland–Hodgman on one plane, in barycentric weights
            j = (i + 1) % 3
            if d[i] >= 0:
                poly.append(eye[i])
            if (d[i] >= 0) != (d[j] >= 0):
                s = d[i] / (d[i] - d[j])
                poly.append(eye[i] + s * (eye[j] - eye[i]))
        for k in range(1, len(poly) - 1):
            pieces.append(np.array([[poly[0], poly[k], poly[k + 1]]]))
            owner.append(np.array([t]))
    return np.concatenate(pieces), np.concatenate(owner)


def render(folder, *, clip: bool = True) -> np.ndarray:
    """The folder's image: linear float [H, W, 3], row 0 at the top. ``clip=False`` is a renderer
    that never clips: triangles drawn whole, no depth range (the mistake the near-clip case catches)."""
    folder = Path(folder)
    info = json.loads((folder / "scene.json").read_text())
    r, vp = info["render"], info["viewport"]
    k = r["ssaa"]
    W, H = vp["width"] * k, vp["height"] * k
    PV = np.array(info["projection"]) @ np.array(info["view"])
    Vs, Ns, T, TN, S, P, offset, toff = [], [], [], [], [], [], 0, 0
    for o in info["objects"]:
        V, N, tri, tn, slot, poly = read_obj(folder / o["mesh"])
        Vs.append(V), Ns.append(N), T.append(tri + offset), TN.append(tn + sum(len(n) for n in Ns[:-1]))
        S.append(slot), P.append(poly + toff)
        offset += len(V)
        toff += poly.max() + 1 if len(poly) else 0
    V, N, tri, tn, slot, poly = (np.concatenate(a) for a in (Vs, Ns, T, TN, S, P))
    # ---- per triangle: face normal, and the flat point and normal (polygon: area centroid, Newell) ----
    p0, p1, p2 = V[tri[:, 0]], V[tri[:, 1]], V[tri[:, 2]]
    cross = np.cross(p1 - p0, p2 - p0)
    face_n = _unit(cross)
    flat_p = {"centroid": (p0 + p1 + p2) / 3, "first": p0, "last": p2, "fragment": None}[r["flat_at"]]
    by_polygon = [o.get("flat_per") == "polygon" for o in info["objects"]]
    if any(by_polygon):
        area = np.zeros((poly.max() + 1, 3))
        np.add.at(area, poly, cross / 2)
        pn = _unit(area)
        a = _dot(cross / 2, pn[poly])
        tot, acc = np.zeros(len(pn)), np.zeros((len(pn), 3))
        np.add.at(tot, poly, a)
        np.add.at(acc, poly, a[:, None] * (p0 + p1 + p2) / 3)
        pc = acc / np.where(tot == 0, 1, tot)[:, None]
        face_n = pn[poly]  # (objects without polygons: one triangle per polygon, the same values)
        if r["flat_at"] == "centroid":
            flat_p = pc[poly]
    # ---- vertex stage ----
    clip_xyzw = np.c_[V, np.ones(len(V))] @ PV.T
    if clip:
        bary, owner = _clip_near(clip_xyzw, tri)  # pieces [m, 3 corners, 3 weights]
    else:
        front = (clip_xyzw[tri][..., 3] > 0).all(1)
        owner = np.nonzero(front)[0]
        bary = np.broadcast_to(np.eye(3), (len(owner), 3, 3))
    cc = np.einsum("mcw,mwk->mck", bary, clip_xyzw[tri[owner]])
    w = cc[..., 3]
    x = (cc[..., 0] / w + 1) / 2 * W
    y = (1 - cc[..., 1] / w) / 2 * H
    z = cc[..., 2] / w
    area2 = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    back = area2 > 0  # counter-clockwise seen from the front is clockwise with y pointing down
    live = (area2 != 0) & ~(back & (r["cull"] == "back")) & ~(~back & (r["cull"] == "front"))
    off = r["pixel_offset"]
    x0 = np.clip(np.ceil(x.min(1) - off), 0, W).astype(np.int64)
    x1 = np.clip(np.floor(x.max(1) - off), -1, W - 1).astype(np.int64)
    y0 = np.clip(np.ceil(y.min(1) - off), 0, H).astype(np.int64)
    y1 = np.clip(np.floor(y.max(1) - off), -1, H - 1).astype(np.int64)
    bw, bh = np.maximum(x1 - x0 + 1, 0) * live, np.maximum(y1 - y0 + 1, 0) * live
    count = bw * bh
    # ---- fragments: every sample of every bounding box, inclusive edge functions ----
    f = np.repeat(np.arange(len(count)), count)
    local_i = np.arange(len(f)) - np.repeat(np.cumsum(count) - count, count)
    sx = x0[f] + local_i % bw[f] + off
    sy = y0[f] + local_i // bw[f] + off
    X, Y = x[f], y[f]
    e = np.stack([(X[:, (i + 1) % 3] - sx) * (Y[:, (i + 2) % 3] - sy) - (X[:, (i + 2) % 3] - sx) * (Y[:, (i + 1) % 3] - sy)
                  for i in range(3)], axis=1) / area2[f][:, None]
    zf = np.sum(e * z[f], axis=1)
    ok = (e >= 0).all(1) & (((zf >= -1) & (zf <= 1)) | (not clip))
    f, e, zf = f[ok], e[ok], zf[ok]
    pix = ((sy[ok] - off).astype(np.int64) * W + (sx[ok] - off).astype(np.int64))
    order = np.lexsort((f, zf, pix))
    pix, first = np.unique(pix[order], return_index=True)
    f, e = f[order][first], e[order][first]
    # ---- interpolation: screen barycentrics → the piece's corners → the triangle's corners ----
    if r["interpolation"] == "perspective":
        e = e / w[f]
        e = e / e.sum(1, keepdims=True)
    b = np.einsum("mc,mcw->mw", e, bary[f])
    t = owner[f]
    mat = slot[t]
    flip = np.where(back[f] & r["two_sided"] & (r["cull"] == "none"), -1.0, 1.0)[:, None]
    corners = tri[t]
    if r["shading"] == "flat":
        pos = flat_p[t] if flat_p is not None else np.einsum("mw,mwk->mk", b, V[corners])
        own = r.get("flat_normal") == "vertex" and r["flat_at"] in ("first", "last")  # the provoking vertex's
        normal = N[tn[t, 0 if r["flat_at"] == "first" else 2]] if own else face_n[t]
        colour = shade(info, pos, flip * normal, mat)
    elif r["shading"] == "gouraud":
        cols = [shade(info, V[corners[:, c]], flip * N[tn[t, c]], mat) for c in range(3)]
        if r.get("gouraud_clamp") == "vertex":  # each vertex colour clamped before it is interpolated
            cols = [np.clip(c, 0.0, 1.0) for c in cols]
        colour = sum(b[:, c:c + 1] * cols[c] for c in range(3))
    else:
        pos = np.einsum("mw,mwk->mk", b, V[corners])
        n = np.einsum("mw,mwk->mk", b, N[tn[t]])
        colour = shade(info, pos, flip * (_unit(n) if r["renormalize"] else n), mat)
    bg = np.array(r["background"], dtype=np.float64)
    img = np.empty((H * W, 3))
    img[:] = np.clip(bg, 0, 1) if r["clamp"] else bg
    img[pix] = np.clip(colour, 0, 1) if r["clamp"] else colour
    img = img.reshape(H // k, k, W // k, k, 3).mean(axis=(1, 3))
    return img.astype(np.float32)
