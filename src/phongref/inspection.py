"""Per-pixel inspection (``phongref.inspect``): the Phong model's terms at a pixel, from the code that shades the image.

:func:`inspect` rasterizes the scene (one sample per pixel, at its centre), takes the visible
triangle and its barycentric weights at the pixel, and runs the shading stage
(:func:`phongref.shade.shade_surface`) on that sample with a ``terms`` record: the Dr.Jit arrays
the model computes on its way to the colour are handed back, not computed a second time.
Nothing the scene does not need is computed (a term the scene leaves out is ``None``).

What a term means depends on where the shading mode evaluates the model
(:data:`phongref.shade.SHADING_MODES`):

* ``flat`` (``"face"``): once per triangle, at its centroid with its face normal —
  ``position`` is the centroid, ``normal`` the face normal;
* ``gouraud`` (``"vertex"``): at the triangle's three vertices — ``normal``, ``view`` and each
  light's ``l``, ``n_dot_l``, ``r``/``h`` are lists of three (vertex 0, 1, 2); ``ambient``,
  ``diffuse`` and ``specular`` are interpolated with the barycentrics, as the colour is;
* ``phong`` (``"fragment"``): at the pixel — the interpolated position and normal
  (renormalized unless ``render.renormalize`` is false); flat shading with ``flat_at =
  "fragment"`` is evaluated here too, with the face normal.

``normal`` is the normal as shaded: −n on a back face under two-sided lighting
(``render.two_sided`` with ``cull = "none"``; ``back_face`` says which); ``view`` the v used
(``render.viewer``); a light's ``specular`` the term with ``render.specular_normalization``
applied.

The scene is shaded as the renderer shades it (relative to the eye under ``render.origin =
"camera"``); ``position`` is given back in world coordinates.

:func:`inspect_image` does the same for every covered pixel at once (the report embeds it).
"""

from __future__ import annotations

import numpy as np

from .errors import SceneError
from .scene import Scene

__all__ = ["inspect", "inspect_image", "triangle_ids", "LIGHT_GEOMETRY", "LIGHT_COLOURS"]

#: A light's terms that are geometry at the point the model is evaluated (per corner under Gouraud).
LIGHT_GEOMETRY = ("l", "n_dot_l", "distance", "attenuation", "r", "h", "fresnel")
#: A light's colour terms (interpolated under Gouraud; zero where the scene leaves the term out).
LIGHT_COLOURS = ("ambient", "diffuse", "specular")


def _load(scene):
    if isinstance(scene, Scene):
        return scene
    from .loader import load_scene

    return load_scene(scene)


def _run(scene: Scene, pixels, *, device: str | None):
    """Shade the samples of ``pixels`` (linear indices, or None: every covered pixel).

    Returns (where the model is evaluated: face | vertex | fragment, (sub-surface, device geometry, types,
    frame origin) or None when no pixel is covered,
    colour Array3 [K], the terms dict of :func:`phongref.shade.evaluate`).
    """
    import drjit as dr

    from .backend import default_device, types
    from .geometry import DeviceGeometry, assemble, frame_origin, relative_to, requirements
    from .raster.interpolate import Surface
    from .raster.pipeline import rasterize
    from .shade import Lighting, evaluated_at, shade_surface

    scene = scene.with_render(ssaa=1)
    T = types(device or default_device(), scene.render.precision)
    needs = requirements(scene)
    origin = frame_origin(scene)  # as the renderer does: positions relative to the eye (render.origin)
    dg = DeviceGeometry.upload(T, assemble(scene, needs), origin)
    scene = relative_to(scene, origin)
    surface, _ = rasterize(T, scene, dg, facing=needs.two_sided)
    covered = np.asarray(surface.pixel, dtype=np.int64)
    lanes = np.arange(len(covered)) if pixels is None else np.flatnonzero(np.isin(covered, pixels))
    evaluated = evaluated_at(scene.render)
    if len(lanes) == 0:
        return evaluated, None, None, None
    idx = T.UInt32(lanes.astype(np.uint32))
    sub = Surface(pixel=dr.gather(T.UInt32, surface.pixel, idx), tri=dr.gather(T.UInt32, surface.tri, idx),
                  bary=[dr.gather(T.Float, b, idx) for b in surface.bary],
                  back=None if surface.back is None else dr.gather(T.Bool, surface.back, idx))
    terms: dict = {}
    colour = shade_surface(T, dg, Lighting(scene, needs), sub, mode=scene.render.shading,
                           renormalize=scene.render.renormalize, terms=terms)
    dr.eval(colour)
    return evaluated, (sub, dg, T, np.asarray(origin, dtype=np.float64)), colour, terms


