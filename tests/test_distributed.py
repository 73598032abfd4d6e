"""Cases on a Dask cluster (phongref.distributed): same results as a sequential run, and a dead
worker costs at most its case."""

from __future__ import annotations

import os
import signal

import pytest

from phongref import SceneError
from phongref.distributed import cluster, parse_scheduler
from phongref.validate import DEFAULT_SUITE, load_suite, run_case, run_distributed

pytest.importorskip("distributed", reason="the 'distributed' extra (make test installs it)")


def _strip(result) -> dict:
    """A result's JSON record without its timing."""
    return {k: v for k, v in result.as_json().items() if k != "seconds"}


def test01_scheduler_addresses():
    assert parse_scheduler("local:2") == ("local", 2)
    assert parse_scheduler("tcp://10.0.0.5:8786") == ("remote", "tcp://10.0.0.5:8786")
    for bad in ("local:0", "local:x", "8786", "http://host:8786", "tcp://host", "", None):
        with pytest.raises(SceneError, match="--scheduler"):
            parse_scheduler(bad)


@pytest.fixture(scope="module")
def sphere_cases():
    cases = load_suite((DEFAULT_SUITE,), only="sphere*")
    assert len(cases) >= 20
    return cases, [run_case(c) for c in cases]


@pytest.fixture(scope="module")
def client():
    with cluster("local:2") as c:
        yield c


def test02_validate_on_a_local_cluster_writes_the_sequential_results(sphere_cases, tmp_path):
    """`phongref validate --scheduler local:2 --only 'sphere*'`: the results JSON equals a sequential
    run's, apart from the timings."""
    import json

    from phongref.cli import main

    cases, sequential = sphere_cases
    out = tmp_path / "results.json"
    with pytest.raises(SystemExit) as exit_:
        main(["validate", "--scheduler", "local:2", "--only", "sphere*", "--json", str(out),
              "--out", str(tmp_path / "report")])
    assert exit_.value.code == (1 if any(not r.passed for r in sequential) else 0)
    data = json.loads(out.read_text())
    assert [c["id"] for c in data["cases"]] == [c.id for c in cases]
    assert all(c["error"] is None for c in data["cases"])
    for a, b in zip(sequential, data["cases"]):
        assert json.loads(json.dumps(_strip(a))) == {k: v for k, v in b.items() if k != "seconds"}, a.id
    assert {k: v for k, v in data["summary"].items() if k != "seconds"} == {
        "total": len(cases), "pass": sum(r.passed for r in sequential),
        "fail": sum(not r.passed and not r.error for r in sequential), "error": 0}
    # the comparison is not vacuous: these cases measured something
    assert all(c["ssim"] is not None and c["coverage"] > 0.005 for c in data["cases"])
    assert (tmp_path / "report" / "index.html").is_file()


def test03_a_killed_worker_costs_at_most_its_case(sphere_cases, client):
    cases, sequential = sphere_cases
    cases, sequential = cases[:8], sequential[:8]
    killed = {}

    def kill_one(i, case, result):
        if killed:
            return
        processing = {w: list(keys) for w, keys in client.processing().items() if keys}
        if not processing:
            return
        worker, keys = next(iter(processing.items()))
        pid = client.run(os.getpid, workers=[worker])[worker]
        os.kill(pid, signal.SIGKILL)
        killed.update(worker=worker, pid=pid, key=str(keys[0]))

    results = run_distributed(cases, "local:2", keep_images=False, client=client, progress=kill_one)
    assert killed, "no case was in flight to kill"
    with pytest.raises(ProcessLookupError):
        os.kill(killed["pid"], 0)  # that worker process is gone
    victim = int(killed["key"].rsplit("-", 1)[1])
    assert [r.id for r in results] == [c.id for c in cases]
    for i, (a, b) in enumerate(zip(sequential, results)):
        if i == victim and b.error is not None:
            assert "died" in b.error  # reported as an error, the run went on
        else:
            assert _strip(a) == _strip(b), a.id  # retried to the same result, or never touched
