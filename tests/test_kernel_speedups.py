"""The solver's speed-ups change no answer: the per-node nozzle cache returns the uncached nozzle's numbers
bit for bit; the background precompile compiles the signature the driver calls; first runs say what
they do on stderr; the right-hand side without Numba's reference counting gives the counted numbers."""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from expander_sim.api import run_case
from expander_sim.flow.nozzle import mass_flux
from expander_sim.fluids import get_fluid
from expander_sim.solver.explicit import integrate_cycle
from expander_sim.solver.kernel import DP_LINEAR, NC_N, _regular_flux
from expander_sim.solver.precompile import cycle_signature


@njit(cache=True)
def _cached(tab, p_up, s_up, p_down, group):
    """Kernel flux through the node cache; the cache is cleared every ``group`` samples, so that each
    upstream state is reused for several downstream pressures (the cache hits)."""
    out = np.empty(p_down.shape[0])
    nodes = np.full((1, NC_N), np.nan)
    for k in range(p_down.shape[0]):
        if k % group == 0:
            nodes[0, :] = np.nan
        out[k] = _regular_flux(tab, nodes, 0, p_up[k], s_up[k], p_down[k])
    return out


@njit(cache=True)
def _reference(tab, p_up, s_up, p_down):
    """The uncached flux as the kernel computed it before the cache: nozzle.mass_flux with the tail."""
    out = np.empty(p_down.shape[0])
    for k in range(p_down.shape[0]):
        r = 1.0 - p_down[k] / p_up[k]
        scale = 1.0
        pd = p_down[k]
        if r < DP_LINEAR:
            scale = r / DP_LINEAR
            pd = p_up[k] * (1.0 - DP_LINEAR)
        out[k] = scale * mass_flux(tab, p_up[k], 0.0, s_up[k], pd)
    return out


def _samples(fl, T_up, group, rng):
    """Upstream states (repeated ``group`` times) and downstream pressures from choked to the linear tail
    and to reverse (p_down >= p_up gives zero)."""
    n = 200
    p0 = np.repeat(rng.uniform(2e5, 30e5, n), group)
    s0 = np.asarray(fl.state_pT(p0, np.full_like(p0, T_up))["s"], float)
    ratio = np.concatenate([rng.uniform(0.05, 0.5, n * group // 4), rng.uniform(0.6, 0.99, n * group // 4),
                            1.0 - rng.uniform(0.0, 2.0 * DP_LINEAR, n * group // 4),
                            rng.uniform(1.0, 1.01, n * group - 3 * (n * group // 4))])
    rng.shuffle(ratio)
    return p0, s0, p0 * ratio


def test_node_cache_is_bit_identical_to_the_nozzle():
    rng = np.random.default_rng(12)
    for name, T_up in (("nitrogen", 320.0), ("steam", 560.0)):
        fl = get_fluid(name)
        for group in (1, 4):
            p0, s0, pb = _samples(fl, T_up, group, rng)
            got = _cached(fl.table, p0, s0, pb, group)
            want = _reference(fl.table, p0, s0, pb)
            assert np.array_equal(got, want), (name, group, np.max(np.abs(got - want)))
            assert np.count_nonzero(want) > len(want) // 2  # the comparison is not over zeros


def test_precompile_signature_is_the_drivers_call():
    run_case(geometry="pdsim_piston", fluid="nitrogen", p_supply=501325.0, T_supply=298.15,
             p_exhaust=50132.5, rpm=3600.0, losses="none")
    assert cycle_signature() in integrate_cycle.signatures


def test_table_build_says_what_it_does(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("EXPSIM_CACHE", str(tmp_path))
    get_fluid("nitrogen", n_grid=12, T_max=420.0)
    err = capsys.readouterr().err
    assert "building the Nitrogen property table" in err and "about" in err
    assert "built the Nitrogen property table in" in err
    get_fluid("nitrogen", n_grid=12, T_max=421.0 - 1.0)  # same table: from memory, nothing said
    assert "building" not in capsys.readouterr().err



def test_right_hand_side_kernels_run_without_reference_counting():
    # jit_options.NO_REFCOUNT: Numba's runtime switched off in every kernel called per right-hand side (half
    # of a one-chamber right-hand side was its reference counting)
    from expander_sim.jit_options import NO_REFCOUNT
    from expander_sim.losses import correlations, wall
    from expander_sim.solver import kernel, steps, stiff

    if "_nrt" not in NO_REFCOUNT:
        pytest.skip("this Numba has no _nrt option: the kernels are compiled with reference counting")
    for fn in (kernel.rhs, kernel.rhs_part, wall.convective_h, wall.saturation, correlations.poly_ln_p,
               steps._error_norm, stiff._lu_factor, stiff._lu_solve, stiff._w_solve):
        assert fn.targetoptions.get("_nrt") is False, fn.__name__


@pytest.mark.slow
def test_right_hand_side_without_reference_counting_gives_the_counted_numbers():
    # the same source compiled with Numba's runtime on (about 30 s of compilation): bit for bit the same
    from expander_sim.assemble import assemble, with_wall
    from expander_sim.solver import kernel
    from expander_sim.solver.state import N_COL, Layout

    case = assemble(geometry="uniflow", fluid="steam", p_supply=10e5, rpm=400.0)
    mach = with_wall(case, 400.0)
    n, k = case.sm.n_ch, mach.CA.shape[0]
    y = np.zeros(Layout(n, k).size)
    y[:3 * n] = case.y0[:3 * n]
    counted = njit(kernel.rhs_part.py_func)
    for theta in np.linspace(0.0, mach.cycle, 7):
        f_off, f_on = np.empty(y.size), np.empty(y.size)
        kernel.rhs_part(case.fluid.table, mach, theta, y, f_off, np.empty((n, N_COL)), np.empty(k),
                        kernel.new_node_cache(mach), -1, False)
        counted(case.fluid.table, mach, theta, y, f_on, np.empty((n, N_COL)), np.empty(k),
                kernel.new_node_cache(mach), -1, False)
        assert np.array_equal(f_off, f_on)


def test_memoised_wankel_grids_reach_the_kernels_as_writeable_arrays():
    # the Wankel's chamber grids are shared read-only through a memo (machine/builders/wankel.py); a read-only
    # array is another Numba type, and would compile every cycle kernel again for it (45 s on a fresh install)
    from expander_sim.assemble import assemble
    from expander_sim.solver.explicit import integrate_cycle as explicit
    from expander_sim.solver.stiff import integrate_cycle_stiff as stiff

    first = assemble(geometry="wankel", fluid="nitrogen", p_supply=10e5, rpm=600.0)
    again = assemble(geometry="wankel", fluid="nitrogen", p_supply=8e5, rpm=300.0)
    assert np.array_equal(first.sm.V, again.sm.V) and not again.sm.V.flags.writeable
    for a in (again.mach.V, again.mach.dV, again.mach.A_wall):
        assert a.flags.writeable and a.flags.c_contiguous
    run_case(geometry="wankel", fluid="nitrogen", p_supply=10e5, rpm=600.0)
    for dispatcher in (explicit, stiff):
        assert all("readonly" not in str(sig) for sig in dispatcher.signatures)
