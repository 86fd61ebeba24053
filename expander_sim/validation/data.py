"""Loader for the HYSTOR measured data in ``validation_data/*.csv``.

Every file is a plain CSV (comment lines start with ``#``) described in
``validation_data/README.md``. Values keep the thesis's units (bar, rpm, N m, degrees, K, g/s),
as the column names say; convert to SI at the point of use.

Rows come back as ``list[dict]`` with typed values: numbers as ``float`` (``int`` for rpm),
empty cells as ``None``, the rest as ``str``. ``to_structured`` turns rows into a numpy structured
array (missing numbers become NaN).

The data directory is ``$EXPSIM_VALIDATION_DATA`` if set, else ``<repo>/validation_data``.
"""
from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..errors import InputError
from ..csv_text import numbered_rows
from ..paths import data_root
from .table_schema import FLUIDS, INLETS, MACHINES, check_rows  # noqa: F401 - the tables' names, here as before

FILES = {
    "torque": "torque.csv",
    "mass_flow": "mass_flow.csv",
    "dryness": "dryness.csv",
    "operating_conditions": "operating_conditions.csv",
    "other_measurements": "other_measurements.csv",
    "timings_uniflow_solenoid": "timings_uniflow_solenoid.csv",
    "timings_counterflow_solenoid": "timings_counterflow_solenoid.csv",
    "timings_wankel": "timings_wankel.csv",
    "timings_gt_dt": "timings_gt_dt.csv",
    "known_misses": "known_misses.csv",
}


_INT = {"rpm", "rpm_as_printed", "cycle_deg", "ref_tdc_deg"}
# columns kept as text even though they may look numeric
_STR = {
    "machine", "inlet", "fluid", "valve", "status", "source", "note", "flag", "unit", "unit_orig",
    "value_orig", "quantity", "kind", "arg_name", "dt_unit_as_printed", "speed_steps_rpm",
    "timing_file", "T_supply_basis", "p_back_basis", "T_wall_basis", "wall", "T_ambient_basis",
}


def read_toml_file(path: str | Path, field: str) -> dict:
    """One of validation_data's TOML files (uncertainty.toml, sqa_line.toml, joint_fit.toml), parsed; a file that
    cannot be read or parsed is one line naming ``field``. A byte-order mark is not data (as for the CSV tables and
    the machine files)."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(field, str(path), f"a readable TOML file ({str(exc).splitlines()[0]})") from None


def data_dir() -> Path:
    env = os.environ.get("EXPSIM_VALIDATION_DATA")
    if env:
        if not os.path.isdir(env):
            raise InputError("EXPSIM_VALIDATION_DATA", env, "a directory of the measured tables ("
                             + ", ".join(sorted(FILES.values())[:3]) + ", ...), or unset")
        return Path(env)
    return data_root() / "validation_data"


def _path(name: str) -> Path:
    if name in FILES:
        p = data_dir() / FILES[name]
        if not p.is_file():
            raise InputError("validation data file", str(p), "a measured table that exists (EXPSIM_VALIDATION_DATA "
                             "or EXPSIM_DATA names the directory holding it)")
        return p
    p = Path(name)
    if p.suffix == ".csv" and not p.is_absolute():
        p = data_dir() / p
    if not p.exists():
        raise InputError("validation data file", name, "one of " + ", ".join(sorted(FILES)))
    return p


def _convert(col: str, text: str) -> Any:
    text = text.strip()
    if text == "":
        return None
    if col in _STR:
        return text
    try:
        v = float(text)
    except ValueError:
        return text
    if col in _INT and v.is_integer():  # "300" and "300.0" alike; anything else stays as typed, for the checks
        return int(v)
    return v


def header_comments(name: str) -> list[str]:
    """The ``#`` comment lines at the top of a file (units, reference points)."""
    out = []
    with open(_path(name), newline="", encoding="utf-8") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            out.append(line[1:].strip())
    return out


#: path -> (the file's bytes, its typed rows): a validation run reads its series' conditions from
#: operating_conditions.csv, and parsing it again for each of the ~600 runs cost 2-3 ms each
_PARSED: dict[Path, tuple[bytes, list[dict]]] = {}


def read_csv(name: str) -> list[dict]:
    """All rows of a file (a key of ``FILES`` or a file name/path), typed: new dicts on every call, parsed
    again whenever the file's contents differ from the last parse."""
    path = _path(name)
    with open(path, "rb") as fh:
        raw = fh.read()
    hit = _PARSED.get(path)
    if hit is None or hit[0] != raw:
        hit = (raw, _parse_csv(name, raw))
        _PARSED[path] = hit
    return [dict(r) for r in hit[1]]


def _parse_csv(name: str, raw: bytes) -> list[dict]:
    """Typed rows of a table's bytes (csv_text's rules), checked against its schema (table_schema.py) where it
    has one."""
    label = FILES.get(name, Path(name).name)
    header, numbered = numbered_rows(raw, f"validation data file {label}")
    rows, lines = [], []
    for line, raw_row in numbered:
        if None in raw_row:
            raise InputError(f"{label} line {line}", raw_row[None], "no more cells than header columns")
        rows.append({k: _convert(k, v if v is not None else "") for k, v in raw_row.items()})
        lines.append(line)
    check_rows(name, label, rows, lines, header)
    return rows


def _match(value: Any, want: Any) -> bool:
    if isinstance(want, (list, tuple, set)):
        return any(_match(value, w) for w in want)
    if isinstance(want, (int, float)) and isinstance(value, (int, float)):
        return math.isclose(float(value), float(want), rel_tol=0, abs_tol=1e-9)
    return value == want


