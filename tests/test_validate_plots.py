"""`expsim validate --plots DIR` writes the torque-against-speed plots and the p-V diagrams (it once read the
Result record as a dict and failed after the simulations)."""
from __future__ import annotations

import pytest

from expander_sim.cli import main


@pytest.mark.slow  # an end-to-end run (every uni-flow point with its interval runs)
def test_validate_plots_are_written(tmp_path, capsys):
    rc = main(["validate", "--plots", str(tmp_path), "--machine", "uniflow", "--quiet", "--jobs", "1"])
    assert rc == 0, capsys.readouterr().err
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert "torque_uniflow_solenoid_steam.png" in names
    assert any(n.startswith("diagram_uniflow_solenoid_steam_") for n in names)
    # a diagram for every series plotted: the injector's, at 15 bar only, was skipped silently (an outside probe)
    torque = {n[len("torque_"):-len(".png")] for n in names if n.startswith("torque_")}
    assert all(any(n.startswith(f"diagram_{t}_") for n in names) for t in torque), names
    assert all(p.stat().st_size > 1000 for p in tmp_path.glob("*.png"))
