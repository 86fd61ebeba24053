"""Rewriting the machine and valve files a fit writes back (durable.replace_files): all of them or none,
never some new and others old (an outside CLI probe, twenty-first session: `calibrate --joint` with the valve
folder read-only rewrote the machine files and then failed on the first valve file)."""
from __future__ import annotations

import shutil

import pytest

from expander_sim.durable import replace_files, writable
from expander_sim.errors import InputError
from expander_sim.paths import data_root
from expander_sim.validation.calibrate import write_calibrated


def test_all_files_are_replaced_or_none(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text("old a\n")
    b.write_text("old b\n")
    replace_files({a: "new a\n", b: "new b\n"}, "calibrate")
    assert (a.read_text(), b.read_text()) == ("new a\n", "new b\n")
    bad = tmp_path / "sub"
    bad.mkdir()  # a directory where a file should be: it cannot be replaced
    with pytest.raises(InputError) as e:
        replace_files({a: "newer a\n", bad: "x", b: "newer b\n"}, "calibrate --joint")
    assert e.value.field == "calibrate --joint" and "\n" not in str(e.value)
    assert (a.read_text(), b.read_text()) == ("new a\n", "new b\n")  # neither touched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml", "b.toml", "sub"]  # no temporary left


def test_a_file_in_a_missing_directory_is_not_writable(tmp_path):
    with pytest.raises(InputError):
        writable("calibrate", tmp_path / "no" / "such.toml")
    f = tmp_path / "m.toml"
    f.write_text("")
    writable("calibrate", f)


def test_two_blocks_of_one_file_are_edited_in_turn_then_written_once(tmp_path):
    m = tmp_path / "uniflow.toml"
    shutil.copy(data_root() / "geometries" / "uniflow.toml", m)
    before = m.read_text()
    edits: dict = {}
    for inlet, v in (("solenoid", 1.25), ("injector", 2.5)):
        write_calibrated(m, inlet, {"machine": "uniflow", "writer": "test", "shared_from": "a test",
                                    "parameters": {"ring_gap_um": v}, "points": []}, edits)
    assert m.read_text() == before  # nothing written yet
    replace_files(edits, "calibrate")
    text = m.read_text()
    assert "ring_gap_um = 1.25" in text and "ring_gap_um = 2.5" in text


def test_a_target_that_refuses_its_rename_is_one_line(tmp_path, monkeypatch):
    """An immutable file (chattr +i) passes the access checks and refuses the rename: it was a PermissionError
    traceback after a whole validate run (an outside probe)."""
    import os

    from expander_sim import durable
    from expander_sim.errors import InputError

    f = tmp_path / "a.csv"
    f.write_text("old")

    def refuse(src, dst):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(InputError) as ei:
        durable.replace_files({f: "new"}, "write-known-misses")
    assert ei.value.field == "write-known-misses" and "Operation not permitted" in str(ei.value)
    assert f.read_text() == "old" and not list(tmp_path.glob(".a.csv.tmp-*"))
