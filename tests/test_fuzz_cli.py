"""Property-based fuzz of ``expsim run`` and :func:`expander_sim.api.run_case` (issue 13, item 1).

Cases (tests/fuzz_cases.py): valid or near-valid operating points on every built-in machine (uniflow,
counterflow, wankel, pdsim_piston) and fluid (steam, nitrogen, air, R245fa, R134a, R1233zd(E), toluene,
ethanol, CO2), 1.5-25 bar, 50-3000 rpm, with random T / superheat / p-exhaust / losses / heat model /
wall temperature; hostile cases replace one field by a hostile value (NaN, inf, negative, zero, huge,
empty, wrong or missing units, unknown names). Each case runs in a forked worker with a wall-time limit.

The property: exit 0 with one JSON object whose figures are finite and ``converged`` true only when
mass_balance_rel and energy_balance_rel are within SolverSettings.tol_mass / tol_energy; or exit 2 with
one stderr line ``expsim: error: <field the user typed>: <value> is not allowed; expected <allowed>``; or
exit 3 with one ``expsim: solver error:`` line; never a traceback, a NaN or a hang.

Runs:
  python -m pytest -q tests/test_fuzz_cli.py          # fast subset, derandomized (~40 CLI + 6 random
                                                      # user machines + 12 API cases)
  python -m pytest -q -m fuzz tests/test_fuzz_cli.py  # full: 8,000 hostile + 2,000 valid CLI cases,
                                                      # 500 random user machines and 1,000 API cases,
                                                      # random (about 11 min here, 2 cores)
Failure classes that are known and owned elsewhere (KNOWN) are reported but tolerated by the fuzz; each
is pinned by an xfail(strict=True) test below, so fixing one turns its test into an XPASS failure: then
delete the xfail marker and its KNOWN entry. KNOWN is empty now: the converged/residual, reversed-flow
and --open/--close classes are fixed and pinned below. Random broken machine TOML files are fuzzed in
tests/test_machine_schema.py.
"""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fuzz_cases as F
from expander_sim.api import run_case
from expander_sim.errors import SolverError

#: known failure class -> who fixes it; empty since issue 13 items 3 and 5 (converged judged on the
#: reported cycle, reversed net flow reported with exhaust_note, --open/--close named by their flags)
KNOWN: dict[str, str] = {}


def _report(found: dict) -> str:
    exits = found.pop("_exits")
    lines = [f"exit codes: {exits}"]
    for k, (n, cmd, err) in sorted(found.items(), key=lambda kv: -kv[1][0]):
        tail = err.strip().splitlines()[-1] if err.strip() else ""
        lines.append(f"[{n}] {k}{' (KNOWN)' if k in KNOWN else ''}\n    {cmd}\n    {tail}")
    return "\n".join(lines)


def _fuzz(strategy, n: int, timeout: float, derandomize: bool) -> None:
    found = F.run_fuzz(strategy, n, timeout, derandomize)
    report = _report(found)
    print("\n" + report)
    new = sorted(set(found) - set(KNOWN))
    assert not new, report


def test_fuzz_fast_hostile():
    _fuzz(F.hostile_case(), 30, timeout=60.0, derandomize=True)


def test_fuzz_fast_valid():
    _fuzz(F.valid_case(), 8, timeout=120.0, derandomize=True)


@pytest.mark.fuzz
@pytest.mark.slow
def test_fuzz_full_hostile():
    _fuzz(F.hostile_case(), 8000, timeout=60.0, derandomize=False)


@pytest.mark.fuzz
@pytest.mark.slow
def test_fuzz_full_valid():
    _fuzz(F.valid_case(), 2000, timeout=180.0, derandomize=False)


