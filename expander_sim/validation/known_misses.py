"""Known misses: measured points the calibrated model does not get within its gate, with their error when
recorded and the likely cause (``validation_data/known_misses.csv``). tests/test_validation.py gates every
point; a listed point is a strict xfail with its cause as the reason: it fails the suite when a point
outside this list leaves its gate, and when a listed point comes inside it (rerun
``expsim validate --write-known-misses`` to drop it; the causes of the others are kept)."""
from __future__ import annotations

import csv
import io

from ..csv_text import numbered_rows
from ..durable import replace_files
from ..errors import InputError
from . import data

# issue 5: torque +-5 %, steam mass flow +-15 % (relative); issue 10: exhaust dryness +-0.02 (absolute)
GATE = {"torque": 0.05, "mass_flow": 0.15, "exhaust_quality": 0.02}
ABSOLUTE = ("exhaust_quality",)


def gate_error(quantity: str, r: dict) -> float | None:
    """The error a point's gate judges: relative for torque and mass flow (``error_sim``), absolute for the
    dryness (``error_abs``, sim - measured)."""
    return r.get("error_abs") if quantity in ABSOLUTE else r.get("error_sim")
COLUMNS = ["quantity", "machine", "inlet", "fluid", "p_supply_bar", "rpm", "error_pct", "likely_cause"]


def key(quantity: str, r: dict) -> tuple:
    """The identity of a measured point: quantity, machine, inlet, fluid, supply pressure [bar], speed."""
    return (quantity, r["machine"], r["inlet"], r["fluid"], float(r["p_supply_bar"]), int(r["rpm"]))


#: the measured points a known miss may name, by quantity: the table that measured them, and its rows
_MEASURED = {"torque": ("torque.csv", lambda: data.load_torque(status="measured")),
             "mass_flow": ("mass_flow.csv (flag m)", lambda: data.load_mass_flow(flag="m")),
             "exhaust_quality": ("dryness.csv", data.load_dryness)}


def load_known_misses(check: bool = True) -> dict[tuple, dict]:
    """The listed misses by :func:`key`; each row as in the file (``likely_cause``, ``error_pct``). With ``check``,
    a row that names no measured point (a speed not tabulated, a fluid never validated) is refused: it would gate
    nothing (:func:`write_known_misses` reads without it: it is what refreshes such a list)."""
    path = data.data_dir() / "known_misses.csv"
    if not path.exists():
        return {}
    rows = {key(r["quantity"], r): r for r in data.read_csv("known_misses")}
    if not check:
        return rows
    points = {q: {key(q, m) for m in load()} for q, (_file, load) in _MEASURED.items()}
    for k in rows:
        if k not in points[k[0]]:
            raise InputError("known_misses.csv", f"{k[0]} {k[1]}/{k[2]} {k[3]} {k[4]:g} bar {k[5]} rpm",
                             f"a measured point of its quantity (a row of {_MEASURED[k[0]][0]})")
    return rows


def _raw_rows() -> list[dict]:
    """The file's rows as the text it holds (a number read and written again could change its spelling)."""
    path = data.data_dir() / "known_misses.csv"
    if not path.exists():
        return []
    return [r for _, r in numbered_rows(path.read_bytes(), "validation data file known_misses.csv")[1]]


def write_known_misses(torque_records: list[dict], mass_records: list[dict],
                       dryness_records: list[dict] | None = None) -> int:
    """Write today's misses (``compare`` records) with the causes already listed; return how many. The rows
    of machines the records do not cover (``validate --machine counterflow``) are kept as they are."""
    old = load_known_misses(check=False)
    covered = {r["machine"] for recs in (torque_records, mass_records, dryness_records or []) for r in recs}
    rows = [r for r in _raw_rows() if r["machine"] not in covered]
    for quantity, recs in (("torque", torque_records), ("mass_flow", mass_records),
                           ("exhaust_quality", dryness_records or [])):
        for r in recs:
            e = gate_error(quantity, r)
            if r.get("status", "measured") == "withheld":
                continue
            if e is not None and abs(e) <= GATE[quantity]:
                continue
            k = key(quantity, r)
            cause = old.get(k, {}).get("likely_cause") or "to be analysed"
            rows.append({"quantity": quantity, "machine": r["machine"], "inlet": r["inlet"], "fluid": r["fluid"],
                         "p_supply_bar": r["p_supply_bar"], "rpm": r["rpm"],
                         "error_pct": "failed" if e is None else f"{100 * e:.2f}", "likely_cause": cause})
    path = data.data_dir() / "known_misses.csv"
    with io.StringIO(newline="") as f:
        f.write("# Measured points outside their gate (torque +-5 %, steam mass flow +-15 %, exhaust dryness +-0.02) with\n"
                "# the calibrated model: error (sim - measured)/|measured| in percent (dryness: sim - measured in\n"
                "# percentage points of x) and the likely cause. Written by\n"
                "# `expsim validate --write-known-misses`; the causes are kept when it is rerun.\n")
        w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows({c: r.get(c, "") for c in COLUMNS} for r in rows)
        replace_files({path: f.getvalue()}, "write-known-misses")
    return len(rows)
