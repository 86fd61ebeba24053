"""The scalar calls Fluid.h_pT and Fluid.h_saturated give the numbers of the array methods they stand for
(state_pT; p_sat then state_px), bit for bit, and the same InputError outside the table."""
from __future__ import annotations

import numpy as np
import pytest

from expander_sim.errors import InputError
from expander_sim.fluids import get_fluid


def _outcome(f):
    try:
        return f()
    except InputError as e:
        return ("InputError", e.field)


@pytest.mark.parametrize("fluid", ["steam", "nitrogen"])
def test_h_pT_is_state_pT(fluid):
    fl = get_fluid(fluid)
    T_sat = float(np.asarray(fl.T_sat(1e5))) if fluid == "steam" else 80.0
    for p in (0.5e5, 1e5, 10e5, 1e12, -1.0):
        for T in (T_sat - 5.0, T_sat + 0.5, 453.0, 700.0, 5000.0, float("nan")):
            scalar = _outcome(lambda: fl.h_pT(p, T))
            array = _outcome(lambda: float(fl.state_pT(p, T)["h"]))
            assert scalar == array, (p, T, scalar, array)


@pytest.mark.parametrize("fluid", ["steam", "nitrogen"])
def test_h_saturated_is_state_px_at_p_sat(fluid):
    fl = get_fluid(fluid)
    t = fl.table
    temps = list(np.linspace(t.T_lo, t.T_dome, 7)) + [t.T_lo - 1.0, t.T_dome + 1.0, float("nan")]
    for T in map(float, temps):
        for x in (0.0, 0.37, 1.0, 1.5, -0.1):
            scalar = _outcome(lambda: fl.h_saturated(T, x))
            array = _outcome(lambda: float(np.asarray(fl.state_px(float(np.asarray(fl.p_sat(T))), x)["h"])))
            assert scalar == array, (T, x, scalar, array)


@pytest.mark.parametrize("fluid", ["steam", "nitrogen"])
def test_T_ph_inverts_h_pT_and_matches_coolprop(fluid):
    """Fluid.T_ph (the exhaust temperature's lookup) against CoolProp's T(p, h) and as the inverse of h_pT; None
    outside the table's single-phase states (wet, beyond T_max, a pressure outside it)."""
    from CoolProp.CoolProp import PropsSI

    fl = get_fluid(fluid)
    name = "Water" if fluid == "steam" else "Nitrogen"
    for p in (0.6e5, 1e5, 5e5, 10e5):
        T_lo = fl.T_single_phase_min(p)
        for T in (T_lo + 2.0, 0.5 * (T_lo + 700.0), 700.0):
            h = fl.h_pT(p, T)
            assert fl.T_ph(p, h) == pytest.approx(T, abs=1e-7)
            assert fl.T_ph(p, h) == pytest.approx(PropsSI("T", "P", p, "H", h, name), rel=1e-7)
        assert fl.T_ph(p, fl.h_pT(p, T_lo) - 1e3) is None  # below the dew line / coldest gas
        assert fl.T_ph(p, fl.h_pT(p, float(fl.limits["T_max"])) + 1e3) is None
    assert fl.T_ph(1e12, 3e6) is None
    with pytest.raises(InputError):
        fl.T_ph(float("nan"), 3e6)
