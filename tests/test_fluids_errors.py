"""Bad input: unknown fluid, states outside the table -> InputError with a one-line message; kernels
clamp with status 1 and never return NaN."""
from __future__ import annotations

import math

import numpy as np
import pytest

from expander_sim.errors import InputError
from expander_sim.fluids import get_fluid
from expander_sim.fluids.kernels import props_p_s, props_rho_u
from expander_sim.flow.nozzle import mass_flux


def _one_line(e: Exception) -> str:
    msg = str(e)
    assert "\n" not in msg and msg
    return msg


def test_unknown_fluid():
    with pytest.raises(InputError) as ei:
        get_fluid("unobtainium")
    msg = _one_line(ei.value)
    assert ei.value.field == "fluid" and "unobtainium" in msg and "nitrogen" in msg


def test_aliases_and_case():
    assert get_fluid("STEAM").name == "Water"
    assert get_fluid("water") is get_fluid("Water")
    assert get_fluid("N2").name == "Nitrogen"
    assert get_fluid("nitrogen").name == "Nitrogen"


def test_bad_ranges():
    with pytest.raises(InputError) as ei:
        get_fluid("steam", p_maximum=1e6)
    _one_line(ei.value)
    with pytest.raises(InputError):
        get_fluid("steam", p_min=-1.0)
    with pytest.raises(InputError):
        get_fluid("steam", T_max=float("nan"))


def test_ranges_beyond_the_equation_of_state_are_refused_before_a_build(tmp_path, monkeypatch):
    """CoolProp extrapolates past its equation of state's range instead of failing: a table to 1e12 Pa was built."""
    monkeypatch.setenv("EXPSIM_CACHE", str(tmp_path))
    for kw, field in ((dict(p_max=1e12), "p_max"), (dict(T_max=5000.0), "T_max")):
        with pytest.raises(InputError) as ei:
            get_fluid("nitrogen", n_grid=8, **kw)
        assert ei.value.field == field
        _one_line(ei.value)
    assert not list(tmp_path.rglob("*.npz"))


def test_the_scalar_helpers_take_one_finite_number():
    import numpy as np

    w = get_fluid("steam")
    for bad in (float("nan"), True, None, "1e5", np.array([1e5, 2e5]), 10**400, complex(1e5, 0)):
        for f in (w.s_range, w.T_single_phase_min):
            with pytest.raises(InputError) as ei:
                f(bad)
            assert ei.value.field == "p"
    assert w.s_range(np.float64(1e5)) == w.s_range(1e5)
    with pytest.raises(InputError):  # an empty array, on a blend without a tabulated dome
        get_fluid("R404A").state_px([], [])


@pytest.mark.parametrize("name", ["steam", "nitrogen"])
def test_state_outside_table(name):
    fl = get_fluid(name)
    st = fl.state_pT(5e5, 480.0)
    rho, u = float(st["rho"]), float(st["u"])
    fl.pTx(rho, u)  # inside: no error
    for r, uu in [(rho * 1e4, u), (rho * 1e-3, u), (rho, u + 5e6), (rho, -5e6), (math.nan, u)]:
        with pytest.raises(InputError) as ei:
            fl.pTx(np.array([rho, r]), np.array([u, uu]))
        msg = _one_line(ei.value)
        assert "rho" in msg and "kg/m3" in msg
    with pytest.raises(InputError):
        fl.state_pT(5e5, 1.0e4)       # above T_max
    with pytest.raises(InputError):
        fl.state_pT(1e3, 480.0)       # below p_min
    with pytest.raises(InputError):
        fl.state_px(1e9, 0.5)
    with pytest.raises(InputError):
        fl.T_sat(1.0)


def test_wet_state_is_not_single_phase():
    w = get_fluid("steam")
    with pytest.raises(InputError):
        w.state_pT(10e5, 400.0)       # liquid/wet at 10 bar (T_sat = 453 K)


@pytest.mark.parametrize("name", ["steam", "nitrogen"])
def test_kernels_clamp_never_nan(name):
    tab = get_fluid(name).table
    bad = [(1e-9, 1e5), (1e6, 1e5), (1.0, -1e9), (1.0, 1e12), (math.nan, 1e5), (1.0, math.nan),
           (math.inf, math.inf), (-1.0, 1e5), (0.0, 0.0)]
    for rho, u in bad:
        out = props_rho_u(tab, rho, u)
        assert out[-1] == 1
        assert all(np.isfinite(out[:-1])), (rho, u, out)
    for p, s in [(1.0, 5e3), (1e12, 5e3), (5e5, -1e9), (5e5, 1e9), (math.nan, math.nan), (-1.0, 0.0)]:
        rho, h, st = props_p_s(tab, p, s)
        assert st == 1 and np.isfinite(rho) and np.isfinite(h) and rho > 0
    for args in [(1e5, 0.0, 7e3, 5e4), (1e12, 0.0, 1e9, 1.0), (math.nan, 0.0, 7e3, 1e5), (1e5, 0.0, 7e3, math.nan)]:
        G = mass_flux(tab, *args)
        assert np.isfinite(G) and G >= 0.0