def triangle_ids(scene, *, device: str | None = None) -> np.ndarray:
    """The visible triangle at each pixel centre: [H, W] int64, −1 where nothing is hit."""
    from .backend import default_device, types
    from .geometry import DeviceGeometry, assemble, frame_origin, relative_to, requirements
    from .raster.pipeline import rasterize

    scene = _load(scene).with_render(ssaa=1)
    T = types(device or default_device(), scene.render.precision)
    origin = frame_origin(scene)
    dg = DeviceGeometry.upload(T, assemble(scene, requirements(scene, shading="flat")), origin)
    scene = relative_to(scene, origin)
    surface, _ = rasterize(T, scene, dg)
    cam = scene.camera
    out = np.full(cam.width * cam.height, -1, dtype=np.int64)
    out[np.asarray(surface.pixel, dtype=np.int64)] = np.asarray(surface.tri, dtype=np.int64)
    return out.reshape(cam.height, cam.width)


def _np(a, width: int) -> np.ndarray:
    """A Dr.Jit Float or Array3 as numpy [K] or [K, 3] float64."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 2 and arr.shape[0] == 3:
        arr = arr.T
    return np.broadcast_to(arr, (width,) + arr.shape[1:]) if arr.ndim == 2 else np.broadcast_to(arr, (width,))


def _columns(evaluated: str, ctx, colour, terms) -> dict:
    """Every term at the inspected samples: name -> numpy [K, c] (vertex-evaluated geometry: [K, 3·c]).

    Under two-sided lighting a back-facing sample takes the terms of the −n evaluation
    (``terms["back"]``, where the mode evaluates per face or vertex); ``back_face`` says which.
    """
    sub = ctx[0]
    cols = _term_columns(evaluated, ctx, colour, terms)
    if sub.back is not None:
        back = np.asarray(sub.back, dtype=bool)
        cols["back_face"] = back.astype(np.float64).reshape(-1, 1)
        if "back" in terms:
            flipped = _term_columns(evaluated, ctx, colour, terms["back"])
            for name, values in flipped.items():
                if name in cols:
                    cols[name] = np.where(back[:, None], values, cols[name])
    return cols


def _term_columns(evaluated: str, ctx, colour, terms) -> dict:
    import drjit as dr

    from .shade import interpolate

    sub, dg, T, origin = ctx
    K = dr.width(sub.tri)

    def sample(a):
        """A term's value at the samples: gathered (face), interpolated (vertex) or as is."""
        if a is None:
            return None
        if evaluated == "face":
            a = dr.gather(type(a), a, sub.tri) if dr.width(a) > 1 else a
        elif evaluated == "vertex" and dr.width(a) > 1:
            a = interpolate(T, a, dg.faces, sub)
        return _np(a, K).reshape(K, -1)

    def corners(a):
        """Per-vertex geometry at the three corners of each sample's triangle: [K, 3·c]."""
        if a is None:
            return None
        if evaluated != "vertex":
            return sample(a)
        if dr.width(a) == 1:
            one = _np(a, K).reshape(K, -1)
            return np.concatenate([one] * 3, axis=1)
        parts = [_np(dr.gather(type(a), a, dr.gather(T.UInt32, f, sub.tri)), K).reshape(K, -1) for f in dg.faces]
        return np.concatenate(parts, axis=1)

    position = (sample(terms.get("position")) if evaluated != "vertex" else
                _np(interpolate(T, dg.vertices, dg.faces, sub), K).reshape(K, -1))
    cols = {"triangle": np.asarray(sub.tri, dtype=np.float64).reshape(K, 1),
            "barycentrics": np.stack([np.asarray(b, dtype=np.float64) for b in sub.bary], axis=1),
            "position": None if position is None else position + origin,  # back in world coordinates
            "normal": corners(terms.get("normal")), "view": corners(terms.get("view"))}
    for i, rec in enumerate(terms.get("lights", [])):
        for name in LIGHT_GEOMETRY:
            if name in rec:
                cols[f"light{i}.{name}"] = corners(rec[name])
        for name in LIGHT_COLOURS:
            cols[f"light{i}.{name}"] = sample(rec.get(name))
    cols["colour"] = _np(colour, K).reshape(K, 3)
    return {k: v for k, v in cols.items() if v is not None}


def inspect_image(scene, *, device: str | None = None) -> dict:
    """Every covered pixel's terms: ``{"width", "height", "pixel": [K] uint32, "columns": {name: [K, c] float}}``.

    The same columns as :func:`inspect`'s dict, flattened (``light0.diffuse``, ...); the
    report embeds them for failing and demonstration cases.
    """
    scene = _load(scene)
    evaluated, ctx, colour, terms = _run(scene, None, device=device)
    cam = scene.camera
    if ctx is None:
        return {"width": cam.width, "height": cam.height, "pixel": np.zeros(0, np.uint32), "columns": {}}
    return {"width": cam.width, "height": cam.height, "pixel": np.asarray(ctx[0].pixel, dtype=np.uint32),
            "columns": _columns(evaluated, ctx, colour, terms)}


