"""The Dr.Jit rasterizer, one module per stage (see docs/conventions.md):

vertex → clip → coverage → depth → interpolate, then :mod:`phongref.shade`.
:mod:`phongref.raster.pipeline` runs them in order.
"""

#: The stages of a frame, in order: what :func:`~.pipeline.rasterize` and
#: :meth:`~.pipeline.RasterRenderer.profile` book kernels to (``mark(stage, ...)``). Here, not in
#: :mod:`.pipeline`, so that naming them loads no engine (the bench's page).
STAGES = ("vertex", "clip", "coverage", "depth", "interpolate", "shade", "resolve")
