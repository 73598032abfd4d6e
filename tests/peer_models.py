"""Small numpy models of the peers' own equations (issue 28), and a numpy rasterizer to draw them.

Each model is written from the peer's source or specification, not from phongref's model, and
reads the phongref scene through the mapping stated in docs/references.md ("Peers"): a wrong
mapping in a peer's module makes its image disagree with its model.

* :func:`gl_fixed_image` — the OpenGL 2.1 specification §2.14.1 as Mesa's fixed-function vertex
  program (src/mesa/main/ffvertex_prog.c, ``build_lighting`` / ``emit_lit``) computes it: per
  vertex, in eye space, c = e + a_cs·a_m + Σ att·(a_cl·a_m + (n⊙VP)·d_cl·d_m
  + f·(n⊙ĥ)^s·s_cl·s_m), f = [n·VP > 0], ĥ = normalize(VP + (0, 0, 1)) or, with a local
  viewer, normalize(VP − V̂); the colour clamped to [0, 1] per vertex, then interpolated
  (GL_SMOOTH, perspective-correct) or the provoking vertex's (GL_FLAT); a two-sided back face
  takes the colours computed with −n; 8-bit output rounded to nearest.
* :func:`vtk_image` — VTK 9.7's OpenGL2 fragment shader (the light and normal replacements of
  ``vtkOpenGLPolyDataMapper``, read from the strings of the wheel's libvtkRenderingOpenGL2):
  per fragment in view coordinates, n = normalize(interpolated normal), −n where
  ``gl_FrontFacing`` is false; flat: n = normalize(cross(dFdx(p), dFdy(p))) turned towards the
  eye; per light df = max(0, att·n·L), sf = sign(df)·att·max(1e-5, reflect(−L, n)·normalize(−p))^α,
  att = 1/(kc + kl·d + kq·d²) (positional lights only); colour = Ka·ambient colour
  + Σdf·C·Kd·diffuse colour + Σsf·C·Ks·specular colour, C the light's colour × intensity.
* :func:`three_image` — three.js 0.187's MeshPhongMaterial chunks (``normal_fragment_begin``,
  ``lights_phong_pars_fragment``: RE_Direct_BlinnPhong, ``bsdfs``: BRDF_BlinnPhong, ``common``:
  BRDF_Lambert, F_Schlick; ``lights_pars_begin``: getDistanceAttenuation): per fragment,
  n = normalize(vNormal) (·faceDirection with DoubleSide), flat: normalize(cross(dFdx(vViewPosition),
  dFdy(vViewPosition))); v = (0, 0, 1) for an orthographic camera, else normalize(vViewPosition);
  per light E = saturate(n·l)·C, C = colour·intensity·1/max(d^decay, 0.01); diffuse E·Rd/π;
  specular E·F·¼·(α/2 + 1)/π·saturate(n·h)^α, F = F0(1 − f) + f, f = exp2((−5.55473·v·h − 6.98316)·v·h);
  ambient ΣC_ambient·Rd/π; linear floats, not clamped.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from phongref.camera import projection_matrix, view_direction, view_matrix
from phongref.geometry import assemble, requirements
from phongref.normals import face_normals


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


# ---- a numpy rasterizer: pixel centres, nearest depth, no tie rule (edges are left out) ----

def rasterize(vertices, faces, camera, cull="back", snap_bits=0):
    """Per pixel (row 0 at the top) of ``camera``'s image: ``tri`` (−1: none), ``bary`` [H, W, 3]
    perspective-correct weights, ``back`` (clockwise in the window), ``edge`` (pixels from the
    centre to the nearest edge of its triangle); ``vertices`` in world space; ``snap_bits``: window
    x, y rounded to the grid of 2^-bits pixel first (as a GPU's fixed-point set-up does)."""
    W, H = camera.width, camera.height
    clip = np.c_[vertices, np.ones(len(vertices))] @ (projection_matrix(camera) @ view_matrix(camera)).T
    w = clip[:, 3]
    ndc = clip[:, :3] / w[:, None]
    xw, yw, zw = (ndc[:, 0] + 1) * W / 2, (ndc[:, 1] + 1) * H / 2, ndc[:, 2]
    if snap_bits:
        xw, yw = np.rint(xw * 2 ** snap_bits) / 2 ** snap_bits, np.rint(yw * 2 ** snap_bits) / 2 ** snap_bits
    tri = np.full((H, W), -1, dtype=np.int64)
    depth = np.full((H, W), np.inf)
    bary = np.zeros((H, W, 3))
    back = np.zeros((H, W), dtype=bool)
    edge = np.zeros((H, W))
    cx = np.arange(W) + 0.5
    cy = H - (np.arange(H) + 0.5)  # window y of each row's centre
    for t, (a, b, c) in enumerate(faces):
        if min(w[a], w[b], w[c]) <= 0:
            continue
        X, Y = xw[[a, b, c]], yw[[a, b, c]]
        area = (X[1] - X[0]) * (Y[2] - Y[0]) - (X[2] - X[0]) * (Y[1] - Y[0])
        if area == 0 or (cull == "back" and area < 0):
            continue
        c0, c1 = max(int(np.floor(X.min())), 0), min(int(np.ceil(X.max())), W)
        r0, r1 = max(int(np.floor(H - Y.max())), 0), min(int(np.ceil(H - Y.min())), H)
        if c0 >= c1 or r0 >= r1:
            continue
        px, py = np.meshgrid(cx[c0:c1], cy[r0:r1])
        e = []
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            e.append(((X[k] - X[j]) * (py - Y[j]) - (Y[k] - Y[j]) * (px - X[j])) / area)  # weight of vertex i
        s = np.stack(e, axis=-1)
        inside = (s >= 0).all(axis=-1)
        z = s @ zw[[a, b, c]]
        win = inside & (z < depth[r0:r1, c0:c1])
        if not win.any():
            continue
        persp = s / w[[a, b, c]]
        persp /= persp.sum(axis=-1, keepdims=True)
        lengths = np.array([np.hypot(X[(i + 2) % 3] - X[(i + 1) % 3], Y[(i + 2) % 3] - Y[(i + 1) % 3])
                            for i in range(3)])
        dist = (s * abs(area) / lengths).min(axis=-1)
        sub = (slice(r0, r1), slice(c0, c1))
        depth[sub] = np.where(win, z, depth[sub])
        tri[sub] = np.where(win, t, tri[sub])
        bary[sub] = np.where(win[..., None], persp, bary[sub])
        back[sub] = np.where(win, area < 0, back[sub])
        edge[sub] = np.where(win, dist, edge[sub])
    return {"tri": tri, "bary": bary, "back": back, "edge": edge}


# ---- OpenGL's fixed function -------------------------------------------------------------

def gl_vertex_colours(P, N, scene, material_of, viewer_local, attenuation, ambient_attenuated=True):
    """Unclamped fixed-function colours at world points ``P`` with unit normals ``N`` ([k, 3])."""
    cam = scene.camera
    out = np.zeros_like(P)
    v_hat = unit(P - np.asarray(cam.eye))  # eye → vertex (Mesa's eye_hat)
    for L, att_k in zip(scene.lights, attenuation):
        if L.kind == "point":
            VP = np.asarray(L.position) - P
            d = np.linalg.norm(VP, axis=-1, keepdims=True)
            VP = VP / d
            att = 1.0 if att_k is None else 1.0 / (att_k[0] + att_k[1] * d + att_k[2] * d * d)
        else:
            VP = np.broadcast_to(unit(-np.asarray(L.direction)), P.shape)
            att = 1.0
        if viewer_local:
            h = unit(VP - v_hat)
        else:
            h = unit(VP - view_direction(cam))  # (0, 0, 1) in eye space
        ndl = np.sum(N * VP, axis=-1, keepdims=True)
        ndh = np.sum(N * h, axis=-1, keepdims=True)
        Ra, Rd, Rs, s = material_of
        spec = np.where(ndl > 0, np.maximum(ndh, 0.0) ** s, 0.0)
        amb = np.multiply(Ra, L.ambient) * (att if ambient_attenuated else 1.0)
        out += amb + att * (np.maximum(ndl, 0) * np.multiply(Rd, L.diffuse) + spec * np.multiply(Rs, L.specular))
    return out


def gl_fixed_image(scene, *, global_ambient=0.0, clamp_vertex=True, ambient_attenuated=True, flat_normal="face",
                   flat_at=None, two_sided=None, local_viewer=None):
    """The fixed function's 8-bit codes of ``scene`` (as the peer sets it up) and the raster.

    The keywords change the model on purpose (the test's negative controls): GL's default global
    ambient 0.2, colours clamped per pixel instead of per vertex, the ambient left unattenuated,
    another provoking vertex, one- instead of two-sided lighting, another viewer."""
    r = scene.render
    flat = r.shading == "flat"
    flat_at = flat_at or r.flat_at
    two_sided = r.two_sided if two_sided is None else two_sided
    local_viewer = scene.local_viewer if local_viewer is None else local_viewer
    geo = assemble(scene, replace(requirements(scene), vertex_normals=not (flat and flat_normal == "face")))
    V, F = geo.vertices, geo.faces
    ras = rasterize(V, F, scene.camera, r.cull)
    att = [L.attenuation_factors for L in scene.lights]
    tri = ras["tri"]
    H, W = tri.shape
    image = np.tile(np.clip(r.background, 0, 1), (H, W, 1)).astype(np.float64)
    cov = tri >= 0
    t = tri[cov]
    sign = np.where(ras["back"][cov] & two_sided, -1.0, 1.0)[:, None]  # a back face lit with -n
    if flat:
        vid = F[t, 2 if flat_at == "last" else 0]  # the provoking vertex
        n = face_normals(V, F)[t] if flat_normal == "face" else geo.normals[vid]
        points, weights = [(V[vid], n)], np.ones((len(t), 1))
    else:
        points, weights = [(V[F[t, i]], geo.normals[F[t, i]]) for i in range(3)], ras["bary"][cov]
    slots = geo.face_material[t]
    colour = np.zeros((len(t), 3))
    for i, (P, N) in enumerate(points):
        c = np.zeros((len(t), 3))
        for slot in np.unique(slots):
            sel = slots == slot
            m = geo.materials[slot]
            c[sel] = gl_vertex_colours(P[sel], sign[sel] * N[sel], scene, (m.ambient, m.diffuse, m.specular,
                                       m.shininess), local_viewer, att, ambient_attenuated)
            c[sel] += np.multiply(global_ambient, m.ambient)  # GL_LIGHT_MODEL_AMBIENT · a_m
        if clamp_vertex:
            c = np.clip(c, 0, 1)
        colour += weights[:, i:i + 1] * c
    image[cov] = np.clip(colour, 0, 1)
    return np.rint(image * 255), ras


# ---- per-fragment peers: the surface at each pixel --------------------------------------------

def fragments(scene, *, flat_normal_towards_eye=True, flat_at_centroid=False, snap_bits=0):
    """Covered pixels of ``scene``: the raster, per covered pixel its position, unit normal
    (interpolated and renormalized; flat: the triangle's plane normal turned towards the eye),
    back-facing flag and material slot; and the geometry."""
    r = scene.render
    geo = assemble(scene, replace(requirements(scene), vertex_normals=True))
    V, F = geo.vertices, geo.faces
    ras = rasterize(V, F, scene.camera, r.cull, snap_bits)
    cov = ras["tri"] >= 0
    t = ras["tri"][cov]
    b = ras["bary"][cov]
    p = np.einsum("ki,kij->kj", b, V[F[t]])
    back = ras["back"][cov]
    if r.shading == "flat":
        n = face_normals(V, F)[t]
        if flat_at_centroid:
            p = V[F[t]].mean(axis=1)
        if flat_normal_towards_eye:
            eye = np.asarray(scene.camera.eye)
            if scene.camera.projection == "perspective":
                towards = np.sum(n * (eye - p), axis=-1) >= 0
            else:
                towards = np.sum(n * -view_direction(scene.camera), axis=-1) >= 0
            n = np.where(towards[:, None], n, -n)
    else:
        n = unit(np.einsum("ki,kij->kj", b, geo.normals[F[t]]))
    return ras, cov, p, n, back, geo.face_material[t], geo


def vtk_image(scene, *, specular="phong", local_viewer=True, two_sided=True, attenuate_ambient=False,
              flat_at_centroid=False):
    """VTK's 8-bit codes of ``scene`` (as the peer sets it up) and the raster; the keywords are the
    negative controls (Blinn's half vector, a viewer at infinity, one-sided lighting, the
    ambient attenuated, flat shading evaluated once per triangle)."""
    r = scene.render
    ras, cov, p, n, back, slots, geo = fragments(scene, flat_at_centroid=flat_at_centroid)
    if r.shading != "flat" and two_sided:
        n = np.where(back[:, None], -n, n)
    eye = np.asarray(scene.camera.eye)
    v = unit(eye - p) if local_viewer else np.broadcast_to(-view_direction(scene.camera), p.shape)
    la = np.sum([L.ambient for L in scene.lights], axis=0)
    colour = np.zeros_like(p)
    for slot in np.unique(slots):
        sel = slots == slot
        m = geo.materials[slot]
        ps, ns, vs = p[sel], n[sel], v[sel]
        c = np.tile(np.multiply(m.ambient, la), (len(ps), 1))
        for L in scene.lights:
            if L.kind == "point":
                to = np.asarray(L.position) - ps
                d = np.linalg.norm(to, axis=-1, keepdims=True)
                l = to / d
                k = L.attenuation_factors
                att = 1.0 if k is None else 1.0 / (k[0] + k[1] * d + k[2] * d * d)
                if attenuate_ambient and k is not None:
                    c += np.multiply(m.ambient, L.ambient) * (att - 1.0)
            else:
                l = np.broadcast_to(unit(-np.asarray(L.direction)), ps.shape)
                att = 1.0
            ndl = np.sum(ns * l, axis=-1, keepdims=True)
            df = np.maximum(0.0, att * ndl)
            if specular == "phong":
                x = np.sum((2 * ndl * ns - l) * vs, axis=-1, keepdims=True)
            else:
                x = np.sum(unit(l + vs) * ns, axis=-1, keepdims=True)
            sf = np.sign(df) * att * np.maximum(1e-5, x) ** m.shininess
            c += df * np.multiply(L.diffuse, m.diffuse) + sf * np.multiply(L.diffuse, m.specular)
        colour[sel] = c
    H, W = ras["tri"].shape
    image = np.tile(np.clip(r.background, 0, 1), (H, W, 1)).astype(np.float64)
    image[cov] = np.clip(colour, 0, 1)
    return np.rint(image * 255), ras


def three_image(scene, *, fresnel="epic", specular_nl=True, normalization=True, local_viewer=None,
                two_sided=True, decay_cap=True, snap_bits=4):
    """three.js's linear image of ``scene`` as 8-bit codes (unclamped: a float target) and the
    raster; the keywords are the negative controls (``fresnel``: "epic" three's exp2 form,
    "schlick" (1 − v·h)^5, "none" F = F0; the highlight without ·n·l; without (α + 2)/8; another
    viewer; one-sided lighting). SwiftShader (Vulkan) snaps window positions to 1/16 pixel
    (``snap_bits = 4``, its subPixelPrecisionBits), which moves the interpolated normals."""
    r, cam = scene.render, scene.camera
    ras, cov, p, n, back, slots, geo = fragments(scene, snap_bits=snap_bits)
    if r.shading != "flat" and two_sided and r.cull == "none":
        n = np.where(back[:, None], -n, n)
    if local_viewer is None:
        local_viewer = cam.projection == "perspective"
    v = unit(np.asarray(cam.eye) - p) if local_viewer else np.broadcast_to(-view_direction(cam), p.shape)
    la = np.sum([L.ambient for L in scene.lights], axis=0)
    colour = np.zeros_like(p)
    for slot in np.unique(slots):
        sel = slots == slot
        m = geo.materials[slot]
        ps, ns, vs = p[sel], n[sel], v[sel]
        c = np.tile(np.multiply(m.ambient, la), (len(ps), 1))  # AmbientLight k·ΣLa·π · Rd/π
        for L in scene.lights:
            if L.kind == "point":
                to = np.asarray(L.position) - ps
                d = np.linalg.norm(to, axis=-1, keepdims=True)
                l = to / d
                k = L.attenuation_factors
                decay = 0.0 if k is None else (2.0 if k[2] else 1.0)
                att = 1.0 / (np.maximum(d ** decay, 0.01) if decay_cap else d ** decay)
            else:
                l = np.broadcast_to(unit(-np.asarray(L.direction)), ps.shape)
                att = 1.0
            E = np.clip(np.sum(ns * l, axis=-1, keepdims=True), 0, 1) * np.pi * att
            h = unit(l + vs)
            ndh = np.clip(np.sum(ns * h, axis=-1, keepdims=True), 0, 1)
            vdh = np.clip(np.sum(vs * h, axis=-1, keepdims=True), 0, 1)
            if fresnel == "epic":
                f = np.exp2((-5.55473 * vdh - 6.98316) * vdh)
            elif fresnel == "schlick":
                f = (1 - vdh) ** 5
            else:
                f = np.zeros_like(vdh)
            F = np.multiply(m.specular, 1 - f) + f
            D = (m.shininess * 0.5 + 1.0) / np.pi * ndh ** m.shininess
            if not normalization:
                D = ndh ** m.shininess * 4.0 / np.pi  # what G·D·π would be without (α + 2)/8
            spec_e = E if specular_nl else (E > 0) * np.pi * att
            c += E * np.multiply(L.diffuse, m.diffuse) / np.pi
            if any(m.specular):
                c += spec_e * np.asarray(L.diffuse) * F * 0.25 * D
        colour[sel] = c
    H, W = ras["tri"].shape
    image = np.tile(np.asarray(r.background, dtype=np.float64), (H, W, 1))
    image[cov] = colour
    return np.rint(image * 255), ras


# ---- the comparison ------------------------------------------------------------------------

def against_model(peer_image, model_codes, ras, *, margin=0.35, clip=True):
    """Share of the model's interior pixels (covered, centre ≥ ``margin`` px from its triangle's
    edges) where the peer is within one 8-bit code on every channel, the worst code there, and
    how many pixels were compared."""
    codes = np.rint((np.clip(peer_image, 0, 1) if clip else peer_image) * 255)
    interior = (ras["tri"] >= 0) & (ras["edge"] >= margin)
    diff = np.abs(codes - model_codes).max(axis=-1)[interior]
    return {"within_one_code": float((diff <= 1).mean()) if diff.size else 0.0,
            "worst_code": int(diff.max()) if diff.size else 0, "pixels": int(interior.sum())}
