"""Measured valve timing tables (``valves/timings/*.csv``): lookup by fluid, supply pressure and speed.

A row gives the *commanded* open angle before TDC and close angle after TDC [crank deg] at one speed,
fluid and nominal supply pressure. Lookup rules (documented in the returned ``source`` string):
* fluid: water/steam use the ``steam`` rows; every other fluid uses the ``nitrogen`` rows (the gas tests);
* supply pressure: the tabulated pressure nearest to the requested one (10 or 15 bar);
* speed: linear interpolation in rpm between tabulated speeds; outside the table the end value is held.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..csv_text import numbered_rows
from ..errors import InputError

STEAM_NAMES = {"water", "steam", "h2o"}
COLUMNS = ("rpm", "fluid", "p_supply_bar", "open_before_tdc_deg", "close_after_tdc_deg")  # and source
GROUPS = ("steam", "nitrogen")  # a table's fluid column: the timings of the steam tests and of the gas tests


def fluid_group(fluid_name: str | None) -> str:
    """'steam' for water/steam, else 'nitrogen' (gas timing columns)."""
    return "steam" if (fluid_name or "").strip().lower() in STEAM_NAMES else "nitrogen"


@dataclass(frozen=True)
class TimingTable:
    name: str
    rows: tuple[dict, ...]

    @classmethod
    def from_csv(cls, path: str | Path) -> "TimingTable":
        """The table of a CSV file, checked: every row's numbers finite (speed and pressure > 0), its fluid one of
        the two timing groups, one row per (fluid, pressure, speed); a bad cell is one line naming the file, its
        line and the column."""
        path = Path(path)
        if not path.is_file():
            raise InputError("timing_table", str(path), "an existing CSV file in valves/timings/")
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise InputError("timing_table", str(path), f"a readable CSV file ({exc.strerror})") from None
        header, numbered = numbered_rows(raw, f"timing table {path.name}")
        lacking = [c for c in COLUMNS if c not in header]
        if lacking and header:
            raise InputError(f"{path.name}: header", ",".join(header),
                             "the columns " + ",".join(COLUMNS) + ",source (lacking " + ", ".join(lacking) + ")")
        rows, seen = [], {}
        for line, r in numbered:
            where = f"{path.name} line {line}"
            if any(r.get(c) is None for c in COLUMNS) or None in r:  # a short row, or cells beyond the header's
                cells = [v or "" for k, v in r.items() if k is not None] + list(r.get(None) or [])
                raise InputError(where, ",".join(cells), f"the {len(header)} cells of the header ({','.join(header)})")
            row = {"fluid": r["fluid"].strip().lower(), "source": (r.get("source") or "").strip()}
            for col, key in (("rpm", "rpm"), ("p_supply_bar", "p_supply_bar"), ("open_before_tdc_deg", "open"),
                             ("close_after_tdc_deg", "close")):
                positive = key in ("rpm", "p_supply_bar")
                try:
                    v = float(r[col])
                except ValueError:
                    v = math.nan
                if not math.isfinite(v) or (positive and not v > 0.0):
                    raise InputError(f"{where}: {col}", r[col].strip(), "a finite number" + (" > 0" if positive else "")
                                     + (" (rpm)" if key == "rpm" else " (bar)" if positive else " (crank deg)"))
                row[key] = v
            if row["fluid"] not in GROUPS:
                raise InputError(f"{where}: fluid", r["fluid"].strip(), "one of " + ", ".join(GROUPS)
                                 + " (the timing groups: steam for water, nitrogen for every gas)")
            k = (row["fluid"], row["p_supply_bar"], row["rpm"])
            if k in seen:
                raise InputError(where, f"{k[0]} {k[1]:g} bar {k[2]:g} rpm", f"one row per fluid, pressure and speed "
                                 f"(line {seen[k]} has the same)")
            seen[k] = line
            rows.append(row)
        if not rows:
            raise InputError(path.name, "no rows", "at least one timing row")
        return cls(path.stem, tuple(rows))

    def speeds(self, fluid_name: str | None = None) -> list[float]:
        grp = fluid_group(fluid_name) if fluid_name else None
        return sorted({r["rpm"] for r in self.rows if grp is None or r["fluid"] == grp})

    def lookup(self, fluid_name: str | None, p_supply: float, rpm: float) -> tuple[float, float, str]:
        """(open_before_tdc_deg, close_after_tdc_deg, source) for the operating point; p_supply [Pa]."""
        grp = fluid_group(fluid_name)
        rows = [r for r in self.rows if r["fluid"] == grp]
        note = ""
        if not rows:
            rows = list(self.rows)
            note = f"; no {grp} rows, used {rows[0]['fluid']}"
        if grp == "nitrogen" and (fluid_name or "").strip().lower() not in ("nitrogen", "n2", ""):
            note += f"; gas timings (nitrogen columns) used for {fluid_name}"
        ps = sorted({r["p_supply_bar"] for r in rows})
        p_bar = p_supply / 1e5
        p_sel = min(ps, key=lambda p: (abs(p - p_bar), p))
        rows = sorted((r for r in rows if r["p_supply_bar"] == p_sel), key=lambda r: r["rpm"])
        n = np.array([r["rpm"] for r in rows])
        o = np.array([r["open"] for r in rows])
        c = np.array([r["close"] for r in rows])
        op, cl = float(np.interp(rpm, n, o)), float(np.interp(rpm, n, c))
        if rpm in n:
            how = f"{rpm:g} rpm tabulated"
        elif rpm < n[0] or rpm > n[-1]:
            end = n[0] if rpm < n[0] else n[-1]
            how = f"{rpm:g} rpm outside {n[0]:g}..{n[-1]:g} rpm: held at the {end:g} rpm values"
        else:
            j = int(np.searchsorted(n, rpm))
            how = f"interpolated linearly between {n[j - 1]:g} and {n[j]:g} rpm"
        src = f"{self.name}.csv: {grp} {p_sel:g} bar, {how} ({rows[0]['source']}){note}"
        return op, cl, src
