"""``expsim sweep --scheduler`` on a real dask.distributed LocalCluster of two worker processes: the same
rows as one process, bit for bit (every column but the per-point wall time)."""
from __future__ import annotations

import csv
import os
from contextlib import contextmanager
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from expander_sim.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["sweep", "--geometry", "uniflow", "--inlet", "solenoid", "--fluid", "nitrogen", "--p", "10bar",
        "--rpm", "200,500,300,700"]


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in csv.DictReader(f)]


@contextmanager
def _local_cluster(**kw):
    # the workers import this checkout's expander_sim (they inherit the environment at start)
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = str(ROOT) + (os.pathsep + old if old else "")
    try:
        with distributed.LocalCluster(threads_per_worker=1, processes=True, dashboard_address=None, **kw) as c:
            yield c
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old


@pytest.fixture(scope="module")
def cluster():
    with _local_cluster(n_workers=2) as c:
        yield c


@pytest.mark.slow  # an end-to-end run (real processes or a full study)
def test_a_preloaded_worker_has_the_kernels_before_its_first_point(tmp_path, capsys):
    # before the module's shared cluster exists (two clusters at once fight over the dashboard port)
    local, remote = tmp_path / "local.csv", tmp_path / "dask.csv"
    assert main(ARGS + ["--jobs", "1", "--out", str(local)]) == 0
    # a lambda is sent by value (cloudpickle); a function of this test module would be sent by reference
    kernels_loaded = lambda: (  # noqa: E731
        "expander_sim.api" in __import__("sys").modules
        and bool(__import__("expander_sim.solver.stiff", fromlist=["x"]).integrate_cycle_stiff.overloads))
    with _local_cluster(n_workers=1, preload=["expander_sim.dask_worker"]) as c:
        with distributed.Client(c.scheduler_address) as client:
            loaded = client.run(kernels_loaded)
        assert list(loaded.values()) == [True]
        assert main(ARGS + ["--scheduler", c.scheduler_address, "--out", str(remote)]) == 0
    capsys.readouterr()
    assert _rows(remote) == _rows(local)


@pytest.mark.slow  # an end-to-end run (real processes or a full study)
def test_sweep_through_a_local_cluster_matches_one_process(cluster, tmp_path, capsys):
    local, remote = tmp_path / "local.csv", tmp_path / "dask.csv"
    assert main(ARGS + ["--jobs", "1", "--out", str(local)]) == 0
    assert main(ARGS + ["--scheduler", cluster.scheduler_address, "--out", str(remote)]) == 0
    capsys.readouterr()
    got, want = _rows(remote), _rows(local)
    assert [float(r["rpm"]) for r in got] == [200.0, 500.0, 300.0, 700.0]
    assert got == want
    # the points ran on the cluster's workers, not in this process
    with distributed.Client(cluster.scheduler_address) as client:
        loaded = client.run(lambda: "expander_sim.api" in __import__("sys").modules)
    assert len(loaded) == 2 and any(loaded.values())


@pytest.mark.slow  # an end-to-end run (real processes or a full study)
def test_an_unreachable_scheduler_is_an_input_error(capsys, monkeypatch):
    from expander_sim import executor
    monkeypatch.setattr(executor, "CONNECT_TIMEOUT_S", 1.0)   # nothing listens there: no need to wait 10 s
    rc = main(ARGS + ["--scheduler", "tcp://127.0.0.1:9", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "scheduler" in err


def _square_or_fail(x: int) -> int:
    if x == 77:
        raise ValueError("seventy-seven")
    return x * x


@pytest.mark.slow  # an end-to-end run (real processes or a full study)
def test_chunked_tasks_keep_the_order_and_the_error_position(cluster):
    from expander_sim.executor import Executor, dask_chunk

    n = 200
    assert dask_chunk(n, 2) > 1  # long enough that one task carries several calls
    with Executor(scheduler=cluster.scheduler_address) as ex:
        assert ex.map(_square_or_fail, range(70)) == [x * x for x in range(70)]
        got, done = [], {}
        with pytest.raises(ValueError, match="seventy-seven"):
            for r in ex.imap(_square_or_fail, range(n), on_done=done.__setitem__):
                got.append(r)
        assert got == [x * x for x in range(77)]  # every result before the failing call, in order
        assert all(done[i] == i * i for i in done) and 77 not in done


@pytest.mark.slow  # an end-to-end run (real processes or a full study)
def test_a_server_that_never_answers_and_a_tls_address_without_certificates_are_one_line(capsys, monkeypatch):
    """An outside CLI probe (twenty-first session): a port held by another service (it accepts, never answers
    dask's handshake) hung `sweep --scheduler` for minutes; tls:// and ucx:// ended in a TypeError."""
    import socket
    import time

    from expander_sim import executor
    monkeypatch.setattr(executor, "CONNECT_TIMEOUT_S", 1.0)
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)  # accepts connections (the kernel's backlog) and never says a word
    try:
        addr = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
        t0 = time.perf_counter()
        rc = main(ARGS + ["--scheduler", addr, "--quiet"])
        assert rc == 2 and time.perf_counter() - t0 < 30
        err = capsys.readouterr().err
        assert "scheduler" in err and err.count("\n") == 1
    finally:
        srv.close()
    for addr in ("tls://127.0.0.1:1", "ucx://127.0.0.1:1"):
        assert main(ARGS + ["--scheduler", addr, "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("expsim: error: scheduler:") and err.count("\n") == 1
