"""A peer's child process: ``python -m phongref.references.peer_worker MODULE``.

The established renderers (OpenGL's fixed function, VTK, three.js in Chromium) each draw in a
child process of their own, so that a driver crash, a hang or a library that does not mix with
Dr.Jit costs one frame, never the caller. ``MODULE`` is a draw module (``gl_fixed_draw``,
``vtk_draw``, ``three_draw``) with two functions: ``draw(message) -> (uint8 or float32
[H, W, 3] image, seconds)`` and ``versions(message) -> dict``. It imports neither Dr.Jit nor
phongref's engine.

Protocol (:class:`phongref.references.gl_worker.Pipe`, length-prefixed pickles): a message
``{"versions": True, ...}`` answers ``("ok", versions(message))``; any other dict answers
``("ok", draw(message))`` or ``("error", "the exception's last line")``; ``None`` ends the
process (the draw module's ``close()`` runs if it has one).
"""

from __future__ import annotations

import importlib
import os
import sys
import traceback

__all__ = ["main"]


def main() -> None:
    from .gl_worker import Pipe

    # the protocol gets its own copy of stdout; anything a library prints goes to stderr
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    conn = Pipe(sys.stdin.buffer, out)
    module = importlib.import_module(sys.argv[1])
    try:
        while True:
            try:
                message = conn.recv()
            except EOFError:
                return
            if message is None:
                return
            try:
                conn.send(("ok", module.versions(message) if message.get("versions") else module.draw(message)))
            except Exception:  # reported to the parent as this frame's error
                conn.send(("error", traceback.format_exc(limit=4).strip().splitlines()[-1]))
    finally:
        getattr(module, "close", lambda: None)()


if __name__ == "__main__":
    main()
