"""Cases on a Dask cluster: ``--scheduler tcp://host:port`` or ``--scheduler local:N``.

Contract
--------
- A *case* is a pure function of its spec: :func:`map_cases` ships ``(fn, item)`` to a worker
  and returns ``fn(item)`` — metrics and images as plain data — to the client, which alone
  writes reports and files. Results come back in the order of ``items``, identical to a
  sequential run apart from timings.
- A worker that dies costs at most the cases it held: Dask reschedules them on another worker
  (up to ``retries`` more deaths of the same case), and a case that still cannot finish becomes
  ``on_error(item, reason)`` — the run goes on and every other case is intact.
- Each worker process keeps its own state (Dr.Jit's kernel cache, the GL reference's one
  OSMesa worker, the mesh cache) across the cases it runs.
- ``local:N`` starts a ``LocalCluster`` of N single-threaded worker processes on this machine
  for the run and stops it afterwards; ``tcp://host:port`` connects to a running
  ``dask scheduler`` whose workers have phongref installed.

Dask (``dask[distributed]``, the ``distributed`` extra) is imported only when a scheduler is used.
"""

from __future__ import annotations

import contextlib
import re
import uuid

from .errors import SceneError

__all__ = ["parse_scheduler", "cluster", "map_cases"]

_LOCAL = re.compile(r"^local:(\d+)$")
_TCP = re.compile(r"^(tcp|tls)://[^\s:/]+:\d+$")


def parse_scheduler(address: str) -> tuple[str, object]:
    """``"local:4"`` → ("local", 4); ``"tcp://host:8786"`` → ("remote", address); else SceneError."""
    if not isinstance(address, str):
        raise SceneError("--scheduler", address, "expected tcp://host:port or local:N")
    m = _LOCAL.match(address.strip())
    if m:
        n = int(m.group(1))
        if not 1 <= n <= 256:
            raise SceneError("--scheduler", address, "local:N needs 1 ≤ N ≤ 256 worker processes")
        return "local", n
    if _TCP.match(address.strip()):
        return "remote", address.strip()
    raise SceneError("--scheduler", address, "expected tcp://host:port (a running dask scheduler) or local:N")


def _dask():
    try:
        import distributed
    except ImportError:
        raise SceneError("--scheduler", "dask", "Dask is not installed: install phongref's 'distributed' extra "
                         "(dask[distributed])") from None
    return distributed


@contextlib.contextmanager
def cluster(address: str, *, retries: int = 2):
    """A connected ``distributed.Client`` for ``address`` (a LocalCluster for ``local:N``, closed after).

    ``retries``: how many times a case may be rescheduled after its worker died
    (Dask's ``distributed.scheduler.allowed-failures``; set before the cluster starts).
    """
    kind, value = parse_scheduler(address)
    distributed = _dask()
    import dask

    # one case at a time per worker (a death costs only the case it ran); workers may start
    # processes of their own (the GL reference's OSMesa worker)
    with dask.config.set({"distributed.scheduler.allowed-failures": int(retries),
                          "distributed.scheduler.worker-saturation": 1.0,
                          "distributed.worker.daemon": False}):
        if kind == "local":
            with distributed.LocalCluster(n_workers=value, threads_per_worker=1, processes=True,
                                          dashboard_address=":0", scheduler_port=0) as lc, \
                    distributed.Client(lc) as client:
                yield client
        else:
            try:
                client = distributed.Client(value, timeout="20s")
            except OSError as exc:
                raise SceneError("--scheduler", address, f"cannot connect ({exc})") from None
            with client:
                yield client


def map_cases(fn, items, *, scheduler: str, on_error, retries: int = 2, progress=None, client=None) -> list:
    """``[fn(item) for item in items]``, each call a task on the cluster at ``scheduler``.

    Parameters
    ----------
    fn : callable
        A module-level function (workers import it by name); its result must pickle.
    on_error : callable
        ``on_error(item, reason) -> result`` for a case that could not finish (its worker
        died more than ``retries`` times, or ``fn`` raised).
    progress : callable, optional
        ``progress(i, item, result)`` as each case arrives (in completion order).
    client : distributed.Client, optional
        Use this client instead of connecting to ``scheduler``.
    """
    items = list(items)
    if not items:
        return []
    if client is None:
        with cluster(scheduler, retries=retries) as c:
            return _run(c, fn, items, on_error, progress)
    return _run(client, fn, items, on_error, progress)


def _run(client, fn, items, on_error, progress):
    distributed = _dask()
    # pure=False: equal specs are still separate cases (each has its own slot and key)
    run = uuid.uuid4().hex  # keys of this run only: a shared scheduler may hold another run's
    futures = [client.submit(fn, item, key=f"phongref-case-{run}-{i}", pure=False) for i, item in enumerate(items)]
    index = {f.key: i for i, f in enumerate(futures)}
    results: list = [None] * len(items)
    for future in distributed.as_completed(futures):
        i = index[future.key]
        try:
            results[i] = future.result()
        except distributed.KilledWorker as exc:
            results[i] = on_error(items[i], f"its worker died while running it ({exc.__class__.__name__})")
        except Exception as exc:  # a case's own failure is that case's error, not the run's
            results[i] = on_error(items[i], f"{exc.__class__.__name__}: {exc}")
        if progress is not None:
            progress(i, items[i], results[i])
        future.release()
    return results
