"""The executor layer: the same results in the same order whatever the job count; worker errors arrive
intact; the jobs flag checked; the progress bar only on a terminal."""
from __future__ import annotations

import csv
import io

import pytest

from expander_sim.api import sweep
from expander_sim.cli import main
from expander_sim.errors import InputError
from expander_sim.executor import Executor, available_cores, check_jobs
from expander_sim.progress import Progress

# cheap points (uniflow on nitrogen, ~0.1 s each), deliberately not in speed order
CASES = [{"rpm": n} for n in (700.0, 200.0, 500.0, 300.0)]
COMMON = {"geometry": "uniflow", "inlet": "solenoid", "fluid": "nitrogen", "p_supply": 10e5}


def _comparable(r: dict) -> str:
    # repr keeps every bit of a float (and NaN equal to NaN); the wall time is the one input-free figure
    return repr(sorted((k, v) for k, v in r.items() if k != "wall_time_s"))


def test_process_pool_gives_the_serial_results_bit_for_bit_in_case_order():
    serial = list(sweep(CASES, jobs=1, **COMMON))
    pooled = list(sweep(CASES, jobs=2, **COMMON))
    assert [r["rpm"] for r in pooled] == [c["rpm"] for c in CASES]
    assert [_comparable(r) for r in pooled] == [_comparable(r) for r in serial]


def test_progress_callback_sees_every_point_once_as_it_finishes():
    seen = []
    list(sweep(CASES, jobs=2, progress=lambda i, r: seen.append((i, r["rpm"])), **COMMON))
    assert sorted(seen) == [(i, c["rpm"]) for i, c in enumerate(CASES)]


def test_an_input_error_in_a_worker_reaches_the_caller_with_its_field():
    cases = [{"rpm": 300.0}, {"rpm": 300.0, "p_supply": 900e5}]  # 900 bar: outside the nitrogen table
    with pytest.raises(InputError) as e:
        list(sweep(cases, jobs=2, **COMMON))
    assert e.value.field == "p"


def _square(x: int) -> int:
    return x * x


def test_one_executor_serves_many_maps_in_order():
    with Executor(jobs=2) as ex:
        assert ex.map(_square, range(7)) == [x * x for x in range(7)]
        assert ex.map(_square, [3, 1]) == [9, 1]


def _tables_in_memory(_x: int) -> list[str]:
    from expander_sim import fluids

    return sorted({key[0] for key in fluids._MEMORY})


def test_a_local_pool_starts_with_the_property_tables_it_was_told_about(monkeypatch):
    # built or loaded once by the caller before the workers fork: on a first run after install each
    # worker would otherwise build the same table from CoolProp at the same time
    from expander_sim import fluids

    monkeypatch.setattr(fluids, "_MEMORY", {})  # as in a fresh process: no table loaded yet
    with Executor(jobs=2, fluids=["nitrogen", "steam"]) as ex:
        seen = ex.map(_tables_in_memory, range(2))
    assert all({"Nitrogen", "Water"} <= set(s) for s in seen)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_bad_job_counts_are_input_errors(bad):
    with pytest.raises(InputError) as e:
        check_jobs(bad)
    assert e.value.field == "jobs"


def test_default_jobs_is_every_core():
    assert check_jobs(None) == available_cores() >= 1


def test_cli_jobs_zero_is_a_one_line_error(capsys):
    rc = main(["sweep", "--geometry", "uniflow", "--rpm", "300", "--jobs", "0"])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "jobs" in err


def test_cli_jobs_and_scheduler_together_is_a_one_line_error(capsys):
    rc = main(["sweep", "--geometry", "uniflow", "--rpm", "300", "--jobs", "2", "--scheduler", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "jobs" in err and "scheduler" in err


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_on_a_terminal_shows_count_and_is_silent_otherwise():
    tty, pipe = _Terminal(), io.StringIO()
    for stream in (tty, pipe):
        with Progress(3, "sweep", stream=stream) as bar:
            for _ in range(3):
                bar.update("x")
    assert "3/3" in tty.getvalue()
    assert pipe.getvalue() == ""
    quiet = _Terminal()
    with Progress(3, "sweep", quiet=True, stream=quiet) as bar:
        bar.update()
    assert quiet.getvalue() == ""


def test_cli_sweep_to_stdout_keeps_the_grid_order_on_two_workers(capsys):
    rc = main(["sweep", "--geometry", "uniflow", "--inlet", "solenoid", "--fluid", "nitrogen",
               "--rpm", "700,200,500", "--jobs", "2"])
    out = capsys.readouterr().out
    assert rc == 0
    rows = list(csv.DictReader(io.StringIO(out)))
    assert [float(r["rpm"]) for r in rows] == [700.0, 200.0, 500.0]


def test_rerunning_a_finished_sweep_leaves_its_file_as_it_was(tmp_path, capsys):
    out = tmp_path / "s.csv"
    args = ["sweep", "--geometry", "uniflow", "--inlet", "solenoid", "--fluid", "nitrogen",
            "--rpm", "300,200", "--out", str(out)]
    assert main(args) == 0
    first = out.read_bytes()
    assert main(args) == 0
    assert out.read_bytes() == first  # nothing rerun, nothing appended
    assert main(args[:-4] + ["--rpm", "300,200,400", "--out", str(out)]) == 0  # one new point only
    lines = out.read_text().splitlines()
    assert lines[1:3] == first.decode().splitlines()[1:3] and len(lines) == 4


def test_dask_tasks_carry_one_call_while_calls_are_few_and_at_most_the_cap():
    from expander_sim.executor import DASK_CHUNK_MAX, DASK_TASKS_PER_WORKER, dask_chunk

    assert dask_chunk(10, 2) == 1 and dask_chunk(0, 0) == 1  # calibration's evaluations, a short sweep
    assert dask_chunk(1000, 0) == 1  # no worker joined yet: how many will is unknown
    assert dask_chunk(2 * DASK_TASKS_PER_WORKER * 3, 2) == 3
    assert dask_chunk(10**6, 2) == DASK_CHUNK_MAX
    for n, w in ((40, 2), (400, 2), (5000, 16)):  # every worker still gets many tasks
        k = dask_chunk(n, w)
        assert k == 1 or -(-n // k) >= w * DASK_TASKS_PER_WORKER
