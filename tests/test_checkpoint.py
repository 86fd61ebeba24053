"""``expsim validate --cross --checkpoint FILE``: finished refits kept on disk, reused only for the same inputs.

- a kept refit reads back equal to the computed one (floats bit for bit), and is not computed again;
- another budget, another fold or changed inputs (a data file) run the refit again;
- a line cut by a crash is dropped; a file that is not a checkpoint is refused in one line naming the flag;
- a real ``validate --cross`` process killed (SIGKILL) after its first refit, then rerun with the same file:
  the rerun takes that refit from the file, runs the other, and prints what the uninterrupted run prints.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from expander_sim.errors import InputError
from expander_sim.validation import checkpoint as cp

ROOT = Path(__file__).resolve().parents[1]
FIT = {"values": {"a": 0.1 + 0.2, "b": 1e-300, "c": -3.0000000000000004}, "how": "a test", "evaluations": 7,
       "stopped": "tolerance", "cost": 0.6549123456789012, "line_ua": None}


def test_kept_refit_is_read_back_equal_and_not_recomputed(tmp_path):
    path = tmp_path / "cp.jsonl"
    calls = []

    def compute():
        calls.append(1)
        return dict(FIT)

    c = cp.RefitCheckpoint(path, {"max_evals": 5})
    assert c.fit("fold A", compute) == FIT
    c.close()
    again = cp.RefitCheckpoint(path, {"max_evals": 5})
    got = again.fit("fold A", compute)
    assert got == FIT and all(got["values"][k] == FIT["values"][k] for k in FIT["values"])
    assert len(calls) == 1 and again.reused == 1 and again.run == 0
    # another fold, another budget: computed, and kept beside the first
    again.fit("fold B", compute)
    again.close()
    other = cp.RefitCheckpoint(path, {"max_evals": 6})
    other.fit("fold A", compute)
    other.close()
    assert len(calls) == 3
    assert len(path.read_text().splitlines()) == 3


def test_changed_inputs_run_the_refit_again(tmp_path, monkeypatch):
    path = tmp_path / "cp.jsonl"
    c = cp.RefitCheckpoint(path, {})
    c.fit("fold", lambda: FIT)
    c.close()
    monkeypatch.setattr(cp, "inputs_digest", lambda: "a data file changed")
    calls = []
    c = cp.RefitCheckpoint(path, {})
    c.fit("fold", lambda: calls.append(1) or FIT)
    c.close()
    assert calls == [1]


def test_inputs_digest_sees_the_data_files(tmp_path, monkeypatch):
    for d in ("geometries", "valves", "validation_data"):
        (tmp_path / d).mkdir()
    (tmp_path / "validation_data" / "torque.csv").write_text("a,b\n1,2\n")
    monkeypatch.setenv("EXPSIM_DATA", str(tmp_path))
    one = cp.inputs_digest()
    (tmp_path / "validation_data" / "torque.csv").write_text("a,b\n1,3\n")
    assert cp.inputs_digest() != one


def test_cut_line_dropped_and_foreign_file_refused(tmp_path):
    path = tmp_path / "cp.jsonl"
    c = cp.RefitCheckpoint(path, {})
    c.fit("fold", lambda: FIT)
    c.close()
    whole = path.read_text()
    path.write_text(whole + whole[: len(whole) // 2])  # a second line cut mid-write
    c = cp.RefitCheckpoint(path, {})
    assert c.reused == 0 and len(c.kept) == 1
    c.close()
    assert path.read_text() == whole
    table = tmp_path / "table.csv"
    table.write_text("rpm,torque\n300,0.5\n")
    with pytest.raises(InputError, match="checkpoint"):
        cp.RefitCheckpoint(table, {})


def _cmd(path: Path) -> list[str]:
    return [sys.executable, "-m", "expander_sim.cli", "validate", "--cross", "--machine", "uniflow", "--max-evals",
            "2", "--jobs", "2", "--json", "--checkpoint", str(path)]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
@pytest.mark.slow  # real processes: two joint refits of two evaluations and their series, three times
def test_sigkill_after_a_refit_then_rerun_resumes_with_the_same_answer(tmp_path):
    path = tmp_path / "cp.jsonl"
    # the uni-flow's two series: two joint refits, each leaving one out
    proc = subprocess.Popen(_cmd(path), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while (not path.exists() or not path.read_text().endswith("\n")) and proc.poll() is None \
            and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "validate ended before it could be killed: " + proc.stderr.read().decode()
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    lines = path.read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["fit"]["evaluations"] == 2

    resumed = subprocess.run(_cmd(path), env=_env(), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert "1 refit(s) taken from" in resumed.stderr and "1 run and kept there" in resumed.stderr
    fresh = subprocess.run(_cmd(tmp_path / "fresh.jsonl"), env=_env(), capture_output=True, text=True, timeout=600)
    assert fresh.returncode == 0, fresh.stderr
    assert resumed.stdout == fresh.stdout
    assert len(path.read_text().splitlines()) == 2


def test_checkpoint_without_cross_is_refused_in_one_line():
    r = subprocess.run([sys.executable, "-m", "expander_sim.cli", "validate", "--checkpoint", "x.jsonl"], env=_env(),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "checkpoint" in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1



def test_an_edited_refit_record_is_refused_not_reused(tmp_path):
    """A checkpoint line whose refit values were edited by hand ({} made the 'out-of-sample' torques the in-sample
    ones, a NaN printed bare NaN into --json) was reused, and "fit": null was a traceback (an outside probe): a
    record carries its own digest, and an edited one is refused naming its line."""
    import json

    path = tmp_path / "cp.jsonl"
    c = cp.RefitCheckpoint(path, {})
    c.fit("fold", lambda: dict(FIT))
    c.close()
    good = path.read_text()
    rec = json.loads(good)
    for edit in ({**rec["fit"], "values": {}}, {**rec["fit"], "evaluations": -5}, None):
        path.write_text(json.dumps({**rec, "fit": edit}) + "\n")
        with pytest.raises(InputError, match="line 1"):
            cp.RefitCheckpoint(path, {})
    # an older version's record (no digest) is not reused: its fold runs again
    path.write_text(json.dumps({k: v for k, v in rec.items() if k != "fit_sha256"}) + "\n")
    calls = []
    again = cp.RefitCheckpoint(path, {})
    again.fit("fold", lambda: calls.append(1) or dict(FIT))
    again.close()
    assert calls == [1]