def inspect(scene, x: int, y: int, *, backend: str = "raster", device: str | None = None, **render_fields) -> dict:
    """The model's terms at pixel (``x``, ``y``) (column, row; row 0 at the top).

    Parameters
    ----------
    scene : Scene or path to a scene file
    x, y : int
        The pixel; it is inspected at its centre, one sample (``render.ssaa`` is taken as 1).
    backend : str
        ``"raster"``: phongref's own shading stage (the references shade in their own code).
    **render_fields
        ``[render]`` values for this call (``shading="gouraud"``, ...), as :func:`phongref.render` takes them.

    Returns
    -------
    dict
        ``pixel`` (x, y), ``shading``, ``evaluated_at`` (face | vertex | fragment),
        ``viewer`` (``"local"`` or ``"infinite"``, as ``render.viewer`` resolves),
        ``specular_normalization``, ``back_face`` (under two-sided lighting: whether the visible
        triangle faces away, its normal then flipped; else None),
        ``triangle`` (index into the scene's concatenated triangles, or None for background),
        ``barycentrics`` (weights of its vertices 0, 1, 2), ``position``, ``normal`` (as shaded: −n
        on a two-sided back face), ``view`` (the v used), ``lights`` (per light: ``l``, ``n_dot_l``, for an attenuated point light
        its ``distance`` and ``attenuation`` factor 1/(kc + kl·d + kq·d²), ``r`` (Phong) or ``h`` (Blinn),
        ``fresnel`` (with ``render.fresnel = "schlick"``: the weight (1 − v·h)^5 of white in F),
        ``ambient``, ``diffuse``, ``specular`` — RGB; attenuated as the light asks), ``colour`` (the model's sum) and ``pixel_value``
        (as the image stores it: clamped when ``render.clamp``, the background where nothing is hit).
        Vectors are tuples of floats. A light's ambient, diffuse or specular term the scene
        leaves out (a zero coefficient) is zero; a quantity it does not need (``view`` with no
        specular term, ``position`` for a directional light and an orthographic camera) is None.
    """
    if backend != "raster":
        raise SceneError("backend", backend, "inspection reads phongref's own shading stage: only 'raster'")
    scene = _load(scene)
    if render_fields:
        scene = scene.with_render(**render_fields)
    cam = scene.camera
    for name, v, n in (("x", x, cam.width), ("y", y, cam.height)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or not 0 <= v < n:
            raise SceneError(name, v, f"expected a pixel index in 0 … {n - 1}")
    evaluated, ctx, colour, terms = _run(scene, [int(y) * cam.width + int(x)], device=device)
    out = {"pixel": (int(x), int(y)), "shading": scene.render.shading, "evaluated_at": evaluated,
           "renormalize": scene.render.renormalize, "viewer": "local" if scene.local_viewer else "infinite",
           "specular_normalization": scene.render.specular_normalization, "back_face": None, "triangle": None, "barycentrics": None, "position": None,
           "normal": None, "view": None, "lights": [], "colour": None,
           "pixel_value": tuple(float(c) for c in scene.render.background)}
    if ctx is None:
        return out
    cols = _columns(evaluated, ctx, colour, terms)

    def vec(name):
        if name not in cols:
            return None
        v = [float(c) for c in cols[name][0]]
        if len(v) == 1:
            return v[0]
        if evaluated == "vertex" and name.split(".")[-1] in ("normal", "view", *LIGHT_GEOMETRY):
            k = len(v) // 3
            return [tuple(v[i * k:(i + 1) * k]) if k > 1 else v[i] for i in range(3)]
        return tuple(v)

    out.update(triangle=int(cols["triangle"][0, 0]), barycentrics=vec("barycentrics"), position=vec("position"),
               normal=vec("normal"), view=vec("view"), colour=vec("colour"))
    if "back_face" in cols:
        out["back_face"] = bool(cols["back_face"][0, 0])
    for i, light in enumerate(scene.lights):
        rec = {"kind": light.kind}
        for name in (*LIGHT_GEOMETRY, *LIGHT_COLOURS):
            if f"light{i}.{name}" in cols:
                rec[name] = vec(f"light{i}.{name}")
        for name in LIGHT_COLOURS:
            rec.setdefault(name, (0.0, 0.0, 0.0))  # not computed: the scene makes it zero
        out["lights"].append(rec)
    c = np.asarray(out["colour"])
    out["pixel_value"] = tuple(float(v) for v in (np.clip(c, 0.0, 1.0) if scene.render.clamp else c))
    return out
