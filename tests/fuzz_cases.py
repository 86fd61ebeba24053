"""Case generation, sandboxed execution and the property checked by the fuzz tests (tests/test_fuzz_cli.py).

A case is an ``expsim run`` argument list (or run_case keyword arguments) built from a valid operating
point with, in the hostile cases, one field replaced by a hostile value. Every case runs in a worker
process (forked, warm imports) with a wall-time limit, so a hang is reported instead of stalling the suite.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import multiprocessing as mp
import re
import traceback

from hypothesis import strategies as st

MACHINES = ["uniflow", "counterflow", "wankel", "pdsim_piston"]
FLUIDS = ["steam", "nitrogen", "air", "R245fa", "R134a", "R1233zd(E)", "toluene", "ethanol", "CO2"]
HEAT_MODELS = ["woschni", "annand", "adair", "wankel"]
LOSSES = ["heat", "condensation", "leakage", "friction"]

#: hostile text for any field: non-numbers, non-finite, negative, zero, huge, tiny, wrong or no units
HOSTILE_TEXT = ["", " ", "nan", "NaN", "inf", "-inf", "-5", "0", "1e308", "1e-300", "abc", "10 parsecs",
                "--", "1e400", "10bar", "600rpm", "180C", "5K", "1,2", "∞", "0x10", "10e", "-0K", "+-1"]
#: hostile text per field, in the field's own units
HOSTILE_BY_FIELD = {
    "p": ["nanbar", "infbar", "-5bar", "0bar", "1e30bar", "1e-30bar", "10", "10K", "1e400bar", "0.01bar",
          "5000bar", "10 bar bar"],
    "p-exhaust": ["-1bar", "0bar", "1e30bar", "1atm", "30bar", "1e-9Pa", "1", "nanbar"],
    "rpm": ["0", "-100", "nan", "inf", "1e12", "1e-12", "fast", "0rpm", "1e400"],
    "T": ["-300C", "0K", "-1K", "1e6K", "nanK", "20C", "100C", "10", "5bar", "1e400K"],
    "superheat": ["-5K", "1e6K", "nanK", "10", "0K", "200K", "ten"],
    "T-wall": ["0K", "1e6K", "-10C", "nanK", "150K", "900K", "20"],
    "geometry": ["unobtainium", "", "/nonexistent/m.toml", "wankel.toml", "../geometries", "WANKEL"],
    "fluid": ["unobtainium", "", "R-9999", "Water;", "helium", "MD4M", "R404A", "hydrogen", "n2"],
    "losses": ["everything", "heat,,", ",,", "heat,heat", "HEAT", "none,heat", "friction;leakage"],
    "heat-model": ["magic", "", "WOSCHNI"] + HEAT_MODELS,
    "inlet": ["valve", "", "port", "solenoid", "injector"],
    "open": ["-400", "400", "nan", "abc", "1e9"],
    "close": ["-400", "400", "nan", "abc", "1e9"],
}
FIELDS = list(HOSTILE_BY_FIELD)

CORE_NUMBERS = ["torque_indicated_Nm", "torque_brake_Nm", "torque_friction_Nm", "power_indicated_W",
                "mass_flow_kg_s", "mass_per_cycle_kg", "mass_balance_rel", "energy_balance_rel",
                "h_exhaust_J_kg", "heat_to_wall_J", "T_supply_K", "p_supply_Pa", "p_exhaust_Pa"]
_MSG = re.compile(r"^expsim: error: (?:argument --([\w-]+)|([\w -]+?): )")
# the first-run notices a run prints before its answer while it builds a property table or compiles a kernel
# (issue 12: say what is being done and how long it takes); not part of the answer, whatever the exit code
_NOTICE = re.compile(r"^expsim: (building the |built the |compiling |compiled |waiting for the background compile|"
                     r"cycle kernel ready )")


def _fmt(v: float) -> str:
    return f"{v:.4g}"


@st.composite
def valid_case(draw) -> dict[str, str]:
    """A valid or near-valid operating point as CLI flags (name without dashes -> text)."""
    c = {"geometry": draw(st.sampled_from(MACHINES)), "fluid": draw(st.sampled_from(FLUIDS))}
    p_bar = draw(st.floats(1.5, 25.0))
    unit = draw(st.sampled_from(["bar", "bar", "psi", "kPa", "MPa"]))
    scale = {"bar": 1.0, "psi": 1e5 / 6894.757293168361, "kPa": 100.0, "MPa": 0.1}[unit]
    c["p"] = _fmt(p_bar * scale) + unit
    c["rpm"] = _fmt(draw(st.floats(50.0, 3000.0))) + draw(st.sampled_from(["", "rpm"]))
    extra = draw(st.sampled_from(["none", "none", "T", "superheat", "p-exhaust"]))
    if extra == "T":
        c["T"] = _fmt(draw(st.floats(250.0, 700.0))) + "K"
    elif extra == "superheat":
        c["superheat"] = _fmt(draw(st.floats(0.0, 60.0))) + "K"
    elif extra == "p-exhaust":
        c["p-exhaust"] = _fmt(draw(st.floats(0.3, 8.0))) + "bar"
    c["losses"] = draw(st.sampled_from(["all", "none", "all", " None "] + [",".join(x) for x in
                                        (["heat"], ["leakage"], ["friction"], ["heat", "condensation"])]))
    if draw(st.booleans()):
        c["heat-model"] = draw(st.sampled_from(HEAT_MODELS))
    if draw(st.integers(0, 3)) == 0:
        c["T-wall"] = _fmt(draw(st.floats(280.0, 550.0))) + "K"
    return c


@st.composite
def hostile_case(draw) -> tuple[dict[str, str], str]:
    """A valid case with one field made hostile; returns (case, hostile field)."""
    c = draw(valid_case())
    f = draw(st.sampled_from(FIELDS))
    c[f] = draw(st.sampled_from(HOSTILE_BY_FIELD[f] + HOSTILE_TEXT))
    return c, f


# ---------------- machine files ----------------
#: hostile values for any key of a machine file (after TOML parsing)
HOSTILE_VALUES = ["", "18", "abc", -1, 0, -1e300, 1e300, float("nan"), float("inf"), True, [], [1, 2], {},
                  {"value": "x"}, {"value": 1e9, "source": "s"}, {"colour": 1}]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"


def toml_text(d: dict) -> str:
    """TOML text of ``d``: one line per top-level key, tables inline (enough for machine files)."""
    return "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in d.items())


def key_paths(d, prefix=()):
    """Every (path, value) in a parsed TOML document, tables and lists included."""
    for k, v in (d.items() if isinstance(d, dict) else enumerate(d)):
        yield prefix + (k,), v
        if isinstance(v, (dict, list)):
            yield from key_paths(v, prefix + (k,))


@st.composite
def broken(draw, d: dict, under: tuple[str, ...] = ()) -> tuple:
    """``d`` (mutated in place) with one key dropped, renamed or given a hostile value; ``under``: only
    keys inside these top-level keys. Returns (how, path)."""
    path = draw(st.sampled_from([p for p, _ in key_paths(d) if not under or (p[0] in under and len(p) > 1)]))
    parent = d
    for k in path[:-1]:
        parent = parent[k]
    last = path[-1]
    how = draw(st.sampled_from(["drop", "replace", "rename"]))
    if how == "drop" and isinstance(parent, dict):
        parent.pop(last)
    elif how == "rename" and isinstance(parent, dict):
        parent[draw(st.sampled_from([last + "s", last.rpartition("_")[0] or last + "_x", last.upper()]))] = \
            parent.pop(last)
    else:
        how = "replace"
        parent[last] = draw(st.sampled_from(HOSTILE_VALUES))
    return how, path


def _f(draw, lo: float, hi: float) -> float:
    return round(draw(st.floats(lo, hi)), 3)


@st.composite
def area_law(draw, big: bool) -> dict:
    """A random area law of a user machine's path (``big``: a port, else a small leak)."""
    a_max = _f(draw, 5.0, 60.0) if big else _f(draw, 0.01, 0.5)
    t = draw(st.sampled_from(["cosine_window", "trapezoid", "constant", "table"] if big else ["constant"]))
    peak = ({"diameter_mm": round(2 * math.sqrt(a_max / math.pi), 3)} if draw(st.booleans())
            else {"A_max_mm2": a_max})
    o = _f(draw, 0.0, 359.0)
    c = round(o + _f(draw, 20.0, 200.0), 3)
    if t == "cosine_window":
        return {"type": t, "open_deg": o, "close_deg": c, "k": draw(st.sampled_from([2.0, 4.0, 8.0])), **peak,
                "phase": draw(st.sampled_from(["relative", "absolute"]))}
    if t == "trapezoid":
        return {"type": t, "open_deg": o, "close_deg": c, "ramp_deg": _f(draw, 1.0, 15.0), **peak}
    if t == "constant":
        return {"type": t, **peak}
    peak_at = draw(st.integers(0, 5))
    return {"type": t, "theta_deg": [60.0 * j for j in range(6)],
            "A_mm2": [a_max if j == peak_at else _f(draw, 0.0, a_max) * draw(st.sampled_from([0, 1]))
                      for j in range(6)]}


