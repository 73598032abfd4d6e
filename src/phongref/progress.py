"""Long steps, timed, and announced while they run.

Contract. :func:`step` is a context manager around one costly step of turning files into an
image (reading a mesh, checking it, assembling, uploading). It always records the step's wall
time (:func:`timings`, the last :data:`KEEP` steps, oldest first: what ``phongref bench``
breaks a first image into). When progress is on and the step is still running after
:data:`SLOW_S` seconds, one line goes to stderr (``phongref: reading scan.ply (100 MB)…``)
and another when it ends (``… 6.1 s``); a step faster than that prints nothing. Progress is on
when stderr is a terminal, or when ``PHONGREF_PROGRESS=1``; ``PHONGREF_PROGRESS=0`` turns it off
(tests capture stderr: off). No thread outlives its step.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections import deque
from contextlib import contextmanager

__all__ = ["step", "timings", "enabled", "SLOW_S", "KEEP"]

#: A step running longer than this (seconds) is announced.
SLOW_S = 2.0
#: Steps remembered by :func:`timings`.
KEEP = 64

_TIMINGS: deque = deque(maxlen=KEEP)


def enabled() -> bool:
    """Whether slow steps are announced on stderr (see the module's contract)."""
    flag = os.environ.get("PHONGREF_PROGRESS")
    if flag is not None:
        return flag not in ("", "0")
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def timings() -> list[tuple[str, float]]:
    """The recorded steps: (name, seconds), oldest first."""
    return list(_TIMINGS)


@contextmanager
def step(name: str, what: str = ""):
    """Time the step ``name`` (e.g. ``"read"``) of ``what`` (e.g. a file name); announce it if slow."""
    announced = threading.Event()
    timer = None
    if enabled():
        def announce():
            announced.set()
            print(f"phongref: {name} {what}…".rstrip(), file=sys.stderr, flush=True)

        timer = threading.Timer(SLOW_S, announce)
        timer.daemon = True
        timer.start()
    t0 = time.perf_counter()
    try:
        yield
    finally:
        seconds = time.perf_counter() - t0
        _TIMINGS.append((name, seconds))
        if timer is not None:
            timer.cancel()
            timer.join()
            if announced.is_set():
                print(f"phongref: {name} {what} … {seconds:.1f} s".replace("  ", " "), file=sys.stderr, flush=True)
