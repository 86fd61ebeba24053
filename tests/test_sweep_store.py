"""The sweep table on disk: rows keyed by their inputs, a cut last line repaired, no duplicates, and the
final rewrite in the sweep's order."""
from __future__ import annotations

import pytest

from expander_sim.errors import InputError
from expander_sim.sweep_store import KEY_COLUMN, SweepStore, case_key

COLS = ["rpm", "torque"]


def test_case_key_names_every_input_and_ignores_order_and_unset_ones():
    a = case_key({"rpm": 300.0, "fluid": "steam", "T_supply": None})
    assert a == case_key({"fluid": "steam", "rpm": 300.0})
    assert a != case_key({"fluid": "steam", "rpm": 300.0000000001})
    assert a != case_key({"fluid": "steam", "rpm": 300.0, "losses": "none"})


def test_rows_survive_reopening_and_are_not_duplicated(tmp_path):
    path = tmp_path / "t.csv"
    s = SweepStore(path, COLS)
    s.append("k1", {"rpm": "100", "torque": "1.5"})
    s.close()
    s = SweepStore(path, COLS)
    assert "k1" in s and "k2" not in s
    s.append("k1", {"rpm": "100", "torque": "9"})  # already there: ignored
    s.append("k2", {"rpm": "200", "torque": "2.5"})
    s.close()
    lines = path.read_text().splitlines()
    assert lines == [f"rpm,torque,{KEY_COLUMN}", "100,1.5,k1", "200,2.5,k2"]


