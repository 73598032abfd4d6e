"""Exceptions raised by phongref's library code.

Library code raises; only :mod:`phongref.cli` turns these into exit codes.
"""

from __future__ import annotations

__all__ = ["SceneError", "SceneWarning", "PlatformError", "BackendError", "CheckError"]


class SceneError(ValueError):
    """Bad input: names the offending field and its value.

    Parameters
    ----------
    field : str
        Dotted path of the field, e.g. ``"camera.fov_y"`` or ``"objects[1].mesh"``.
    value : object
        The offending value (shortened for display).
    reason : str
        What is wrong and, where useful, what is allowed.
    """

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field} = {_short(value)}: {reason}")


class SceneWarning(UserWarning):
    """A suspicious but renderable input (no lights, an ignored material, inconsistent winding, ...).

    Issued with :func:`warnings.warn`; the CLI prints each one once, on one line.
    """


class BackendError(RuntimeError):
    """A reference renderer failed on one case (crash, hang or driver error): that case's error."""


class CheckError(RuntimeError):
    """A measured result did not reproduce when it was checked (e.g. ``trade``'s answer re-rendered)."""


class PlatformError(RuntimeError):
    """The machine lacks something phongref needs (one line, with the fix)."""


def _short(value, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