# ---------------- random user machines ----------------
def _fuzz_user_machines(n: int, derandomize: bool, tmp_path) -> None:
    """``expsim run`` on random valid user machine files (fuzz_cases.user_machine: 1-3 chambers, every
    volume, wall and area law) at random operating points: the same property as the CLI fuzz."""
    box = F.Sandbox()
    found: dict = {}
    exits: dict = {}
    count = [0]

    @settings(max_examples=n, deadline=None, database=None, derandomize=derandomize,
              suppress_health_check=list(HealthCheck), phases=("generate",))
    @given(F.user_machine(), F.valid_case())
    def one(machine, case):
        count[0] += 1
        f = tmp_path / f"fuzzed{count[0]}.toml"  # a new file per case: nothing may be reused by path
        f.write_text(F.toml_text(machine))
        case = {**case, "geometry": str(f)}
        res = box.call(F._cli_in_process, F.argv(case), 120.0)
        rc = "timeout" if res == "timeout" else res[0]
        exits[rc] = exits.get(rc, 0) + 1
        bad = F.check_cli(case, res)
        if bad is None and res[0] == 2 and ".toml: " in res[2]:
            bad = "a valid generated machine file refused"
        if bad:
            found.setdefault(bad, [0, F.command(case), F.toml_text(machine), "" if res == "timeout" else res[2]])
            found[bad][0] += 1

    try:
        one()
    finally:
        box.close()
    print(f"\nexit codes: {exits}")
    assert not found, "\n".join(f"[{v[0]}] {k}\n    {v[1]}\n{v[2]}    {v[3]}" for k, v in found.items())


def test_fuzz_fast_user_machines(tmp_path):
    _fuzz_user_machines(6, derandomize=True, tmp_path=tmp_path)


@pytest.mark.fuzz
@pytest.mark.slow
def test_fuzz_full_user_machines(tmp_path):
    _fuzz_user_machines(500, derandomize=False, tmp_path=tmp_path)


# ---------------- the Python API ----------------
_NUM_HOSTILE = [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e308, 1e-308, "10bar", None, [1.0], True]
_API_FIELDS = {"p_supply": (1.5e5, 25e5), "rpm": (50.0, 3000.0), "T_supply": (250.0, 700.0),
               "superheat": (0.0, 60.0), "p_exhaust": (0.3e5, 8e5), "T_wall": (280.0, 550.0)}
_API_FLAGS = {"p_supply": "p", "rpm": "rpm", "T_supply": "T", "superheat": "superheat", "p_exhaust": "p-exhaust",
              "T_wall": "T-wall", "geometry": "geometry", "fluid": "fluid", "losses": "losses",
              "heat_model": "heat-model"}


@st.composite
def api_case(draw):
    kw = {"geometry": draw(st.sampled_from(F.MACHINES)), "fluid": draw(st.sampled_from(F.FLUIDS)),
          "p_supply": draw(st.floats(*_API_FIELDS["p_supply"])), "rpm": draw(st.floats(*_API_FIELDS["rpm"])),
          "losses": "none"}
    f = draw(st.sampled_from(list(_API_FIELDS) + ["fluid", "geometry", "losses", "heat_model"]))
    if f in _API_FIELDS:
        kw[f] = draw(st.sampled_from(_NUM_HOSTILE) | st.floats(*_API_FIELDS[f]))
    else:
        kw[f] = draw(st.sampled_from(["", "unobtainium", None, 3.0, "nan"]))
    return kw


def _check_api(kw, res) -> str | None:
    if res == "timeout":
        return "hang"
    kind, val = res
    if kind == "exception":
        return "uncaught " + F._norm(val.strip().splitlines()[-1], quoted=False)
    if kind == "input":
        field, msg = val
        flags = {_API_FLAGS.get(k, k) for k in kw} | {"p-exhaust", "heat-model", "T-wall", "T"}
        if "\n" in msg or field not in flags:
            return f"InputError names {field!r}"
    if kind == "ok":
        return F.check_record(val)
    return None


