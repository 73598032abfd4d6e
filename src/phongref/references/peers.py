"""What the established-renderer peers share: their child processes and their conventions check.

A peer (``gl-fixed``, ``vtk``, ``three``) is a renderer people ship, driven through its own
API the way its users set it up; each draws in a child process
(:mod:`phongref.references.peer_worker`) that outlives a frame, so a second frame costs no
start-up. A crash or a hang is a :class:`~phongref.errors.BackendError` for that frame and the
next frame starts a new process. The parent's side of such a process is :class:`ChildProcess`
(the OpenGL reference's worker is one too).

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

from dataclasses import replace

import numpy as np

from ..backends import Renderer
from ..errors import BackendError, SceneError
from ..geometry import assemble, requirements
from ..scene import Scene, toml_text
from . import box_filter, split_materials

__all__ = ["ChildProcess", "PeerProcess", "PeerRenderer", "call", "close", "require", "require_per_fragment",
           "missing_runtime", "as_f32", "mesh_slots", "TIMEOUT"]

#: Seconds a child process (a peer's, the OpenGL reference's worker) has to answer one message
#: before the frame is a :class:`~phongref.errors.BackendError`.
TIMEOUT = 120.0


class ChildProcess:
    """``python ARGS`` with length-prefixed pickles (:class:`~phongref.references.gl_worker.Pipe`) over
    its stdin/stdout.

    The parent's side of every child process a reference draws in (a peer's
    :mod:`~phongref.references.peer_worker`, the OpenGL reference's
    :mod:`~phongref.references.gl_worker`). Its stderr goes to a temporary file, whose last line
    names a crash; ``label`` names the child in a :class:`~phongref.errors.BackendError`.
    """

    #: Seconds :meth:`stop` waits for the child to end after ``None`` before it kills it.
    GRACE = 5.0

    def __init__(self, args: tuple, label: str):
        from .gl_worker import Pipe

        self.label = label
        self.log = tempfile.TemporaryFile()  # a file, not a pipe: a chatty library cannot block the child
        self.proc = subprocess.Popen([sys.executable, *args],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log)
        self.pipe = Pipe(self.proc.stdout, self.proc.stdin)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def exchange(self, message, timeout: float) -> tuple:
        """Send ``message`` and return the child's ``(status, value)`` answer; a child that does not
        answer within ``timeout`` seconds, or dies, is a :class:`~phongref.errors.BackendError`."""
        try:
            self.pipe.send(message)
            ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
            if not ready:
                raise BackendError(f"{self.label} timed out after {timeout:g} s")
            return self.pipe.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError, pickle.UnpicklingError):
            self.proc.kill()
            self.log.seek(0)
            err = self.log.read().decode(errors="replace").strip().splitlines()
            raise BackendError(f"{self.label} died (exit code {self.proc.wait()}): "
                               f"{err[-1] if err else 'no message'}") from None

    def call(self, message, timeout: float):
        """The value of an ``("ok", value)`` answer to ``message``; any other answer is a
        :class:`~phongref.errors.BackendError` naming the child's message."""
        status, value = self.exchange(message, timeout)
        if status != "ok":
            raise BackendError(f"{self.label}: {value}")
        return value

    def stop(self) -> None:
        if self.alive():
            try:
                self.pipe.send(None)
                self.proc.wait(self.GRACE)
            except (OSError, ValueError, subprocess.TimeoutExpired):
                self.proc.kill()
        self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout, self.log):
            try:
                f.close()
            except OSError:
                pass


class PeerProcess(ChildProcess):
    """``python -m phongref.references.peer_worker MODULE``: a peer's draw module in its child process."""

    def __init__(self, module: str, label: str):
        super().__init__(("-m", "phongref.references.peer_worker", module), label)


_processes: dict[str, PeerProcess] = {}


def call(module: str, label: str, message: dict, timeout: float = TIMEOUT):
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


class PeerRenderer(Renderer):
    """A peer drawing the scene in the child process of its draw module: each frame sends
    :meth:`message` to ``draw`` (``label`` names the child in an error) and box-filters the image it
    answers, read by :meth:`pixels`, to the scene's size."""

    #: The peer's draw module (its dotted name) and the name of its child process.
    draw: str
    label: str
    timeout = TIMEOUT

    def message(self, scene: Scene) -> dict:
        """What the draw module is sent for one frame of ``scene``."""
        raise NotImplementedError

    def pixels(self, image) -> np.ndarray:
        """The answered image as float32 in [0, 1] (by default from 8-bit codes)."""
        return image.astype(np.float32) / 255.0

    def _frame(self, scene: Scene) -> np.ndarray:
        image, seconds = call(self.draw, self.label, self.message(scene), self.timeout)
        self._info = {"seconds": seconds}
        return box_filter(self.pixels(image), scene.render.ssaa)


def close() -> None:
    """Stop every peer's child process (each restarts on its next frame)."""
    while _processes:
        _processes.popitem()[1].stop()


atexit.register(close)


def require(peer: str, field: str, value, honoured: tuple, why: str = "") -> None:
    """Raise the peer's refusal unless ``value`` (of option ``field``) is one it honours."""
    if value in honoured and not (isinstance(value, bool) and not all(isinstance(h, bool) for h in honoured)):
        return
    allowed = " or ".join(f"{field} = {toml_text(h)}" for h in honoured)
    raise SceneError(field, value, f"backend {peer!r} honours only {allowed}" + (f" ({why})" if why else "")
                     + f"; `--profile {peer}` states all of its conventions")


def require_per_fragment(peer: str, scene, back: str, flat: str) -> None:
    """What a peer that lights per fragment (VTK, three.js) requires of two options that act only
    with another's value: ``render.two_sided = true`` under ``cull = "none"`` (a back face lit with
    −n) and ``render.flat_at = "fragment"`` under flat shading (the normal from dFdx/dFdy per
    fragment); ``back`` and ``flat`` say why in the peer's own terms."""
    r = scene.render
    if r.cull == "none":
        require(peer, "render.two_sided", r.two_sided, (True,), back)
    if r.shading == "flat":
        require(peer, "render.flat_at", r.flat_at, ("fragment",), flat)


def missing_runtime(peer: str, what: str, fix: str) -> SceneError:
    """The refusal for a peer whose runtime is not installed (never a traceback)."""
    return SceneError("backend", peer, f"{what} is not installed here ({fix})")


def as_f32(v) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(v, dtype=np.float32))


def mesh_slots(scene, origin) -> list[tuple]:
    """The meshes a peer that lights per fragment draws, per material slot: (material, positions
    relative to ``origin`` [k, 3] float64, faces [m, 3] into them, vertex normals [k, 3] — zeros
    where the mesh has none)."""
    geo = assemble(scene, replace(requirements(scene), vertex_normals=True))
    V = geo.vertices - np.asarray(origin, dtype=np.float64)
    return [(geo.materials[slot], Vs, F, np.zeros_like(Vs) if N is None else N)
            for slot, (Vs, F, N) in split_materials(replace(geo, vertices=V))]
