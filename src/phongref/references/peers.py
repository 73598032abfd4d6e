"""What the established-renderer peers share: their child processes and their conventions check.

A peer (``gl-fixed``, ``vtk``, ``three``) is a renderer people ship, driven through its own
API the way its users set it up; each draws in a child process
(:mod:`phongref.references.peer_worker`) that outlives a frame, so a second frame costs no
start-up. A crash or a hang is a :class:`~phongref.errors.BackendError` for that frame and the
next frame starts a new process.

Each peer follows fixed conventions (OpenGL's fixed function evaluates flat shading at the last
vertex, three.js multiplies its highlight by n·l, ...). A scene that asks for anything else is
declared in its registry row (:attr:`phongref.backends.Backend.honours`); a convention that
depends on another option's value (flat shading's evaluation point, two-sided lighting with
``cull = "none"``) is checked by the peer's limits with :func:`require`: one :class:`~phongref.errors.SceneError` naming the option,
its value and the values the peer honours — the options that state the peer's conventions.
"""

from __future__ import annotations

import atexit
import pickle
import select
import subprocess
import sys
import tempfile

import numpy as np

from ..errors import BackendError, SceneError

__all__ = ["PeerProcess", "call", "close", "require", "missing_runtime", "as_f32"]


class PeerProcess:
    """``python -m phongref.references.peer_worker MODULE`` with pickles over its stdin/stdout."""

    def __init__(self, module: str, label: str):
        from .gl_worker import Pipe

        self.label = label
        self.log = tempfile.TemporaryFile()  # a file, not a pipe: a chatty library cannot block the child
        self.proc = subprocess.Popen([sys.executable, "-m", "phongref.references.peer_worker", module],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log)
        self.pipe = Pipe(self.proc.stdout, self.proc.stdin)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def call(self, message: dict, timeout: float):
        try:
            self.pipe.send(message)
            ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
            if not ready:
                raise BackendError(f"{self.label} timed out after {timeout:g} s")
            status, value = self.pipe.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError, pickle.UnpicklingError):
            self.proc.kill()
            self.log.seek(0)
            err = self.log.read().decode(errors="replace").strip().splitlines()
            raise BackendError(f"{self.label} died (exit code {self.proc.wait()}): "
                               f"{err[-1] if err else 'no message'}") from None
        if status != "ok":
            raise BackendError(f"{self.label}: {value}")
        return value

    def stop(self) -> None:
        if self.alive():
            try:
                self.pipe.send(None)
                self.proc.wait(5)
            except (OSError, ValueError, subprocess.TimeoutExpired):
                self.proc.kill()
        self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout, self.log):
            try:
                f.close()
            except OSError:
                pass


_processes: dict[str, PeerProcess] = {}


def call(module: str, label: str, message: dict, timeout: float = 120.0):
    """Send ``message`` to the child process of draw module ``module`` (started on first use)."""
    proc = _processes.get(module)
    if proc is None or not proc.alive():
        proc = _processes[module] = PeerProcess(module, label)
    try:
        return proc.call(message, timeout)
    except BackendError as err:
        if not proc.alive() or "timed out" in str(err):  # the next frame starts a new process
            proc.stop()
            _processes.pop(module, None)
        raise


def close() -> None:
    """Stop every peer's child process (each restarts on its next frame)."""
    while _processes:
        _processes.popitem()[1].stop()


atexit.register(close)


def _shown(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def require(peer: str, field: str, value, honoured: tuple, why: str = "") -> None:
    """Raise the peer's refusal unless ``value`` (of option ``field``) is one it honours."""
    if value in honoured and not (isinstance(value, bool) and not all(isinstance(h, bool) for h in honoured)):
        return
    allowed = " or ".join(f"{field} = {_shown(h)}" for h in honoured)
    raise SceneError(field, value, f"backend {peer!r} honours only {allowed}" + (f" ({why})" if why else "")
                     + f"; `--profile {peer}` states all of its conventions")


def missing_runtime(peer: str, what: str, fix: str) -> SceneError:
    """The refusal for a peer whose runtime is not installed (never a traceback)."""
    return SceneError("backend", peer, f"{what} is not installed here ({fix})")


def as_f32(v) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(v, dtype=np.float32))