def _fuzz_api(n: int, derandomize: bool) -> None:
    box = F.Sandbox()
    found: dict = {}

    @settings(max_examples=n, deadline=None, database=None, derandomize=derandomize,
              suppress_health_check=list(HealthCheck), phases=("generate",))
    @given(api_case())
    def one(kw):
        bad = _check_api(kw, box.call(F._api_in_process, kw, 120.0))
        if bad:
            found.setdefault(bad, [0, repr(kw)])[0] += 1

    try:
        one()
    finally:
        box.close()
    new = {k: v for k, v in found.items() if k not in KNOWN}
    print("\n" + "\n".join(f"[{n}] {k}\n    run_case(**{kw})" for k, (n, kw) in found.items()))
    assert not new, new


def test_fuzz_fast_api():
    _fuzz_api(12, derandomize=True)


@pytest.mark.fuzz
@pytest.mark.slow
def test_fuzz_full_api():
    _fuzz_api(1000, derandomize=False)


# ---------------- pinned cases ----------------
def _cli(case: dict[str, str]):
    box = F.Sandbox()
    try:
        return box.call(F._cli_in_process, F.argv(case), 180.0)
    finally:
        box.close()


@pytest.mark.parametrize("case", [
    {"fluid": "R245fa", "p": "16.5bar"}, {"fluid": "R134a", "p": "10bar"}, {"fluid": "ethanol", "p": "10bar"},
    {"fluid": "R134a", "p": "10bar", "superheat": "10K", "losses": "none"},
])
def test_orc_fluids_run_without_T(case):
    """Issue 13: these were refused at 303 K; they run as saturated (or superheated) vapour."""
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 0, res


@pytest.mark.parametrize("case,field", [
    ({"fluid": "CO2", "p": "10bar", "p-exhaust": "1atm", "losses": "none"}, "p-exhaust"),
    ({"fluid": "R245fa", "p": "25bar"}, "p"),
    ({"fluid": "nitrogen", "p": "5bar", "superheat": "5K"}, "superheat"),
    ({"fluid": "toluene", "p": "5bar", "T": "100C"}, "T"),
])
def test_refused_in_user_terms(case, field):
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 2, res
    assert res[2].startswith(f"expsim: error: {field}: ")


@pytest.mark.parametrize("args", [["--p", "nanbar"], ["--fluid", "unobtainium"], ["--rpm=-5"]])
def test_no_traceback_escapes_a_real_process(args):
    p = subprocess.run([sys.executable, "-m", "expander_sim.cli", "run", *args], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_wankel_heat_model_on_a_piston_is_an_input_error():
    case = {"geometry": "uniflow", "fluid": "steam", "p": "10bar", "heat-model": "wankel"}
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 2
    assert res[2].startswith("expsim: error: heat-model: 'wankel'") and "needs a Wankel machine" in res[2]


def test_pdsim_piston_with_wall_heat_runs():
    # a user machine without [info] bore_mm defaults to the volume-based Adair model
    case = {"geometry": "pdsim_piston", "fluid": "steam", "p": "1.5bar", "rpm": "50", "losses": "all"}
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] in (0, 3), res


def test_converged_means_balanced_on_a_slow_air_case():
    case = {"geometry": "uniflow", "fluid": "air", "p": "1.5bar", "rpm": "50", "losses": "all", "T-wall": "280K"}
    assert F.check_cli(case, _cli(case)) is None


def test_reversed_net_flow_is_reported_honestly():
    """At 1.5 bar and 50 rpm the uniflow recompresses the gas it draws back from the exhaust above the
    supply pressure: a net flow into the supply (a compressor). Exit 0, the exhaust state None with the
    reason (once NaN in the JSON), and the warning on stderr."""
    case = {"geometry": "uniflow", "fluid": "nitrogen", "p": "1.5bar", "rpm": "50", "losses": "none"}
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 0, res
    r = json.loads(res[1])
    assert r["mass_per_cycle_kg"] < 0 and r["h_exhaust_J_kg"] is None and r["exhaust_phase"] == "reversed"
    assert r["exhaust_note"].startswith("net flow reversed") and f"expsim: warning: {r['exhaust_note']}" in res[2]