@st.composite
def user_machine(draw) -> dict:
    """A random valid user machine (the data of its TOML file): 1-3 chambers with a cosine or a (smooth)
    table volume law and a cylinder or constant wall; a supply and an exhaust path per chamber and leaks
    between neighbours, each with a random area law and Cd."""
    n = draw(st.integers(1, 3))
    chambers = []
    for i in range(n):
        dead, disp, ph = _f(draw, 0.5, 10.0), _f(draw, 2.0, 50.0), _f(draw, 0.0, 360.0)
        if draw(st.booleans()):
            vol = {"type": "cosine", "V_dead_cc": dead, "V_disp_cc": disp, "phase_deg": ph}
        else:
            k = draw(st.integers(4, 12))
            th = [round(360.0 * j / k, 3) for j in range(k)]
            vol = {"type": "table", "theta_deg": th,
                   "V_cc": [round(dead + disp * (1 - math.cos(math.radians(t - ph))) / 2, 4) for t in th]}
        wall = ({"type": "cylinder", "bore_mm": _f(draw, 10.0, 60.0)} if draw(st.booleans())
                else {"type": "constant", "area_mm2": _f(draw, 200.0, 5000.0)})
        chambers.append({"name": f"c{i}", "volume": vol, "wall": wall})
    paths = []
    for i in range(n):
        for a, b in (("supply", i), (i, "exhaust")):
            p = {"name": f"{a}-{b}", "a": a, "b": b, "area": draw(area_law(True))}
            if draw(st.booleans()):
                p["Cd"] = _f(draw, 0.3, 1.0)
            paths.append(p)
    paths += [{"name": f"leak{i}", "a": i, "b": i + 1, "area": draw(area_law(False))} for i in range(n - 1)]
    return {"name": "fuzzed", "type": "user", "cycle_deg": 360, "inlets": ["port"],
            "tested_rpm": {"port": [1000.0]}, "chambers": chambers, "paths": paths}


