"""The Dr.Jit rasterizer, one module per stage (see docs/conventions.md):

vertex → clip → coverage → depth → interpolate, then :mod:`phongref.shade`.
:mod:`phongref.raster.pipeline` runs them in order.
"""