def test_a_cut_last_line_is_dropped_on_resume(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text(f"rpm,torque,{KEY_COLUMN}\n100,1.5,k1\n200,2.")
    s = SweepStore(path, COLS)
    assert "k1" in s and len(s.rows) == 1
    s.append("k2", {"rpm": "200", "torque": "2.5"})
    s.close()
    assert path.read_text() == f"rpm,torque,{KEY_COLUMN}\n100,1.5,k1\n200,2.5,k2\n"


def test_a_cut_header_is_rewritten(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("rpm,tor")
    SweepStore(path, COLS).close()
    assert path.read_text() == f"rpm,torque,{KEY_COLUMN}\n"


def test_a_foreign_table_is_refused_not_overwritten(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(InputError) as e:
        SweepStore(path, COLS)
    assert e.value.field == "out"
    assert path.read_text() == "a,b\n1,2\n"


def test_finish_orders_rows_as_the_sweep_and_keeps_other_rows_first(tmp_path):
    path = tmp_path / "t.csv"
    s = SweepStore(path, COLS)
    for k in ("k3", "old", "k1", "k2"):
        s.append(k, {"rpm": k, "torque": "0"})
    s.finish(["k1", "k2", "k3"])
    keys = [ln.rsplit(",", 1)[1] for ln in path.read_text().splitlines()[1:]]
    assert keys == ["old", "k1", "k2", "k3"]
    assert not (tmp_path / ".t.csv.tmp").exists()


def _sweep_store(path):
    return SweepStore(path, ["rpm", "torque"])


def _refit_checkpoint(path):
    from expander_sim.validation.checkpoint import RefitCheckpoint

    return RefitCheckpoint(path, {})


@pytest.mark.parametrize("text", [b"my precious notes, no newline", b"line one\nline two, no newline",
                                  b"\xff\xfe\x00binary\n"])
@pytest.mark.parametrize("store,flag", [(_sweep_store, "out"), (_refit_checkpoint, "checkpoint")])
def test_a_file_of_someone_elses_is_refused_untouched(tmp_path, text, store, flag):
    """Both durable files (durable.AppendLog) check a file before they cut its last line: a foreign file is refused
    in one line naming the flag and never shortened, whatever its last line."""
    path = tmp_path / "notes.txt"
    path.write_bytes(text)
    with pytest.raises(InputError, match=flag):
        store(path)
    assert path.read_bytes() == text


def test_a_repeated_header_line_is_not_a_row(tmp_path):
    path = tmp_path / "t.csv"
    s = SweepStore(path, ["rpm", "torque"])
    s.append("k1", {"rpm": 300, "torque": 0.5})
    s.close()
    path.write_text(path.read_text() + "rpm,torque,case_key\n")
    s = SweepStore(path, ["rpm", "torque"])
    assert list(s.rows) == ["k1"]
    s.close()


@pytest.mark.parametrize("path", ["/dev/null", "/dev/zero", "/dev/full"])
def test_a_device_is_refused_before_it_is_read(path):
    # read as a table, /dev/zero never ends (a sweep with --out /dev/full filled the memory); /dev/null takes no fsync
    import os

    if not os.path.exists(path):
        pytest.skip(f"no {path} here")
    with pytest.raises(InputError, match="a regular file"):
        SweepStore(path, COLS)


def test_a_path_that_cannot_be_created_is_one_input_error(tmp_path):
    import os

    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # root writes anywhere: take a path no one can create instead
            target = "/proc/expsim_no_such_file.csv" if os.path.isdir("/proc/self") else None
            if target is None:
                pytest.skip("no unwritable directory here")
        else:
            target = locked / "t.csv"
        with pytest.raises(InputError, match="a file this user can write"):
            SweepStore(target, COLS)
    finally:
        locked.chmod(0o700)


@pytest.mark.parametrize("cell,words", [("nan", "not a finite number"), ("abc", "not a finite number"),
                                        ("1.5,extra", "not as many cells")])
def test_a_row_edited_into_something_a_sweep_never_writes_is_refused(tmp_path, cell, words):
    from expander_sim.cli import _sweep_row_problem

    cols = ["rpm", "torque_indicated_Nm", "converged"]
    K1, K2 = "fluid=nitrogen;rpm=100.0", "fluid=nitrogen;rpm=200.0"  # keys as a sweep writes them (cli.case_key)
    path = tmp_path / "t.csv"
    path.write_text(f"{','.join(cols)},{KEY_COLUMN}\n100,1.5,True,{K1}\n200,{cell},True,{K2}\n")
    with pytest.raises(InputError, match=f"line 3: .*{words}"):
        SweepStore(path, cols, _sweep_row_problem)
    path.write_text(f"{','.join(cols)},{KEY_COLUMN}\n100,1.5,banana,{K1}\n")
    with pytest.raises(InputError, match="line 2: converged 'banana'"):
        SweepStore(path, cols, _sweep_row_problem)
    path.write_text(f"{','.join(cols)},{KEY_COLUMN}\n100,1.5,True,{K1}\n200,True,{K2}\n")  # a cell deleted
    with pytest.raises(InputError, match="line 3: not as many cells"):
        SweepStore(path, cols, _sweep_row_problem)
    path.write_text(f"{','.join(cols)},{KEY_COLUMN}\n100,,False,{K1}\n")  # a failed point's row: no torque
    s = SweepStore(path, cols, _sweep_row_problem)
    assert K1 in s
    s.close()


def test_a_second_writer_of_the_same_table_is_refused_until_the_first_is_done(tmp_path):
    # two sweeps on one --out lost rows: each rewrote the file from its own rows at the end, and the other kept
    # appending to the file that rename had replaced. One writer at a time; a second is told so in one line
    path = tmp_path / "t.csv"
    first = SweepStore(path, COLS)
    with pytest.raises(InputError, match="no other expsim process is writing"):
        SweepStore(path, COLS)
    first.append("k1", {"rpm": "100", "torque": "1.5"})
    first.finish(["k1"])  # the rewrite is in place before the lock goes
    second = SweepStore(path, COLS)
    assert "k1" in second
    second.close()
    from expander_sim.validation.checkpoint import RefitCheckpoint

    ck = tmp_path / "refits.jsonl"
    held = RefitCheckpoint(ck, {"max_evals": 3})
    with pytest.raises(InputError, match="checkpoint: .*no other expsim process"):
        RefitCheckpoint(ck, {"max_evals": 3})
    held.close()
    RefitCheckpoint(ck, {"max_evals": 3}).close()


def test_a_table_that_fails_to_read_lets_go_of_its_lock_and_a_lockless_file_system_runs_unlocked(tmp_path,
                                                                                              monkeypatch):
    import errno
    import fcntl

    path = tmp_path / "t.csv"
    path.write_text(f"rpm,torque,{KEY_COLUMN}\n100,{'1' * 200_000},k1\n")  # past the csv module's cell limit
    for _ in range(2):  # the second open is refused for what the file holds, not for a lock left behind
        with pytest.raises(InputError, match="line 2"):
            SweepStore(path, COLS)
    path.write_text(f"rpm,torque,{KEY_COLUMN}\n100,1.5,k1\n")
    SweepStore(path, COLS).close()
    link = tmp_path / "link.csv"
    link.symlink_to(path)
    held = SweepStore(path, COLS)
    with pytest.raises(InputError, match="no other expsim process"):  # a symlink is the same table
        SweepStore(link, COLS)
    held.close()

    def no_locks(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_locks)  # NFS without its lock daemon: not "another writer"
    s = SweepStore(path, COLS)
    assert "k1" in s
    s.close()


def test_an_error_message_shows_a_huge_value_cut_short_in_one_line():
    e = InputError("rpm", 10**5000, "a speed")  # no repr at all for an int this long in Python 3.11
    assert str(e).startswith("rpm: <an int of about 5000 digits> is not allowed") and "\n" not in str(e)
    assert len(str(InputError("rpm", 10**400, "a speed"))) < 350


def test_a_row_whose_speed_or_pressure_was_edited_is_refused(tmp_path):
    """A row's rpm or p_supply_bar edited by hand kept the other point's numbers under the new name, and that
    point never ran again (an outside probe): the cells must be the point of the row's case_key."""
    from expander_sim.cli import _sweep_row_problem

    cols = ["p_supply_bar", "rpm", "torque_indicated_Nm", "converged"]
    path = tmp_path / "t.csv"
    key = "fluid=nitrogen;geometry=uniflow;p_supply=1000000.0;rpm=300.0"
    path.write_text(f"{','.join(cols)},{KEY_COLUMN}\n10,300,0.4,True,{key}\n")
    s = SweepStore(path, cols, _sweep_row_problem)  # as written: kept
    s.close()
    for row, col in (("10,350,0.4,True", "rpm 350"), ("15,300,0.4,True", "p_supply_bar 15")):
        path.write_text(f"{','.join(cols)},{KEY_COLUMN}\n{row},{key}\n")
        with pytest.raises(InputError, match=f"line 2: {col} is not the point of its case_key"):
            SweepStore(path, cols, _sweep_row_problem)
    # the cells as the sweep writes them (6 significant digits): 150 psi is 10.3421 bar, its own row kept
    key150 = "fluid=nitrogen;geometry=uniflow;p_supply=1034213.5939752541;rpm=123.4567"
    path.write_text(f"{','.join(cols)},{KEY_COLUMN}\n10.3421,123.457,0.4,True,{key150}\n")
    SweepStore(path, cols, _sweep_row_problem).close()
    # the fluid and the inlet too (the fluid as its CoolProp name)
    cols2 = ["inlet", "fluid", "rpm", "converged"]
    key2 = "fluid=steam;geometry=uniflow;inlet=solenoid;rpm=300.0"
    path.write_text(f"{','.join(cols2)},{KEY_COLUMN}\nsolenoid,Water,300,True,{key2}\n")
    SweepStore(path, cols2, _sweep_row_problem).close()
    for row, col in (("injector,Water,300,True", "inlet injector"), ("solenoid,Nitrogen,300,True", "fluid Nitrogen")):
        path.write_text(f"{','.join(cols2)},{KEY_COLUMN}\n{row},{key2}\n")
        with pytest.raises(InputError, match=f"line 2: {col} is not the point of its case_key"):
            SweepStore(path, cols2, _sweep_row_problem)


def test_a_sweep_at_an_odd_pressure_and_speed_resumes(tmp_path, capsys):
    """A table written at 150 psi and 123.4567 rpm (cells rounded to 6 digits) was refused on resume by the check
    of edited rows (an outside review): the rerun finishes it."""
    from expander_sim.cli import main

    out = tmp_path / "s.csv"
    argv = ["sweep", "--geometry", "uniflow", "--fluid", "nitrogen", "--p", "150psi", "--rpm", "123.4567",
            "--out", str(out), "--jobs", "1", "--quiet"]
    assert main(argv) == 0
    first = out.read_text()
    assert main(argv) == 0, capsys.readouterr().err
    assert out.read_text() == first
