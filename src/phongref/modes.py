"""The shading modes as plain data: where each evaluates the model and what it interpolates.

Contract
--------
:data:`MODES` (name → :class:`Mode`) is the one table of shading modes; :data:`SHADINGS`
its names in order. The module imports no engine (no Dr.Jit): the scene model checks
``render.shading`` against it and the command line lists it without loading the renderer.
:mod:`phongref.shade` attaches each mode's shading function
(:data:`phongref.shade.SHADING_MODES`, the same rows with ``shade``).

Adding a mode: a row here, its shading function in :mod:`phongref.shade`, its GLSL pair
``shaders/<glsl>.vert/.frag``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Mode", "MODES", "SHADINGS"]


@dataclass(frozen=True)
class Mode:
    """One shading approach: where the model is evaluated and what is interpolated.

    ``evaluated``: ``"face"`` (once per triangle, at its centroid with its face normal),
    ``"vertex"`` (once per vertex) or ``"fragment"`` (once per sample). ``interpolates``:
    what the rasterizer interpolates to the samples. ``vertex_normals``: whether it reads
    vertex normals. ``glsl``: the stem of its shader pair in ``phongref/shaders``.
    """

    name: str
    evaluated: str
    interpolates: tuple
    vertex_normals: bool
    glsl: str


#: The three shading approaches of the seed.
MODES = {m.name: m for m in (
    Mode("flat", "face", (), False, "flat"),
    Mode("gouraud", "vertex", ("colour",), True, "gouraud"),
    Mode("phong", "fragment", ("position", "normal"), True, "phong"),
)}

#: The shading modes' names, in the table's order (``render.shading`` takes one).
SHADINGS = tuple(MODES)
