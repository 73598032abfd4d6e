"""Named profiles: the conventions of an established renderer, as phongref's options (issue 28).

A profile is the setting under which phongref renders what that renderer renders: each value
was measured against the renderer itself (``tests/test_peers.py`` renders the peers ``gl-fixed``,
``vtk`` and ``three`` and checks them against numpy models of their own equations and against
phongref under the profile; docs/established-renderers.md is the table a run writes).

* In a scene file, ``[render] profile = "vtk"`` fills in the profile's values; a key the same
  ``[render]`` table (or a light's table) gives itself wins.
* On the command line, ``--profile vtk`` sets every value of the profile over the file's
  (``--set`` wins over both); ``phongref profile-show vtk`` lists them.
* In Python, :func:`apply_profile` returns the scene with every value of the profile.

A profile states conventions only: it leaves the shading mode, the camera, the lights and the
materials alone (a VTK user's Gouraud is per-fragment lighting: phongref's ``phong``; the
``vtk`` backend refuses ``gouraud`` for that reason).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from types import MappingProxyType

from .errors import SceneError
from .scene import PROVOKING, Scene, toml_text

__all__ = ["Profile", "PROFILES", "get_profile", "apply_profile", "profile_rows", "profile_changes", "fill_render",
           "fill_light", "put_profile", "CONDITIONAL"]

#: Profile values that act only under another setting, filled in only there (elsewhere they
#: would have no effect, and the scene checks warn so, or be invalid): ``render.two_sided`` with
#: ``cull = "none"``, ``render.flat_normal = "vertex"`` with ``flat_at = "first" | "last"``; a
#: point light's ``attenuate_ambient`` with an attenuation.
CONDITIONAL = ("two_sided", "flat_normal", "attenuate_ambient")


def _acts(key: str, value, render: dict) -> bool:
    """Whether profile value ``key = value`` acts under the ``render`` values it joins."""
    if key == "two_sided":
        return render.get("cull") == "none"
    if key == "flat_normal" and value == "vertex":
        return render.get("flat_at") in PROVOKING
    return True


@dataclass(frozen=True)
class Profile:
    """One renderer's conventions: ``render`` values (``[render]`` keys), ``point_lights`` values
    (keys of each point light's table), and per convention what the renderer does (``notes``)."""

    name: str
    renderer: str
    render: MappingProxyType
    point_lights: MappingProxyType
    notes: MappingProxyType


def _profile(name, renderer, render, point_lights, notes) -> Profile:
    return Profile(name, renderer, MappingProxyType(render), MappingProxyType(point_lights), MappingProxyType(notes))


#: name → :class:`Profile`; the names are the peers' backend names.
PROFILES = {p.name: p for p in (
    _profile("gl-fixed", "OpenGL's fixed function (Mesa llvmpipe)",
             {"specular": "blinn", "highlight_guard": True, "specular_normalization": "none", "viewer": "infinite",
              "two_sided": False, "gouraud_clamp": "vertex", "flat_at": "last", "flat_normal": "vertex",
              "specular_nl": False, "fresnel": "none", "clamp": True, "snap_bits": 8},
             {"attenuate_ambient": True},
             {"viewer": "GL_LIGHT_MODEL_LOCAL_VIEWER's default false: v = (0, 0, 1) in eye space",
              "gouraud_clamp": "each vertex colour clamped to [0, 1] before interpolation",
              "flat_at": "GL_FLAT: the provoking (last) vertex's colour",
              "flat_normal": "the provoking vertex's own normal (the same arrays as GL_SMOOTH)",
              "attenuate_ambient": "the light's ambient term attenuated too",
              "specular": "Blinn: (n·ĥ)^s, ĥ = normalize(VP + (0, 0, 1))",
              "two_sided": "GL_LIGHT_MODEL_TWO_SIDE's default false",
              "clamp": "an 8-bit framebuffer, linear", "snap_bits": "llvmpipe's 8 sub-pixel bits"}),
    _profile("vtk", "VTK 9.7 (OpenGL2 shaders)",
             {"specular": "phong", "highlight_guard": True, "specular_normalization": "none", "viewer": "local",
              "two_sided": True, "flat_at": "fragment", "flat_normal": "face", "specular_nl": False,
              "fresnel": "none", "clamp": True, "snap_bits": 8},
             {"attenuate_ambient": False},
             {"viewer": "normalize(-vertexVC) under either projection",
              "specular": "Phong: reflect(-l, n)·v, sign(n·l) guard",
              "flat_at": "Flat: normalize(cross(dFdx, dFdy)) per fragment, turned to the eye",
              "two_sided": "a back face lit with -n (gl_FrontFacing)",
              "attenuate_ambient": "the ambient is the actor's Ka·ambient colour, never attenuated",
              "shading": "Gouraud lights per fragment too (as Phong)",
              "clamp": "an 8-bit framebuffer, linear", "snap_bits": "llvmpipe's 8 sub-pixel bits"}),
    _profile("three", "three.js 0.187 (MeshPhongMaterial)",
             {"specular": "blinn", "highlight_guard": True, "specular_normalization": "brdf", "viewer": "auto",
              "two_sided": True, "flat_at": "fragment", "flat_normal": "face", "specular_nl": True,
              "fresnel": "schlick", "clamp": False, "snap_bits": 4},
             {"attenuate_ambient": False},
             {"specular": "BRDF_BlinnPhong: the half vector",
              "specular_nl": "the highlight is irradiance·BRDF: ·saturate(n·l)",
              "fresnel": "F_Schlick with F0 = specular colour (evaluated as Epic's exp2 form)",
              "specular_normalization": "D_BlinnPhong·G = (α/2 + 1)/π·1/4, ·π from the intensity: (α + 2)/8",
              "viewer": "(0, 0, 1) for an orthographic camera, the eye for a perspective one",
              "two_sided": "DoubleSide: a back face lit with -n",
              "flat_at": "flatShading: normalize(cross(dFdx, dFdy)) per fragment",
              "clamp": "a float render target, linear, unclamped",
              "snap_bits": "SwiftShader's 4 sub-pixel bits (Vulkan's subPixelPrecisionBits)",
              "shading": "no per-vertex lighting (Lambert and Phong light per fragment)"}),
)}


def get_profile(name: str, where: str = "render.profile") -> Profile:
    if not isinstance(name, str) or name not in PROFILES:
        raise SceneError(where, name, "expected one of " + ", ".join(repr(p) for p in PROFILES))
    return PROFILES[name]


def fill_render(profile: Profile, table: dict) -> dict:
    """A ``[render]`` table with the profile's values under its own keys (:data:`CONDITIONAL` ones where they act)."""
    merged = {**profile.render, **table}
    return {k: v for k, v in merged.items() if k in table or _acts(k, v, merged)}


def _acting(profile: Profile, render: dict) -> dict:
    """The profile's render values that act under ``render`` (all but a :data:`CONDITIONAL` one
    whose setting is not there)."""
    return {k: v for k, v in profile.render.items() if _acts(k, v, render)}


def _attenuated_point(table: dict) -> bool:
    """Whether a light's table is a point light with an attenuation (where :attr:`Profile.point_lights` act)."""
    attenuated = table.get("attenuation") is not None or table.get("falloff", "none") != "none"
    return table.get("kind", "point") == "point" and attenuated


def fill_light(profile: Profile, table: dict) -> dict:
    """A light's table with the profile's values under its own keys (a point light with an attenuation only)."""
    return {**profile.point_lights, **table} if _attenuated_point(table) else dict(table)


def put_profile(data: dict, name: str, *, later: dict | None = None) -> dict:
    """Scene data (a scene file's tables) with every value of profile ``name`` over the file's own, as
    ``--profile`` puts it: ``render.profile``, the profile's render values (a :data:`CONDITIONAL` one
    where it acts under the values that result, and ``later``'s — dotted path → value, set after
    it), and its point-light values on each point light with an attenuation. A new dict."""
    p = get_profile(name, "--profile")
    later = later or {}
    out = dict(data)
    render = data.get("render", {})
    if isinstance(render, dict):  # anything else: the scene parser's error, as without --profile
        after = {k.partition(".")[2]: v for k, v in later.items() if k.startswith("render.")}
        out["render"] = {**render, **_acting(p, {**render, **p.render, **after}), "profile": name}
    lights = data.get("lights")
    if isinstance(lights, list):
        def point(i, t):  # the light as it will be (later's values set on it): where the profile's values act
            after = {k.partition(".")[2].partition(".")[2]: v for k, v in later.items() if k.startswith(f"lights.{i}.")}
            return isinstance(t, dict) and _attenuated_point({**t, **after})

        out["lights"] = [{**t, **p.point_lights} if point(i, t) else t for i, t in enumerate(lights)]
    return out


def apply_profile(scene: Scene, name: str) -> Scene:
    """``scene`` with every value of profile ``name`` (those of :data:`CONDITIONAL` where they act)."""
    p = get_profile(name, "profile")
    lights = tuple(replace(L, **p.point_lights) if L.kind == "point" and L.attenuation_factors is not None else L
                   for L in scene.lights)
    merged = {**{f.name: getattr(scene.render, f.name) for f in fields(scene.render)}, **p.render}
    return replace(scene, render=replace(scene.render, **_acting(p, merged)), lights=lights)


def profile_rows(name: str) -> list[tuple[str, str, str]]:
    """``(option, value as a scene file writes it, what the renderer does)`` of profile ``name``."""
    p = get_profile(name, "profile")

    rows = [(f"render.{k}", toml_text(v), p.notes.get(k, "")) for k, v in p.render.items()]
    rows += [(f"lights[point].{k}", toml_text(v), p.notes.get(k, "")) for k, v in p.point_lights.items()]
    rows += [("render.shading", "(kept)", p.notes["shading"])] if "shading" in p.notes else []
    return rows


def profile_changes(scene: Scene, name: str) -> list[tuple[str, object, object]]:
    """``(option, the scene's value, the profile's)`` for every option profile ``name`` changes in
    ``scene`` (what a diagnosis lists under "differs by the conventions of …")."""
    after = apply_profile(scene, name)
    out = [(f"render.{f.name}", getattr(scene.render, f.name), getattr(after.render, f.name))
           for f in fields(scene.render) if getattr(scene.render, f.name) != getattr(after.render, f.name)]
    for i, (a, b) in enumerate(zip(scene.lights, after.lights)):
        out += [(f"lights[{i}].{k}", getattr(a, k), getattr(b, k)) for k in get_profile(name).point_lights
                if getattr(a, k) != getattr(b, k)]
    return out
