"""The machine-file schema (issue 13, item 2; expander_sim/machine/schema.py): every built-in machine and
valve file passes it, and broken copies of each built-in machine file (a field dropped, a wrong type, a
unit-less or wrong-unit key, a value out of range, an unknown key, a missing section, ...) each fail on
load with one InputError naming ``<file>: <section>.<key>``, the value and what is allowed."""
from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from expander_sim.errors import InputError
from expander_sim.machine import load_machine
from expander_sim.machine.locations import geometries_dir, valves_dir
from expander_sim.machine.file_check import check_valve_file
from expander_sim.machine.schema import SECTIONS, key_of
from fuzz_cases import broken, broken_user_machine, toml_text as dump, user_machine

MACHINES = ["uniflow", "counterflow", "wankel", "pdsim_piston"]


def _data(name: str) -> dict:
    with open(geometries_dir() / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def _load(tmp_path: Path, name: str, d: dict):
    f = tmp_path / f"{name}.toml"
    f.write_text(dump(d))
    return load_machine(str(f))


@pytest.mark.parametrize("name", MACHINES)
def test_builtin_machine_files_pass(name, tmp_path):
    load_machine(name)
    _load(tmp_path, name, _data(name))  # the dumper round-trips: the broken copies differ by their break only


@pytest.mark.parametrize("path", sorted(valves_dir().glob("*.toml")), ids=lambda p: p.name)
def test_builtin_valve_files_pass(path):
    with open(path, "rb") as f:
        check_valve_file(f"valves/{path.name}", tomllib.load(f))


def _required_number(d: dict, t: str) -> str:
    return next(k for k in d["geometry"] if key_of(t, "geometry", k).required)


def _range_hi(t: str, key: str) -> float:
    return key_of(t, "geometry", key).hi


# each break: (description, mutate(data) -> None, expected field, a fragment of the message)
def _breaks(name: str) -> list:
    d0 = _data(name)
    t = d0["type"]
    inlet = d0["inlets"][0]
    out = []
    if t != "user":
        k = _required_number(d0, t)
        stem = k.rpartition("_")[0]
        unit = k.rpartition("_")[2]
        wrong = {"mm": "m", "cc": "m3", "deg": "rad", "mm2": "m2"}.get(unit, "x")
        out += [
            ("field dropped", lambda d: d["geometry"].pop(k), f"geometry.{k}", "'missing'"),
            ("wrong type", lambda d: d["geometry"].__setitem__(k, "18"), f"geometry.{k}", "a finite number in"),
            ("unit-less key", lambda d: d["geometry"].__setitem__(stem, d["geometry"].pop(k)), f"geometry.{stem}",
             f"did you mean {k}"),
            ("wrong unit", lambda d: d["geometry"].__setitem__(f"{stem}_{wrong}", d["geometry"].pop(k)),
             f"geometry.{stem}_{wrong}", f"did you mean {k}, in {key_of(t, 'geometry', k).unit}?"),
            ("out of range", lambda d: d["geometry"].__setitem__(k, 10 * _range_hi(t, k) + 1), f"geometry.{k}",
             f"{10 * _range_hi(t, k) + 1!r} is not allowed; expected "),
            ("unknown key", lambda d: d["geometry"].__setitem__("colour", "red"), "geometry.colour",
             "a key of [geometry]"),
            ("missing section", lambda d: d.pop("geometry"), "geometry", "'missing'"),
            # a table's unit is never converted: another one than the key's would be misread (an outside probe:
            # bore_mm = { value = 18, unit = "in" } ran as 18 mm)
            ("table with another unit", lambda d: d["geometry"].__setitem__(k, {"value": d["geometry"][k],
                                                                               "unit": "in"}),
             f"geometry.{k}.unit", f"'in' is not allowed; expected '{key_of(t, 'geometry', k).unit}'"),
            ("calibration entry with another unit", lambda d: d.setdefault("calibration", {}).__setitem__(
                "h_cond", {"value": 1e4, "min": 2e3, "max": 2e4, "unit": "W/cm2/K"}), "calibration.h_cond.unit",
             "'W/cm2/K' is not allowed"),
            # another machine's seal: read by no model of this one (a uni-flow has no apex seal)
            ("another machine's seal parameter", lambda d: d.setdefault("calibration", {}).__setitem__(
                "Cd_ring" if t == "wankel" else "Cd_apex", {"value": 0.5, "min": 0.1, "max": 1.0}),
             f"calibration.{'Cd_ring' if t == 'wankel' else 'Cd_apex'}", f"a key of [calibration] of a {t} machine"),
        ]
    else:
        out += [
            ("field dropped", lambda d: d["chambers"][0]["volume"].pop("V_dead_cc"), "chambers[0].volume.V_dead_cc",
             "'missing'"),
            ("wrong type", lambda d: d.__setitem__("cycle_deg", "360"), "cycle_deg", "a finite number in (0, 7200]"),
            ("unit-less key", lambda d: d.__setitem__("info", {"bore": 29.4}), "info.bore", "did you mean bore_mm"),
            ("wrong unit", lambda d: d.__setitem__("info", {"bore_m": 0.0294}), "info.bore_m",
             "did you mean bore_mm, in mm?"),
            ("out of range", lambda d: d.__setitem__("info", {"bore_mm": 1e5}), "info.bore_mm", "(0, 10000] mm"),
            ("unknown key", lambda d: d.__setitem__("cycle_degs", 360), "cycle_degs", "a key of a user machine"),
            ("missing section", lambda d: d.pop("chambers"), "chambers", "'missing'"),
            ("reference case with an unknown key", lambda d: d["reference_case"].__setitem__("colour", "red"), "reference_case.colour",
             "a key of [reference_case]"),
            ("reference case at a bad speed", lambda d: d["reference_case"].__setitem__("rpm", -1.0), "reference_case.rpm",
             "-1.0 is not allowed; expected [1, 30000] rpm"),
            ("reference case of an unknown fluid", lambda d: d["reference_case"].__setitem__("fluid", "unobtainium"),
             "reference_case.fluid", "'unobtainium' is not allowed"),
            ("a seal parameter on a user machine", lambda d: d.setdefault("calibration", {}).__setitem__(
                "ring_gap_m", {"value": 5e-6, "min": 1e-6, "max": 3e-5}), "calibration.ring_gap_m",
             "a key of [calibration] of a user machine"),
        ]
    out += [
        ("top-level typo", lambda d: d.__setitem__("inlet", d.pop("inlets")), "inlet", "a key of a"),
        ("calibration typo", lambda d: d.setdefault("calibration", {}).__setitem__(
            "heat_multiplyer", {"value": 1.0, "min": 0.3, "max": 3.0}), "calibration.heat_multiplyer",
         "did you mean heat_multiplier"),
        ("loss parameter out of its range", lambda d: d.setdefault("calibration", {}).__setitem__(
            "h_cond", {"value": 1e4, "min": 2e3, "max": 1e9}), "calibration.h_cond.max", "[2000, 50000]"),
        ("unknown heat model", lambda d: d.setdefault("losses", {}).__setitem__("heat_model", "magic"),
         "losses.heat_model", "one of woschni"),
        ("wall balance table with another unit", lambda d: d.__setitem__("wall_balance", {
            "outer_area_m2": {"value": 200.0, "unit": "cm2"}, "outer_diameter_m": 0.03, "emissivity": 0.2,
            "UA_mount_W_K": 0.1}), "wall_balance.outer_area_m2.unit", "'cm2' is not allowed; expected 'm2'"),
        ("wall balance key dropped", lambda d: d.__setitem__("wall_balance", {"outer_area_m2": 0.02,
                                                                              "outer_diameter_m": 0.03,
                                                                              "emissivity": 0.2}),
         "wall_balance.UA_mount_W_K", "'missing'"),
        ("calibrated value for an unknown parameter", lambda d: d.setdefault("calibrated", {}).__setitem__(
            inlet, {"no_such_parameter": 1.0}), f"calibrated.{inlet}.no_such_parameter", "names of [calibration.*]"),
        ("calibrated value outside its entry", lambda d: (d.setdefault("calibration", {}).__setitem__(
            "h_cond", {"value": 1e4, "min": 5e3, "max": 2e4}), d.setdefault("calibrated", {}).__setitem__(
            inlet, {"h_cond": 3e4})), f"calibrated.{inlet}.h_cond", "30000.0 is not allowed; expected [5000, 20000]"),
        ("calibration plan with a bad fit series", lambda d: d.setdefault("calibrate", {}).__setitem__(
            inlet, {"parameters": ["h_cond"], "fit": ["steam"]}), f"calibrate.{inlet}.fit", "\"<fluid>:<supply bar>\""),
    ]
    cal = next((k for k in d0.get("calibration", {}) if t != "user" and k in _geometry_numbers(name)), None)
    if cal is not None:  # a number set both in [geometry] and in [calibration.*]: the calibration's ran, silently
        out.append(("a number in geometry and in calibration",
                    lambda dd, k=cal: dd["geometry"].__setitem__(k, 1.5), f"geometry.{cal}", "set in one place only"))
    return [(name, *b) for b in out]


def _geometry_numbers(name: str) -> list[str]:
    from expander_sim.machine.schema import known_keys

    return known_keys(_data(name)["type"], "geometry")


def _assert_refused(load, tmp_path: Path, name: str, d: dict, mutate, field: str, fragment: str) -> None:
    """``mutate`` a copy of the file data ``d``; loading it must fail with one line naming ``field``."""
    d = copy.deepcopy(d)
    mutate(d)
    with pytest.raises(InputError) as e:
        load(tmp_path, name, d)
    msg = str(e.value)
    assert e.value.field == f"{name}.toml: {field}", msg
    assert "\n" not in msg and fragment in msg, msg


CASES = [c for m in MACHINES for c in _breaks(m)]


@pytest.mark.parametrize("name,what,mutate,field,fragment", CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_broken_copy_fails_with_the_right_line(tmp_path, name, what, mutate, field, fragment):
    _assert_refused(_load, tmp_path, name, _data(name), mutate, field, fragment)


def _set(path: str, value):
    """A mutation setting ``chambers.0.volume.V_dead_cc`` (a dotted path into the data) to ``value``."""
    *head, last = path.split(".")

    def mutate(d):
        for k in head:
            d = d[int(k)] if k.isdigit() else d[k]
        d[int(last) if last.isdigit() else last] = value
    return mutate


def _pop(path: str, rename: str | None = None):
    *head, last = path.split(".")

    def mutate(d):
        for k in head:
            d = d[int(k)] if k.isdigit() else d[k]
        v = d.pop(last)
        if rename:
            d[rename] = v
    return mutate


# breaks inside a user machine's [[chambers]] and [[paths]] (schema USER_ITEMS, USER_LAWS), on pdsim_piston
USER_BREAKS = [
    ("wrong type", _set("chambers.0.volume.V_dead_cc", "3"), "chambers[0].volume.V_dead_cc",
     "'3' is not allowed; expected a finite number in (0, 1e+06] cc"),
    ("out of range", _set("chambers.0.volume.V_dead_cc", -3.0), "chambers[0].volume.V_dead_cc",
     "-3.0 is not allowed; expected (0, 1e+06] cc"),
    ("unit-less key", _pop("chambers.0.volume.V_dead_cc", "V_dead"), "chambers[0].volume.V_dead",
     "did you mean V_dead_cc, in cc?"),
    ("wrong unit", _pop("chambers.0.volume.V_dead_cc", "V_dead_m3"), "chambers[0].volume.V_dead_m3",
     "did you mean V_dead_cc, in cc?"),
    ("key dropped", _pop("chambers.0.wall.bore_mm"), "chambers[0].wall.bore_mm",
     "'missing' is not allowed; expected a number in (0, 10000] mm"),
    ("law table dropped", _pop("chambers.0.wall"), "chambers[0].wall", "'missing' is not allowed; expected a table"),
    ("unknown key", _set("chambers.0.colour", "red"), "chambers[0].colour", "a key of a [[chambers]] table"),
    ("unknown law", _set("chambers.0.volume.type", "sine"), "chambers[0].volume.type", "one of cosine, table"),
    ("law not a table", _set("chambers.0.wall", 29.4), "chambers[0].wall", "29.4 is not allowed; expected a table"),
    ("chamber not a table", _set("chambers.0", 5), "chambers[0]", "a [[chambers]] table"),
    ("short volume table", _set("chambers.0.volume", {"type": "table", "theta_deg": [0, 90, 180],
                                                        "V_cc": [3, 13, 23]}),
     "chambers[0].volume.theta_deg", "a list of at least 4 finite numbers [deg]"),
    ("Cd out of range", _set("paths.0.Cd", 1.5), "paths[0].Cd", "1.5 is not allowed; expected (0, 1]"),
    ("node out of range", _set("paths.1.a", 3), "paths[1].a", "a chamber index 0..0, \"supply\" or \"exhaust\""),
    ("node of a wrong type", _set("paths.1.a", 0.0), "paths[1].a", "a chamber index 0..0"),
    ("path to itself", _set("paths.0.b", "supply"), "paths[0].b", "a node other than a = 'supply'"),
    ("both peak areas", _set("paths.0.area.A_max_mm2", 28.3), "paths[0].area.A_max_mm2",
     "exactly one of diameter_mm or A_max_mm2"),
    ("no peak area", _pop("paths.0.area.diameter_mm"), "paths[0].area.diameter_mm",
     "'missing' is not allowed; expected exactly one of diameter_mm or A_max_mm2"),
    ("area key dropped", _pop("paths.0.area.k"), "paths[0].area.k", "'missing'"),
    ("bad choice", _set("paths.0.area.phase", "sideways"), "paths[0].area.phase", "one of relative, absolute"),
    ("unit-less area key", _pop("paths.0.area.open_deg", "open"), "paths[0].area.open",
     "did you mean open_deg, in deg?"),
    ("key of another law", _set("paths.0.area.ramp_deg", 5.0), "paths[0].area.ramp_deg",
     "a key of a cosine_window area law"),
    ("no paths", _set("paths", []), "paths", "at least one [[paths]] table"),
    # seventeenth session (a CLI probe): machines the fluid cannot pass through, windows that name none
    ("no path from the supply", _set("paths.0.a", "exhaust"), "paths", "no open path to the supply"),
    ("window equal modulo the cycle", _set("paths.0.area.close_deg", 360.0), "paths[0].area.close_deg",
     "less than one cycle (360 deg) from open_deg"),
    ("window of several cycles", _set("paths.0.area.close_deg", 9000.0), "paths[0].area.close_deg",
     "less than one cycle (360 deg) from open_deg"),
    ("trapezoid ramp into the next opening", _set("paths.0.area", {"type": "trapezoid", "open_deg": 0.0,
                                                                  "close_deg": 300.0, "ramp_deg": 120.0,
                                                                  "diameter_mm": 6.0}),
     "paths[0].area.ramp_deg", "<= 60 deg"),
    # twentieth session (a probe of user machines): a cycle the cosine volume law does not repeat over (its volume
    # jumped at the wrap, with a run still reported converged), a window narrower than the run's grid (no flow)
    ("cosine volume over a 500 deg cycle", _set("cycle_deg", 500.0), "chambers[0].volume.type",
     "the cosine law repeats every 360 deg, and cycle_deg is 500"),
    ("a 0.1 deg window", _set("paths.0.area", {"type": "trapezoid", "open_deg": 10.0, "close_deg": 10.1,
                                               "ramp_deg": 0.05, "A_max_mm2": 28.0}),
     "paths[0].area.close_deg", "at least 1 deg from open_deg (10)"),
    ("a window shut for 0.1 deg", _set("paths.0.area", {"type": "cosine_window", "open_deg": 0.5, "close_deg": 0.4,
                                                        "diameter_mm": 6.0, "k": 1.0, "phase": "absolute"}),
     "paths[0].area.close_deg", "a shorter open (or shut) spell"),
    # twenty-second session (a probe of data files): two chambers the paths never join (200 cycles to an
    # unbalanced end), and two paths of one name (the timing and the traces keep one of them)
    ("no route from the supply to the exhaust", lambda d: (d["chambers"].append(copy.deepcopy(d["chambers"][0])),
                                                          d["paths"][1].update(a=1)),
     "paths", "join the supply, through chambers, to the exhaust"),
    ("two paths of one name", _set("paths.1.name", "suction"), "paths[1].name", "a name no other path has"),
    ("a name that is a path", _set("name", "../escaped"), "name", "no path separator"),
    ("a name with a newline", _set("name", "a\nb"), "name", "no path separator"),
]


@pytest.mark.parametrize("what,mutate,field,fragment", USER_BREAKS, ids=[b[0] for b in USER_BREAKS])
def test_broken_user_machine_fails_with_the_right_line(tmp_path, what, mutate, field, fragment):
    d = copy.deepcopy(_data("pdsim_piston"))
    mutate(d)
    with pytest.raises(InputError) as e:
        _load(tmp_path, "pdsim_piston", d)
    msg = str(e.value)
    assert e.value.field == f"pdsim_piston.toml: {field}", msg
    assert "\n" not in msg and fragment in msg, msg


def test_every_declared_key_names_its_unit():
    """A key with a unit carries it in its name (bore_mm, exhaust_open_rotor_deg_after_tdc)."""
    suffix = {"mm": "_mm", "cc": "_cc", "mm2": "_mm2", "deg": "_deg", "rotor deg": "_deg", "shaft deg": "_deg"}
    for section, keys in SECTIONS.items():
        for name, k in keys.items():
            for key in (k if isinstance(k, tuple) else (k,)):
                if key.unit in suffix:
                    assert suffix[key.unit] in name, (section, name, key.unit)


# ---------------- random broken machine files (issue 13, item 1: the user-machine door) ----------------
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

@st.composite
def broken_file(draw):
    name = draw(st.sampled_from(MACHINES))
    d = copy.deepcopy(_data(name))
    return name, d, draw(broken(d))


@settings(max_examples=150, deadline=None, database=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(broken_file())
def test_random_broken_files_fail_with_one_line_or_load(tmp_path_factory, case):
    """Loading never raises anything but an InputError of one line naming the file (or loads: some
    breaks are harmless, e.g. a renamed source text)."""
    name, d, what = case
    tmp = tmp_path_factory.mktemp("m")
    try:
        _load(tmp, name, d)
    except InputError as e:
        assert _one_line_naming(str(e), f"{name}.toml"), (what, str(e))


def _one_line_naming(msg: str, label: str) -> bool:
    return "\n" not in msg and (msg.startswith(f"{label}: ") or msg.startswith("valve") or msg.startswith("inlet"))


@settings(max_examples=100, deadline=None, database=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(user_machine())
def test_random_user_machines_load(tmp_path_factory, d):
    """Every generated valid user machine (1-3 chambers, each volume, wall and area law) loads."""
    _load(tmp_path_factory.mktemp("u"), "fuzzed", d)


@settings(max_examples=200, deadline=None, database=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(broken_user_machine())
def test_random_broken_user_machines_fail_with_one_line_or_load(tmp_path_factory, case):
    """A key inside [[chambers]] or [[paths]] dropped, renamed or made hostile: the file loads (a renamed
    name, say) or fails with one line naming the file and the chamber or path it broke."""
    d, (how, path) = case
    try:
        _load(tmp_path_factory.mktemp("u"), "fuzzed", d)
    except InputError as e:
        msg = str(e)
        assert _one_line_naming(msg, "fuzzed.toml"), (how, path, msg)
        assert e.field.startswith(f"fuzzed.toml: {path[0]}"), (how, path, msg)


# ---------------- valve files (valves/*.toml; schema VALVE_TOP, DELAY_KEYS, VALVE_PARAMETERS) ----------------
from expander_sim.machine.files import load_valve_file  # noqa: E402


def _valve(name: str) -> dict:
    with open(valves_dir() / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def _load_valve(tmp_path: Path, name: str, d: dict) -> dict:
    """A copy of a valve file loaded as a machine loads it (machine/files.py load_valve_file)."""
    f = tmp_path / f"{name}.toml"
    f.write_text(dump(d))
    return load_valve_file(str(f), tmp_path)


VALVE_BREAKS = [
    ("solenoid", "kind dropped", _pop("kind"), "kind", "'missing' is not allowed; expected one of timed"),
    ("solenoid", "unknown kind", _set("kind", "poppet"), "kind", "one of timed"),
    ("solenoid", "unknown shape", _set("shape", "square"), "shape", "one of cosine, linear"),
    ("solenoid", "seat Cd out of range", _set("seat_Cd", 1.5), "seat_Cd", "1.5 is not allowed; expected (0, 1]"),
    ("solenoid", "rating as text", _set("rated_temperature_C", "100C"), "rated_temperature_C",
     "a finite number in [-200, 600] C"),
    ("solenoid", "rating in a wrong unit", _pop("rated_temperature_C", "rated_temperature_K"), "rated_temperature_K",
     "did you mean rated_temperature_C"),
    ("solenoid", "unknown key", _set("colour", "red"), "colour", "a key of a valve file"),
    ("solenoid", "reference to itself", _set("reference_valve", "solenoid"), "reference_valve",
     "the name of another valve file"),
    ("solenoid", "delay dropped", _pop("delay"), "delay", "'missing' is not allowed; expected a table"),
    ("solenoid", "delays dropped", _pop("delay.t_ms"), "delay.t_ms", "'missing'"),
    ("solenoid", "unit-less delays", _pop("delay.t_ms", "t"), "delay.t", "did you mean t_ms, in ms?"),
    ("solenoid", "dp not increasing", _set("delay.dp_bar", [0.0, 15.0, 10.0]), "delay.dp_bar",
     "increasing pressure differences"),
    ("solenoid", "lengths differ", _set("delay.t_ms", [6.0, 8.0]), "delay.t_ms", "3 delays [ms], one per dp_bar"),
    ("solenoid", "negative delay", _set("delay.t_ms", [6.0, -8.0, 9.0]), "delay.t_ms",
     "a list of at least 1 finite numbers in (0, 100] ms"),
    ("solenoid", "delay as text", _set("delay.dp_bar", "0, 10, 15"), "delay.dp_bar", "a list of at least 1"),
    ("solenoid", "value above max", _set("calibration.Cd.value", 0.95), "calibration.Cd.value",
     "0.95 is not allowed; expected [0.5, 0.9]"),
    ("solenoid", "max outside the physical range", _set("calibration.Cd.max", 1.5), "calibration.Cd.max",
     "1.5 is not allowed; expected (0, 1]"),
    ("solenoid", "min above max", _set("calibration.Cd.min", 0.95), "calibration.Cd.max", "expected [0.95, 1]"),
    ("solenoid", "negative orifice", _set("calibration.d_orifice_mm.min", -1.0), "calibration.d_orifice_mm.min",
     "(0, 50] mm"),
    ("solenoid", "entry dropped", _pop("calibration.Cd"), "calibration.Cd", "'missing'"),
    ("solenoid", "entry typo", _pop("calibration.Cd", "Cdd"), "calibration.Cdd", "did you mean Cd"),
    ("solenoid", "entry value dropped", _pop("calibration.Cd.value"), "calibration.Cd.value", "'missing'"),
    ("solenoid", "entry not a table", _set("calibration.Cd", 0.7), "calibration.Cd",
     "a table with value, min, max, source"),
    ("solenoid", "entry in a wrong unit", _set("calibration.d_orifice_mm.unit", "m"), "calibration.d_orifice_mm.unit",
     "'mm' (the unit of this parameter)"),
    ("solenoid", "calibrated outside its entry", _set("calibrated", {"Cd": 0.95}), "calibrated.Cd",
     "0.95 is not allowed; expected [0.5, 0.9]"),
    ("solenoid", "calibrated for no entry", _set("calibrated", {"flow_ratio": 0.5}), "calibrated.flow_ratio",
     "names of this file's [calibration.*] entries"),
    ("solenoid", "calibrated as text", _set("calibrated", {"Cd": "0.7"}), "calibrated.Cd", "a finite number in"),
    ("solenoid", "calibrated not a table", _set("calibrated", 0.7), "calibrated", "a table"),
    ("injector", "flow ratio dropped", _pop("calibration.flow_ratio"), "calibration.flow_ratio",
     "a valve with a reference_valve takes d_orifice_mm and Cd from it"),
    ("injector", "flow ratio out of range", _set("calibration.flow_ratio.max", 20.0), "calibration.flow_ratio.max",
     "(0, 10]"),
    # read by no model: an injector's orifice is its reference valve's, scaled by flow_ratio (an outside probe: an
    # injector file's own d_orifice_mm = 0.2 ran at the solenoid's 2.5 mm), and a valve of its own has no ratio
    ("injector", "orifice of its own", _set("calibration.d_orifice_mm", {"value": 0.2, "min": 0.1, "max": 1.0}),
     "calibration.d_orifice_mm", "takes d_orifice_mm and Cd from its reference valve (solenoid)"),
    ("solenoid", "flow ratio without a reference", _set("calibration.flow_ratio", {"value": 0.5, "min": 0.1,
                                                                                   "max": 1.0}),
     "calibration.flow_ratio", "this valve has none"),
]


@pytest.mark.parametrize("name,what,mutate,field,fragment", VALVE_BREAKS, ids=[f"{b[0]}-{b[1]}" for b in VALVE_BREAKS])
def test_broken_valve_copy_fails_with_the_right_line(tmp_path, name, what, mutate, field, fragment):
    _assert_refused(_load_valve, tmp_path, name, _valve(name), mutate, field, fragment)


VALVE_NAME_BREAKS = [(name, i, bad) for name, i in (("uniflow", 0), ("uniflow", 1), ("counterflow", 0), ("wankel", 0))
                     for bad in ("18", "no_such_valve", "missing.toml")]


@pytest.mark.parametrize("name,i,bad", VALVE_NAME_BREAKS, ids=[f"{b[0]}-{b[1]}-{b[2]}" for b in VALVE_NAME_BREAKS])
def test_broken_valve_name_names_the_machine_file_and_key(tmp_path, name, i, bad):
    """A valve name in a machine's valve_files that is no valve file is refused naming the machine file and
    the list entry (``uniflow.toml: valve_files[0]: '18' ...``), not a bare ``valve_files``."""
    _assert_refused(_load, tmp_path, name, _data(name), _set(f"valve_files.{i}", bad), f"valve_files[{i}]",
                    f"'{bad}' is not allowed; expected a valve in")


def test_broken_reference_valve_names_the_valve_file(tmp_path):
    """An injector copy next to the machine whose reference_valve is no valve file: the error names that
    valve file's key, not the machine's."""
    d = copy.deepcopy(_data("uniflow"))
    v = _valve("injector")
    v["reference_valve"] = "no_such_valve"
    (tmp_path / "my_injector.toml").write_text(dump(v))
    d["valve_files"] = ["solenoid", "my_injector"]
    with pytest.raises(InputError) as e:
        _load(tmp_path, "uniflow", d)
    assert e.value.field == "my_injector.toml: reference_valve", str(e.value)
    assert "'no_such_valve' is not allowed" in str(e.value)


def test_valve_copies_and_a_calibrated_block_load(tmp_path):
    """The dumped copies load unchanged, and a jointly fitted [calibrated] block inside the entries' ranges
    passes (the values a calibration command writes)."""
    for name in ("solenoid", "injector"):
        assert _load_valve(tmp_path, name, _valve(name))["kind"] == "timed"
    d = _valve("solenoid")
    d["calibrated"] = {"Cd": 0.9, "d_orifice_mm": 1.0, "k_close_delay": 8.83}  # the ends of [min, max] included
    assert _load_valve(tmp_path, "solenoid", d)["calibrated"]["Cd"] == 0.9


def test_machine_valve_parameters_inside_the_valve_range(tmp_path):
    """A machine's [calibration.solenoid_Cd] lies inside the valve schema's physical range of Cd."""
    d = copy.deepcopy(_data("uniflow"))
    d["calibration"]["solenoid_Cd"] = {"value": 0.7, "min": 0.5, "max": 1.2}
    with pytest.raises(InputError) as e:
        _load(tmp_path, "uniflow", d)
    assert e.value.field == "uniflow.toml: calibration.solenoid_Cd.max" and "(0, 1]" in str(e.value)


@st.composite
def broken_valve(draw):
    name = draw(st.sampled_from(["solenoid", "injector"]))
    d = copy.deepcopy(_valve(name))
    if draw(st.booleans()):  # a [calibrated] block as a calibration command writes it
        d["calibrated"] = {k: e["value"] for k, e in d["calibration"].items()}
    return name, d, draw(broken(d))


@settings(max_examples=150, deadline=None, database=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(broken_valve())
def test_random_broken_valve_files_fail_with_one_line_or_load(tmp_path_factory, case):
    name, d, what = case
    try:
        _load_valve(tmp_path_factory.mktemp("v"), name, d)
    except InputError as e:
        assert "\n" not in str(e) and e.field.startswith(f"{name}.toml: "), (what, str(e))


@pytest.mark.parametrize("name,key,value,fragment", [
    ("uniflow", "exhaust_port_width_mm", 900.0, "< the bore's circumference"),
    ("wankel", "rotor_width_mm", 2.0, "<= the rotor width 2 mm"),
])
def test_port_wider_than_its_housing_is_refused(tmp_path, name, key, value, fragment):
    """A port cut wider than the surface it is cut in (the liner's circumference, the rotor's width)."""
    d = copy.deepcopy(_data(name))
    d["geometry"][key] = {**d["geometry"][key], "value": value} if isinstance(d["geometry"][key], dict) else value
    with pytest.raises(InputError) as e:
        _load(tmp_path, name, d)
    assert "\n" not in str(e.value) and fragment in str(e.value), str(e.value)


def test_messages_name_the_file_key_or_the_flag_the_user_gave(tmp_path):
    """A heat model the machine file names is reported under its key, not as the --heat-model flag; a cycle too
    short for the grid under cycle_deg, not as the grid size nobody chose."""
    from expander_sim.api import run_case

    d = copy.deepcopy(_data("uniflow"))
    d.setdefault("losses", {})["heat_model"] = "wankel"
    (tmp_path / "uniflow.toml").write_text(dump(d))
    with pytest.raises(InputError) as e:
        run_case(geometry=str(tmp_path / "uniflow.toml"), fluid="nitrogen", p_supply=10e5, rpm=300.0)
    assert e.value.field == "uniflow.toml: losses.heat_model", str(e.value)
    d = copy.deepcopy(_data("pdsim_piston"))
    d["cycle_deg"] = 0.5
    with pytest.raises(InputError) as e:
        _load(tmp_path, "pdsim_piston", d)
    assert e.value.field == "pdsim_piston.toml: cycle_deg", str(e.value)


def test_a_chamber_nothing_reaches_is_refused(tmp_path):
    """A user machine's second chamber with no path at all kept its start state and 'converged'."""
    d = copy.deepcopy(_data("pdsim_piston"))
    d["chambers"].append(copy.deepcopy(d["chambers"][0]))
    with pytest.raises(InputError) as e:
        _load(tmp_path, "pdsim_piston", d)
    assert e.value.field == "pdsim_piston.toml: chambers[1]", str(e.value)


def test_a_window_of_one_degree_between_the_old_check_grid_points_loads_and_runs(tmp_path):
    # the load check sampled every 2 deg and refused a 0.4-1.4 deg window as "no open path to the supply"
    from expander_sim.api import run_case

    d = copy.deepcopy(_data("pdsim_piston"))
    d["paths"][0]["area"] = {"type": "trapezoid", "open_deg": 0.4, "close_deg": 1.4, "ramp_deg": 0.5, "A_max_mm2": 28.0}
    spec = _load(tmp_path, "pdsim_piston", d)
    r = run_case(geometry=spec, fluid="nitrogen", p_supply=5e5, rpm=1000.0, losses="none")
    assert r.converged and r.mass_flow_kg_s > 0


def test_a_default_wall_model_a_plenum_cannot_feed_names_the_flag_and_the_way_out(tmp_path, capsys):
    # a constant-volume chamber cannot feed the user machines' default Adair model: the message named a file key
    # (losses.heat_model) the file does not have
    from expander_sim.cli import main

    d = copy.deepcopy(_data("pdsim_piston"))
    d["chambers"][0]["volume"] = {"type": "table", "theta_deg": [0.0, 90.0, 180.0, 270.0], "V_cc": [20.0] * 4}
    f = tmp_path / "plenum.toml"
    f.write_text(dump(d))
    args = ["run", "--geometry", str(f), "--fluid", "nitrogen", "--p", "5bar", "--rpm", "1000"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("expsim: error: heat-model: 'adair' is not allowed") and "--losses leakage,friction" in err
    assert main(args + ["--losses", "leakage,friction"]) == 0


def test_a_calibrated_value_out_of_range_names_its_file_and_section(tmp_path, monkeypatch):
    """A valve file's [calibrated] value beyond its entry's range was named 'calibration.solenoid_k_close_delay',
    neither the file nor the section it was written in (an outside probe); a params override names params."""
    import re

    from factories import data_root_copy

    from expander_sim.api import run_case
    from expander_sim.paths import data_root

    text = (data_root() / "valves" / "solenoid.toml").read_text()
    line = re.search(r"(?m)^k_close_delay = .*$", text[text.index("[calibrated]"):]).group(0)
    data_root_copy(tmp_path, monkeypatch, {"valves/solenoid.toml": (line, "k_close_delay = 50")})
    with pytest.raises(InputError) as e:
        run_case(geometry="uniflow", fluid="nitrogen")
    assert e.value.field == "valves/solenoid.toml: calibrated.k_close_delay", str(e.value)
    monkeypatch.delenv("EXPSIM_DATA")
    with pytest.raises(InputError) as e:
        run_case(geometry="uniflow", fluid="nitrogen", params={"h_cond": 1e9})
    assert e.value.field == "params.h_cond"


def test_machine_entry_for_a_parameter_its_valve_does_not_read(tmp_path):
    """A uni-flow's [calibration.injector_d_orifice_mm]: the injector's orifice is the solenoid's scaled by its
    flow_ratio, so the entry would change nothing; refused naming it (an outside probe ran it unchanged)."""
    d = copy.deepcopy(_data("uniflow"))
    d["calibration"]["injector_d_orifice_mm"] = {"value": 0.1, "min": 0.05, "max": 1.0}
    with pytest.raises(InputError) as e:
        _load(tmp_path, "uniflow", d)
    assert e.value.field == "uniflow.toml: calibration.injector_d_orifice_mm", str(e.value)
    assert "from its reference valve (solenoid)" in str(e.value) and "\n" not in str(e.value)