def _filter(rows: list[dict], **where: Any) -> list[dict]:
    where = {k: v for k, v in where.items() if v is not None}
    return [r for r in rows if all(_match(r.get(k), v) for k, v in where.items())]


def load_torque(machine=None, inlet=None, fluid=None, p_supply_bar=None, status=None) -> list[dict]:
    """Torque points: measured (``status='measured'``) and blind 15 bar N2 ones (``'withheld'``)."""
    return _filter(read_csv("torque"), machine=machine, inlet=inlet, fluid=fluid,
                   p_supply_bar=p_supply_bar, status=status)


def load_mass_flow(machine=None, inlet=None, fluid=None, p_supply_bar=None, flag=None) -> list[dict]:
    """Steam mass flows in kg/s; ``flag`` 'm' = measured, 'c' = calculated by the thesis."""
    return _filter(read_csv("mass_flow"), machine=machine, inlet=inlet, fluid=fluid,
                   p_supply_bar=p_supply_bar, flag=flag)


def load_dryness(machine=None, inlet=None) -> list[dict]:
    """SQA results: exhaust dryness fraction and the SQA pressure/temperature per rpm."""
    return _filter(read_csv("dryness"), machine=machine, inlet=inlet)


def load_operating_conditions(machine=None, inlet=None, fluid=None, p_supply_bar=None) -> list[dict]:
    return _filter(read_csv("operating_conditions"), machine=machine, inlet=inlet, fluid=fluid,
                   p_supply_bar=p_supply_bar)


def operating_conditions(machine: str, inlet: str, fluid: str, p_supply_bar: float) -> dict:
    """The one operating-conditions row of a test series."""
    rows = load_operating_conditions(machine, inlet, fluid, p_supply_bar)
    if len(rows) != 1:
        raise InputError("test series", (machine, inlet, fluid, p_supply_bar),
                         "a series listed in validation_data/operating_conditions.csv")
    return rows[0]


def load_timings(which: str, **where: Any) -> list[dict]:
    """``which``: 'uniflow_solenoid', 'counterflow_solenoid', 'wankel' or 'gt_dt'."""
    key = which if which.startswith("timings_") else "timings_" + which
    if key not in FILES:
        raise InputError("timings table", which, "uniflow_solenoid, counterflow_solenoid, wankel, gt_dt")
    return _filter(read_csv(key), **where)


def load_other_measurements(quantity=None, machine=None, **where: Any) -> list[dict]:
    return _filter(read_csv("other_measurements"), quantity=quantity, machine=machine, **where)


def series_keys(rows: Iterable[dict]) -> list[tuple]:
    """Sorted unique (machine, inlet, fluid, p_supply_bar) of some rows."""
    return sorted({(r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"]) for r in rows})


def to_structured(rows: list[dict], columns: list[str] | None = None) -> np.ndarray:
    """Rows as a numpy structured array: float columns (NaN for empty) or unicode strings."""
    if not rows:
        return np.zeros(0)
    columns = columns or list(rows[0])
    dtype = []
    for c in columns:
        vals = [r.get(c) for r in rows]
        if all(v is None or isinstance(v, (int, float)) for v in vals) and c not in _STR:
            dtype.append((c, "f8"))
        else:
            n = max([len(str(v)) for v in vals if v is not None] + [1])
            dtype.append((c, f"U{n}"))
    arr = np.zeros(len(rows), dtype=dtype)
    for i, r in enumerate(rows):
        for c, t in dtype:
            v = r.get(c)
            if t == "f8":
                arr[c][i] = np.nan if v is None else float(v)
            else:
                arr[c][i] = "" if v is None else str(v)
    return arr


def relative_error(sim: float, meas: float) -> float:
    """(sim - meas) / |meas|: the error convention of this project (not the thesis's)."""
    return (sim - meas) / abs(meas)


def gt_error_stats(rows: list[dict] | None = None, p_supply_bar: float | None = 10, tol: float = 0.05) -> dict:
    """GT-POWER's torque error recomputed as (GT - measured)/|measured| per series.

    Returns {"series": [{machine, inlet, fluid, p_supply_bar, n, n_within, mae, max_abs, errors}],
    "total": {n, n_within, mae}}; errors are fractions, ``n_within`` counts |error| <= tol.
    """
    rows = load_torque(p_supply_bar=p_supply_bar) if rows is None else rows
    pts = [r for r in rows if r.get("torque_measured_Nm") is not None and r.get("torque_gt_Nm") is not None]
    out = []
    allerr = []
    for key in series_keys(pts):
        sel = [r for r in pts if (r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"]) == key]
        errs = [(r["rpm"], relative_error(r["torque_gt_Nm"], r["torque_measured_Nm"])) for r in sel]
        e = np.array([x for _, x in errs])
        allerr.extend(e)
        out.append(dict(machine=key[0], inlet=key[1], fluid=key[2], p_supply_bar=key[3], n=len(e),
                        n_within=int(np.sum(np.abs(e) <= tol)), mae=float(np.mean(np.abs(e))),
                        max_abs=float(np.max(np.abs(e))), errors=errs))
    a = np.array(allerr)
    total = dict(n=len(a), n_within=int(np.sum(np.abs(a) <= tol)),
                 mae=float(np.mean(np.abs(a))) if len(a) else float("nan"))
    return {"series": out, "total": total}