def test_no_net_flow_is_not_converged_and_has_no_exhaust_state():
    """Found by the fuzz: an inlet commanded open for a pulse shorter than the valve's 6-9 ms opening delay,
    with a drop-out too short to make up for it, never lifts; nothing flows, so there is no exhaust state
    and nothing to call converged. (A valve whose drop-out delay is set by calibration: pinned here with
    the valve's own parameters, so the case stays a no-flow case whatever the calibration.)"""
    from expander_sim.api import run_case

    r = run_case(geometry="uniflow", fluid="R1233zd(E)", p_supply=1.5e5, rpm=1381.0, T_supply=327.8,
                 losses="friction", open_deg=0.0, close_deg=5.0,
                 params={"solenoid_k_close_delay": 0.3, "solenoid_tau_coil_ms": 0.0})
    assert r.converged is False and "no net mass flow" in r.convergence_reason
    assert r.h_exhaust_J_kg is None and r.exhaust_note.startswith("no net flow into the exhaust")


@pytest.mark.parametrize("flag", ["open", "close"])
def test_valve_timing_overflow_has_a_finite_range(flag):
    """Found by the fuzz: 1e400 parses as inf, and the range it was refused against read [-inf, inf]. Since the
    twentieth session the parser itself refuses a value that overflows, echoing what was typed."""
    case = {"geometry": "uniflow", "fluid": "air", "p": "190kPa", "rpm": "3000", flag: "1e400"}
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 2, res
    assert res[2].startswith(f"expsim: error: {flag}: '1e400' is not allowed; expected a finite number with a unit")


@pytest.mark.parametrize("flag", ["open", "close"])
def test_valve_timing_refused_by_the_flag_typed(flag):
    case = {"geometry": "uniflow", "fluid": "steam", "p": "5bar", flag: "400", "losses": "none"}
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 2, res
    assert res[2].startswith(f"expsim: error: {flag}: 400.0 is not allowed; expected [-360, 360] crank deg")


ISSUE_FLUIDS = ["R245fa", "R134a", "R1233zd(E)", "toluene", "ethanol", "CO2", "air"]
_NOT_YET = {("CO2", "pdsim_piston"): "physics, not a bug: the pdsim_piston's fixed expansion (suction cut off "
            "by 45 deg, discharge opening at 180 deg: a volume ratio of 3.9, more with the throttled filling) "
            "expands saturated CO2 from the default 10 bar to its triple point (5.18 bar; the table ends at "
            "5.44 bar), where it would freeze: exit 3 naming the lower end (test_co2_over_expansion_*)"}


@pytest.mark.parametrize("fluid,machine", [
    pytest.param(f, m, marks=[pytest.mark.xfail(strict=True, reason=_NOT_YET[(f, m)])] if (f, m) in _NOT_YET else [])
    for f in ISSUE_FLUIDS for m in F.MACHINES])
def test_issue_fluids_run_on_every_machine_with_defaults(fluid, machine):
    """Issue 13: finite results with default supply state and exhaust (losses off: the loss models are
    being rewritten; their failures are the KNOWN classes above)."""
    case = {"geometry": machine, "fluid": fluid, "losses": "none"}
    res = _cli(case)
    bad = F.check_cli(case, res)
    assert res != "timeout" and res[0] == 0 and (bad is None or bad in KNOWN), (bad, res)


def test_co2_over_expansion_names_the_lower_end_of_the_table():
    """CO2 at 30 bar on the pdsim_piston at 600 rpm: the throttled filling (25.7 bar at cut-off) expands to
    5.44 bar by 165-170 deg, the table's floor just above the triple point; the message once named only
    the peak pressure (35 bar), which is inside the table."""
    case = {"geometry": "pdsim_piston", "fluid": "CO2", "p": "30bar", "p-exhaust": "15bar", "rpm": "600",
            "losses": "none"}
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 3, res
    err = res[2]
    assert re.search(r"last seen at 1[5-7]\d\.\d shaft deg: 5\.4\d*-5\.4", err), err
    assert "falls below the table's lowest pressure" in err, err