def test_a_fluid_without_transport_data_is_an_input_error_for_the_heat_model():
    """Found by the full fuzz: MD4M (a siloxane) has no CoolProp viscosity model, and the Annand/Wankel wall
    heat fit raised numpy's 'expected non-empty vector for x'. Now one line naming the fluid and the ways out."""
    from expander_sim.errors import InputError
    from expander_sim.fluids.transport import transport_fit

    with pytest.raises(InputError, match=r"fluid: 'MD4M' is not allowed; expected a fluid with CoolProp transport"):
        transport_fit("MD4M")


def test_input_error_crosses_a_process_boundary():
    """Raised in a worker (a plain process pool, a dask worker) it must come back as itself, not break the pool."""
    import pickle

    e = InputError("geometry.solenoid_feed_d_mm", 0.1, "0.8 .. 6")
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is InputError
    assert (back.field, back.value, back.allowed) == (e.field, e.value, e.allowed)
    assert str(back) == str(e)


def test_h_pT_is_state_pT_enthalpy_and_refuses_what_state_pT_refuses():
    import numpy as np
    import pytest

    from expander_sim.errors import InputError
    from expander_sim.fluids import get_fluid

    for name, states in (("steam", [(1.2e5, 400.0), (10e5, 520.0)]), ("nitrogen", [(1e5, 300.0), (15e5, 250.0)])):
        fl = get_fluid(name)
        for p, T in states:
            assert fl.h_pT(p, T) == float(np.asarray(fl.state_pT(p, T)["h"]))
    with pytest.raises(InputError, match=r"state \(p, T\)"):
        get_fluid("steam").h_pT(10e5, 400.0)  # liquid at 10 bar


def test_every_alias_is_one_coolprop_itself_accepts_and_fragments_are_refused():
    # the alias table came from CoolProp's comma-separated alias strings; names with commas in them left pieces
    # ("1" for 1,2-dichloroethane, "3", "4", "cis-1") that ran unrelated fluids (--fluid 3: R1233zd(E))
    import CoolProp.CoolProp as CP
    import pytest

    from expander_sim.errors import InputError
    from expander_sim.fluids import resolve_name
    from expander_sim.fluids.names import COOLPROP_ALIASES

    installed = set(CP.get_global_param_string("FluidsList").split(","))
    for alias, name in COOLPROP_ALIASES.items():
        if name not in installed:  # a fluid of a newer CoolProp than this one (R1132a: 8.1)
            continue
        raw = CP.get_fluid_param_string(name, "aliases").split(",")
        # CoolProp's own spelling of the alias: one item of its list, or several joined (a name with commas)
        forms = [",".join(raw[i:j]).strip() for i in range(len(raw)) for j in range(i + 1, min(i + 6, len(raw)) + 1)]
        accepted = []
        for f in (f for f in forms + [alias, alias.upper()] if f.lower() == alias):
            try:
                accepted.append(CP.get_fluid_param_string(f, "name"))
            except ValueError:
                pass
        assert name in accepted, (alias, name)
    assert resolve_name("1,2-Dichloroethane") == "Dichloroethane" and resolve_name("C2H6") == "Ethane"
    for piece in ("1", "3", "4", "cis-1", "2-dichloroethane"):
        with pytest.raises(InputError, match="fluid"):
            resolve_name(piece)


def test_fluid_methods_refuse_what_is_not_a_real_number_or_does_not_broadcast():
    import numpy as np
    import pytest

    from expander_sim.errors import InputError
    from expander_sim.fluids import get_fluid

    fl = get_fluid("steam")
    cases = [("pTx", (np.ones(3), np.ones(4)), "rho, u: 'shape"), ("pTx", ("abc", 2e6), "rho: 'abc'"),
             ("pTx", (True, 2e6), "rho: True"), ("state_px", (10e5, True), "x: True"),
             ("state_pT", ([1e5, 2e5], [400.0, 450.0, 500.0]), "p, T: 'shape"), ("T_sat", (1 + 2j,), "p: "),
             ("h_pT", (np.array([1e6, 2e6]), 500.0), "p, T: 'shape")]
    for method, args, start in cases:
        with pytest.raises(InputError) as e:
            getattr(fl, method)(*args)
        assert str(e.value).startswith(start) and "\n" not in str(e.value), (method, str(e.value))
    p, _, _ = fl.pTx(np.array([5.0, 4.0]), 2.5e6)  # a scalar broadcasts; ints and float32 are numbers
    assert p.shape == (2,) and fl.h_pT(np.float32(1e5), np.int64(400)) == fl.h_pT(1e5, 400.0)


@pytest.mark.parametrize("kw,field", [(dict(p_max=True), "p_max"), (dict(n_grid=7.9), "n_grid"),
                                      (dict(p_max="1e6"), "p_max")])
def test_table_ranges_refuse_bools_text_and_fractional_grids(kw, field):
    from expander_sim.errors import InputError
    from expander_sim.fluids import get_fluid

    with pytest.raises(InputError) as e:
        get_fluid("steam", **kw)
    assert e.value.field == field
