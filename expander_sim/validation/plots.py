"""PNG plots of the validation: torque against speed per series, simulated p-theta and p-V diagrams."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from ..figures import pyplot, save
from . import data
from .compare import simulate

# speeds at which the thesis shows pressure diagrams (Figures 4-6, 4-8, 4-12, 4-14, 4-18, 4-20; App. G: 300)
DIAGRAM_RPM = {"uniflow": 300, "counterflow": 300, "wankel": 300}


def write_plots(records: list[dict], out_dir: str, spec_for: Callable | None = None) -> list[Path]:
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    keys = sorted({(r["machine"], r["inlet"], r["fluid"]) for r in records})
    for machine, inlet, fluid in keys:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for p_bar, mk in ((10.0, "o"), (15.0, "s")):
            rs = sorted([r for r in records if (r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"])
                         == (machine, inlet, fluid, p_bar)], key=lambda r: r["rpm"])
            if not rs:
                continue
            rpm = [r["rpm"] for r in rs]
            meas = [np.nan if r["torque_measured_Nm"] is None else r["torque_measured_Nm"] for r in rs]
            sim = [np.nan if r["torque_sim_Nm"] is None else r["torque_sim_Nm"] for r in rs]
            gt = [np.nan if r["torque_gt_Nm"] is None else r["torque_gt_Nm"] for r in rs]
            pv = [np.nan if r.get("torque_pv_Nm") is None else r["torque_pv_Nm"] for r in rs]
            lab = f"{p_bar:g} bar"
            if not np.all(np.isnan(meas)):
                ax.plot(rpm, meas, "k" + mk, label=f"measured {lab}")
            if not np.all(np.isnan(pv)):  # the thesis's indicated torque from its own pressure trace
                ax.plot(rpm, pv, "x", color="0.45", label=f"thesis p-V {lab}")
            ax.plot(rpm, sim, "C0-" + mk, mfc="none",
                    label=f"expsim {lab}" + (" (blind)" if np.all(np.isnan(meas)) else ""))
            if not np.all(np.isnan(gt)):
                ax.plot(rpm, gt, "C3--" + mk, mfc="none", label=f"GT-POWER {lab}")
        ax.set_xlabel("speed [rpm]")
        ax.set_ylabel("indicated torque [N m]")
        ax.set_title(f"{machine}, {inlet} inlet, {fluid}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        written.append(save(fig, out / f"torque_{machine}_{inlet}_{fluid}.png", 110))
    for machine, inlet, fluid in keys:
        # the 10 bar series, or where there is none the series' own pressure (the uni-flow injector's is at 15 bar
        # only: its diagram was skipped, silently)
        rows = data.load_torque(machine=machine, inlet=inlet, fluid=fluid)
        p_bar = 10.0 if any(r["p_supply_bar"] == 10.0 for r in rows) else min((r["p_supply_bar"] for r in rows),
                                                                             default=10.0)
        rows = [r for r in rows if r["p_supply_bar"] == p_bar]
        rpm = DIAGRAM_RPM.get(machine)
        row = next((r for r in rows if r["rpm"] == rpm), rows[0] if rows else None)
        if row is None:
            continue
        res = simulate(row, spec=spec_for(machine) if spec_for else None, traces=True)
        th = np.array(res.traces.theta_deg)
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        for i, ch in enumerate(res.traces.chambers):
            p = np.array(ch["p_Pa"]) / 1e5
            V = np.array(ch["V_m3"]) * 1e6
            a1.plot(th, p, label=f"chamber {i + 1}")
            a2.plot(V, p, label=f"chamber {i + 1}")
        a1.set_xlabel("shaft angle [deg]")
        a1.set_ylabel("pressure [bar]")
        a2.set_xlabel("volume [cm3]")
        a2.set_ylabel("pressure [bar]")
        for a in (a1, a2):
            a.grid(alpha=0.3)
        a1.legend(fontsize=8)
        measured = "withheld" if row["torque_measured_Nm"] is None else f"measured {row['torque_measured_Nm']}"
        fig.suptitle(f"expsim {machine}, {inlet}, {fluid} {p_bar:g} bar, {row['rpm']} rpm: "
                     f"T = {res.torque_indicated_Nm:.3f} N m ({measured})")
        written.append(save(fig, out / f"diagram_{machine}_{inlet}_{fluid}_{row['rpm']}rpm.png", 110))
    return written
