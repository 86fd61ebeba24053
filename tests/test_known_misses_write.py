"""`expsim validate --machine X --write-known-misses` rewrote known_misses.csv with X's rows alone: every other
machine's listed miss and its hand-written cause was gone (an outside probe, twenty-first session)."""
from __future__ import annotations

import shutil

from expander_sim.paths import data_root
from expander_sim.validation import known_misses


def test_rows_of_machines_not_validated_are_kept_as_they_are(tmp_path, monkeypatch):
    src = data_root() / "validation_data" / "known_misses.csv"
    shutil.copy(src, tmp_path / "known_misses.csv")
    monkeypatch.setenv("EXPSIM_VALIDATION_DATA", str(tmp_path))
    before = src.read_text().splitlines()
    others = [line for line in before if ",counterflow," not in line and not line.startswith(("#", "quantity"))]
    assert others  # the uni-flow's and the Wankel's listed misses
    miss = {"machine": "counterflow", "inlet": "solenoid", "fluid": "steam", "p_supply_bar": 10.0, "rpm": 300,
            "error_sim": 0.5, "status": "measured"}
    assert known_misses.write_known_misses([miss], [], []) == len(others) + 1
    after = (tmp_path / "known_misses.csv").read_text().splitlines()
    assert all(line in after for line in others)  # verbatim, causes and all
    mine = [line for line in after if ",counterflow," in line]
    assert len(mine) == 1 and mine[0].startswith("torque,counterflow,solenoid,steam,10.0,300,50.00,")