@st.composite
def broken_user_machine(draw) -> tuple[dict, tuple]:
    """A random user machine with one key inside its [[chambers]] or [[paths]] broken."""
    d = draw(user_machine())
    return d, draw(broken(d, ("chambers", "paths")))


def argv(case: dict[str, str]) -> list[str]:
    out = ["run", "--json"]
    for k, v in case.items():
        out += [f"--{k}={v}"]  # "=" keeps values such as "-5bar" from being read as flags
    return out


def command(case: dict[str, str]) -> str:
    """The shell command a user would type (for the report)."""
    return "expsim " + " ".join(f"'{a}'" if (" " in a or a == "" or ";" in a or "(" in a) else a
                                for a in argv(case))


# ---------------- execution in a worker process ----------------
def _cli_in_process(args: list[str]) -> tuple[int | None, str, str, str | None]:
    from expander_sim.cli import main

    out, err = io.StringIO(), io.StringIO()
    rc, exc = None, None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(args)
        except SystemExit as e:  # argparse
            rc = e.code if isinstance(e.code, int) else 2
        except BaseException:  # noqa: BLE001 - this is what the fuzz looks for
            exc = traceback.format_exc()
    return rc, out.getvalue(), err.getvalue(), exc


def _api_in_process(kw: dict) -> tuple[str, object]:
    from expander_sim.api import run_case
    from expander_sim.errors import InputError, SolverError

    try:
        return "ok", run_case(**kw).to_dict()
    except InputError as e:
        return "input", (e.field, str(e))
    except SolverError as e:
        return "solver", str(e)
    except BaseException:  # noqa: BLE001
        return "exception", traceback.format_exc()


class Sandbox:
    """One forked worker; ``call`` runs a function there with a timeout and restarts it after a hang."""

    def __init__(self):
        self._ctx = mp.get_context("fork")
        self._pool = None

    def _start(self):
        self._pool = self._ctx.Pool(1)

    def call(self, fn, arg, timeout: float):
        if self._pool is None:
            self._start()
        res = self._pool.apply_async(fn, (arg,))
        try:
            return res.get(timeout)
        except mp.TimeoutError:
            self.close()
            return "timeout"

    def close(self):
        if self._pool is not None:
            self._pool.terminate()  # only this sandbox's own worker
            self._pool.join()
            self._pool = None


# ---------------- the property ----------------
def _settings_tolerances() -> tuple[float, float]:
    from expander_sim.solver.driver import SolverSettings

    s = SolverSettings()
    return s.tol_mass, s.tol_energy


def _norm(msg: str, quoted: bool = True) -> str:
    """Failure class key: numbers (and quoted values, unless ``quoted`` is False) blanked."""
    if quoted:
        msg = re.sub(r"'[^']*'", "'…'", msg)
    return re.sub(r"(?<![A-Za-z_])[-+]?\d[\d.eE+-]*", "N", msg)[:160]