@pytest.mark.parametrize("p,rpm", [("40bar", "600"), ("30bar", "100")])
def test_co2_runs_on_the_pdsim_piston_when_it_fills_enough(p, rpm):
    """A fuller filling (higher supply pressure, or a slower shaft) keeps the expansion above the triple point."""
    case = {"geometry": "pdsim_piston", "fluid": "CO2", "p": p, "p-exhaust": "15bar", "rpm": rpm, "losses": "none"}
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 0, res
    assert json.loads(res[1])["converged"] is True


def test_a_chamber_emptied_fast_by_condensation_names_the_low_pressure():
    """1.5 bar steam on a 280 K wall at 20 rpm: the uni-flow's chamber empties by condensation so fast that
    its last recorded state (0.35 bar, 0.1 deg before it leaves the table at 0.24 bar) lies well inside the
    table; the message names the low pressure (judged on the last step's trend) instead of 'check the
    operating point'."""
    with pytest.raises(SolverError) as e:
        run_case("uniflow", "steam", 1.5e5, 20.0, T_wall=280.0)
    assert "falls below the table's lowest pressure" in str(e.value), str(e.value)


def test_a_chamber_filled_with_liquid_says_so():
    """1.5 bar steam on a 280 K wall at 30 rpm, condensing at 4.5 kW/m2/K, condenses until the Wankel chamber
    holds liquid (quality ~1e-6), which the table does not hold: the message says so instead of 'check the
    limits'. (At 3 kW/m2/K it runs to its cyclic state since the twenty-third session's rotor flank, which
    takes no film, and its seals.)"""
    with pytest.raises(SolverError) as e:
        run_case("wankel", "steam", 1.5e5, 30.0, T_wall=280.0, params={"h_cond": 4500.0})
    assert "the chamber fills with liquid (quality " in str(e.value), str(e.value)


def test_co2_with_wall_heat_runs():
    """The transport fit once sampled CO2 at 5 bar from 200 K, below its triple point."""
    case = {"geometry": "wankel", "fluid": "CO2", "losses": "all"}
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 0, res


def test_tiny_rpm_is_an_input_error():
    case = {"geometry": "counterflow", "fluid": "nitrogen", "p": "14.8bar", "rpm": "1e-308", "losses": "none"}
    res = _cli(case)
    assert F.check_cli(case, res) is None and res[0] == 2 and res[2].startswith("expsim: error: rpm: ")


@pytest.mark.parametrize("losses", [3.0, None])
def test_api_losses_of_the_wrong_type_is_an_input_error(losses):
    box = F.Sandbox()
    try:
        kind, _ = box.call(F._api_in_process, {"geometry": "wankel", "fluid": "air", "p_supply": 5e5,
                                                "losses": losses}, 120.0)
    finally:
        box.close()
    assert kind == "input"


def test_first_run_notices_are_not_part_of_the_answer():
    """A fresh cache's table build and kernel compile notices (issue 12) precede the answer on stderr; the
    property is judged on the rest (the full fuzz found them in front of one-line errors for rare fluids)."""
    case = {"geometry": "pdsim_piston", "fluid": "MD4M", "p": "2390kPa"}
    err_line = ("expsim: error: p: '23.9bar' is not allowed; expected 0.2 to 5.2 bar for MD4M (the range of its "
                "property table)\n")
    notices = ("expsim: building the MD4M property table from CoolProp (once per fluid and ranges, about 3 s; "
               "cached in /tmp/x)...\nexpsim: built the MD4M property table in 3 s\n")
    assert F.check_cli(case, (2, "", notices + err_line, None)) is None
    assert F.check_cli(case, (2, "", "expsim: something else\n" + err_line, None)) == "exit 2 with 2 stderr lines"
    solver = "expsim: solver error: chamber state left the fluid property table\n"
    assert F.check_cli(case, (3, "", "expsim: compiled the stiff cycle kernel in 61 s\n" + solver, None)) is None
