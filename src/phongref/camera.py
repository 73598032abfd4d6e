"""Camera matrices, OpenGL conventions (see docs/conventions.md).

Right-handed world, the camera looks down its −z axis; clip space is OpenGL's
(NDC x, y, z ∈ [−1, 1], z = −1 at the near plane). All matrices are float64 4×4.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the scene model imports the shading table, which uses this module
    from .scene import Camera

__all__ = ["view_matrix", "projection_matrix", "view_direction"]


def view_direction(camera: "Camera") -> np.ndarray:
    """Unit vector from the eye towards the target, [3] float64."""
    d = np.subtract(camera.target, camera.eye)
    return d / np.linalg.norm(d)


def view_matrix(camera: "Camera") -> np.ndarray:
    """World → eye space (gluLookAt)."""
    f = view_direction(camera)
    s = np.cross(f, camera.up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    M = np.eye(4)
    M[0, :3], M[1, :3], M[2, :3] = s, u, -f
    M[:3, 3] = -M[:3, :3] @ np.asarray(camera.eye, dtype=np.float64)
    return M


def projection_matrix(camera: "Camera") -> np.ndarray:
    """Eye → clip space: gluPerspective (``fov_y`` full vertical angle) or glOrtho."""
    n, f = camera.near, camera.far
    P = np.zeros((4, 4))
    if camera.projection == "perspective":
        t = 1.0 / np.tan(np.radians(camera.fov_y) / 2)
        P[0, 0], P[1, 1] = t / camera.aspect, t
        P[2, 2], P[2, 3] = -(f + n) / (f - n), -2 * f * n / (f - n)
        P[3, 2] = -1.0
    else:
        h = camera.ortho_height / 2
        P[0, 0], P[1, 1] = 1 / (h * camera.aspect), 1 / h
        P[2, 2], P[2, 3] = -2 / (f - n), -(f + n) / (f - n)
        P[3, 3] = 1.0
    return P