def check_record(r: dict) -> str | None:
    """None if a result record (``run --json`` or Result.to_dict()) is honest, else what is wrong: the core
    figures finite (the exhaust enthalpy may be None only with an ``exhaust_note``: a reversed net flow,
    or no net flow, which is never converged),
    ``converged`` true only within the driver's tolerances and false only with a ``convergence_reason``."""
    for k in CORE_NUMBERS:
        v = r.get(k)
        if k == "h_exhaust_J_kg" and v is None and r.get("exhaust_note") and (
                r["mass_per_cycle_kg"] < 0 or not r["converged"]):  # reversed, or no net flow at all
            continue
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            return f"non-finite {k}"
    tm, te = _settings_tolerances()
    if r.get("converged") is True and not (abs(r["mass_balance_rel"]) <= tm and abs(r["energy_balance_rel"]) <= te):
        return "converged true with a residual above the driver tolerances"
    if r.get("converged") is False and not r.get("convergence_reason"):
        return "converged false without a convergence_reason"
    return None


def _answer_lines(err: str) -> list[str]:
    """The stderr lines of a run without its first-run notices (:data:`_NOTICE`)."""
    return [ln for ln in err.strip().splitlines() if not _NOTICE.match(ln)]


def check_cli(case: dict[str, str], result, hostile: str | None = None) -> str | None:
    """None if the CLI result satisfies the property, else the failure class (one line)."""
    if result == "timeout":
        return "hang: no answer within the case's time limit"
    rc, out, err, exc = result
    if exc is not None:
        last = exc.strip().splitlines()[-1]
        return f"uncaught {_norm(last, quoted=False)}"
    if "Traceback" in err or "Traceback" in out:
        return "traceback printed: " + _norm(err.strip().splitlines()[-1] if err.strip() else out[-200:])
    if rc == 0:
        try:
            r = json.loads(out)
        except ValueError:
            return "exit 0 without one JSON object on stdout"
        bad = check_record(r)
        if bad:
            return f"exit 0 with {bad}"
        warnings = _answer_lines(err)
        if any(not ln.startswith("expsim: warning: ") for ln in warnings):
            return "exit 0 with stderr other than 'expsim: warning:' lines"
        if (not r["converged"]) != any(ln.startswith("expsim: warning: not converged: ") for ln in warnings):
            return "exit 0: the not-converged warning does not match converged"
        return None
    lines = _answer_lines(err)
    if rc == 2:
        if len(lines) != 1:
            return f"exit 2 with {len(lines)} stderr lines"
        m = _MSG.match(lines[0])
        if not m:
            return "exit 2 message not in the form 'expsim: error: <field>: ...'"
        field = m.group(1) or m.group(2)
        named = set(case) | {"p-exhaust", "heat-model", "T-wall", "T"}  # defaults the run applied
        if field not in named and not lines[0].startswith("expsim: error: argument"):
            return f"exit 2 names {field!r}, a field the user did not type"
        if "is not allowed; expected" not in lines[0] and not lines[0].startswith("expsim: error: argument"):
            return "exit 2 without 'value is not allowed; expected ...'"
        allowed = re.sub(r"'[^']*'", "", lines[0].split("expected", 1)[-1])  # the value echoed is fine
        if re.search(r"\bnan\b|\binf\b", allowed, re.I):
            return "exit 2 with NaN/inf in the allowed range"
        return None
    if rc == 3:
        if len(lines) != 1 or not lines[0].startswith("expsim: solver error: "):
            return "exit 3 without one 'expsim: solver error:' line"
        return None
    return f"exit code {rc}"


def run_fuzz(strategy, n: int, timeout: float, derandomize: bool, skip=None, seed: int | None = None) -> dict:
    """Run ``n`` generated CLI cases; returns {failure class: [count, first command, first stderr]} and
    the tally of exit codes under the key "_exits". ``skip(case)`` names cases left to pinned xfail tests."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import seed as hseed

    found: dict = {"_exits": {}}
    box = Sandbox()

    @settings(max_examples=n, deadline=None, database=None, derandomize=derandomize,
              suppress_health_check=list(HealthCheck), phases=("generate",))
    @given(strategy)
    def one(drawn):
        case, hostile = drawn if isinstance(drawn, tuple) else (drawn, None)
        if skip is not None and skip(case):
            found["_exits"]["skipped"] = found["_exits"].get("skipped", 0) + 1
            return
        res = box.call(_cli_in_process, argv(case), timeout)
        rc = "timeout" if res == "timeout" else res[0]
        found["_exits"][rc] = found["_exits"].get(rc, 0) + 1
        bad = check_cli(case, res, hostile)
        if bad:
            rec = found.setdefault(bad, [0, command(case), "" if res == "timeout" else (res[3] or res[2])[-600:]])
            rec[0] += 1

    if seed is not None:
        one = hseed(seed)(one)
    try:
        one()
    finally:
        box.close()
    return found
