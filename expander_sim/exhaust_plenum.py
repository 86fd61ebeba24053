"""The exhaust reservoir's state for the gas a machine draws back from it: the mean state of what the machine let
out, settled with the cycles.

A chamber that opens to its exhaust below the exhaust pressure (an over-expanded cylinder at its port, a Wankel
chamber at low speed) draws gas back from the exhaust line before it pushes it out again. The gas there is what the
machine exhausted, well mixed in a plenum: its enthalpy is the mean of the gross flow out (the flow drawn back
returns it), at the exhaust pressure. It starts at the supply temperature (assemble.py, the chambers' own start)
and is moved to that mean after every cycle while the energy drawn back is off by more than :data:`TOL_FRACTION`
of the outflow's isentropic work; a machine that draws back less than :data:`BACKFLOW_MIN` of its outflow keeps
its start state, and runs the same cycles as without this.

The plenum's enthalpy h_p satisfies, per cycle, with M_out and H_out the net mass and enthalpy into the exhaust and
M_b the mass drawn back (``path_back``): (M_out + M_b) h_p = H_out + M_b h_p_before, the mean of the gross outflow
when the state drawn back was h_p_before (a fixed point at the settled cycle). The same is GT-POWER's and PDSim's
exhaust volume of finite size in the limit of a plenum large against the chamber.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .assemble import Case
from .errors import InputError
from .result import exhaust_state
from .solver.kernel import MachineArrays

#: the error of the energy drawn back, |h - h_before| M_b, as a fraction of the isentropic work of the gross outflow,
#: dh_s (M_out + M_b), below which a cycle keeps the plenum's state: each change is a new machine for the cycles to
#: settle on, and at 1e-4 (the cycles' own tolerance) a machine that draws back a hundredth of its outflow keeps a
#: plenum within 1 % of the drop of its settled state (uni-flow nitrogen, 10 bar, 300 rpm: 5 cycles, as without the
#: plenum, against 7 for a plenum within 1e-4 of the drop)
TOL_FRACTION = 1e-4
#: the share of the gross outflow drawn back below which the plenum keeps its start state: its effect on the
#: cycle grows with that share (the uni-flow on nitrogen at 10 bar and 200 rpm draws back 1.25 % and its indicated
#: torque moves by 0.05 %), and each update costs the cycles a settling (validate ~10 % slower with every machine's
#: plenum settled)
BACKFLOW_MIN = 0.02
#: the most updates of one solve: each costs the cycles a settling, and a plenum still moving after them is held
#: (the pdsim piston over-expanded from 5 bar to 1 atm settles after 12, the uni-flow on steam at 5 bar and 100 rpm
#: with no losses after 19)
MAX_UPDATES = 30
#: the exhaust reservoir's index among the case's reservoirs (assemble.py: supply, then exhaust)
EXHAUST = 1


class ExhaustPlenum:
    """After each cycle: the case's machine arrays with the exhaust reservoir at the mean state of the gross flow
    out (:meth:`update`), or None to keep them."""

    def __init__(self, case: Case):
        self.case = case
        self.tol = TOL_FRACTION * max(case.dh_s, 1e-300)  # [J/kg], per kg of gross outflow
        self.updates = 0

    def update(self, cycle: SimpleNamespace, mach: MachineArrays) -> MachineArrays | None:
        back = cycle.m_back_kg
        gross = cycle.m_out_kg + back
        if not (back > BACKFLOW_MIN * gross and gross > 0.0):
            return None  # (next to) nothing drawn back: the state is (next to) never read
        if back > cycle.m_out_kg or self.updates >= MAX_UPDATES:
            # a net flow smaller than what is drawn back has no mean state to hold (result.py says so: the exhaust
            # at the supply pressure, a machine pumping next to nothing): its mean chases the cycles' noise
            return None
        h_before = float(mach.res_h[EXHAUST])
        h = (cycle.H_out_J + back * h_before) / gross
        if not abs(h - h_before) * back > self.tol * gross:
            return None
        s = self._entropy(h)
        if s is None:
            return None  # no state of the table has it (a net flow tiny against the flows: result.py says so)
        self.updates += 1
        res_h, res_s = mach.res_h.copy(), mach.res_s.copy()
        res_h[EXHAUST], res_s[EXHAUST] = h, s
        return mach._replace(res_h=res_h, res_s=res_s)

    def _entropy(self, h: float) -> float | None:
        """Entropy [J/kg/K] of the state at the exhaust pressure with enthalpy ``h`` [J/kg] (wet or single-phase,
        as result.exhaust_state reads it), None outside the table."""
        fl, p = self.case.fluid, self.case.op.p_exhaust
        x, phase = exhaust_state(fl, p, h)
        try:
            if phase == "wet":
                return float(np.asarray(fl.state_px(p, x)["s"]))
            T = fl.T_ph(p, h) if phase != "none" else None
            return None if T is None else float(np.asarray(fl.state_pT(p, T)["s"]))
        except InputError:
            return None
