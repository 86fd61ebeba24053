"""Machines from TOML data: :func:`load_machine` -> :class:`MachineSpec` -> ``sample(op)`` ->
:class:`SampledMachine` (the arrays the solver needs at one operating point).

Data files: built-in machines are ``geometries/<name>.toml``; valves ``valves/<name>.toml``; measured
timings ``valves/timings/<table>.csv``, all under the data root (:func:`expander_sim.paths.data_root`). Units in the files are those named in each key's suffix
(``_mm``, ``_cc``, ``_deg``, ``_ms``, ``_mm2``); everything is SI after loading.
"""
from __future__ import annotations

import copy
import hashlib
import math
import os
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InputError
from ..parameter import Parameter, check_range, is_number
from .builders import BUILDERS
from .files import FileNumbers, calibration_entry, check_once, find_valve_file, load_valve_file, read_toml, valve_label
from .locations import geometries_dir, timings_dir
from .sampled import DEFAULT_DEG_PER_POINT, OperatingPoint, SampledMachine
from .file_check import check_machine_file, unused_valve_parameter
from .schema import ALL, RPM_RANGE



# ----------------------------------------------------------------------------------------- the spec
class MachineSpec:
    """A machine described by a TOML file. ``sample(op)`` builds its arrays for one operating point."""

    TYPES = ALL

    def __init__(self, data: dict, path: Path):
        self.path = Path(path)
        self.label = self.path.name
        self.data = data
        # the schema (machine/schema.py), before anything reads it; besides the data it reads whether the timing
        # tables the file names exist, in the data root of now
        tables = _timing_files(data)
        check_once("machine file", self.label, (data, tables), lambda: check_machine_file(self.label, data))
        self.name = str(data.get("name", self.path.stem))
        self.type = data["type"]
        self.inlets = list(data["inlets"])
        self.valves: dict[str, dict] = {}
        self.calibration: dict[str, Parameter] = {}
        self.source_files: list[Path] = [self.path]  # the files this machine was read from (source_digest)
        self._load_valves()
        for name, d in (data.get("calibration") or {}).items():
            self.calibration[name] = calibration_entry(self.label, name, d)
        self._builder = BUILDERS[self.type]
        # build once at a nominal point so that a bad file fails at load time, not at the first run (what the
        # build reads: the data, its valves and the timing tables, cached per process by their directory)
        check_once("nominal build", self.label, (data, self.valves, tables), lambda: self._builder.check(self))

    # valves referenced by the machine: their calibration parameters become the machine's, prefixed
    def _load_valves(self) -> None:
        # each listed file under the valve name it declares (``name``; default its file name's stem), so that
        # a path to a user's own copy of a valve stands for that valve: "my/solenoid_hot.toml" with
        # name = "solenoid" is this machine's solenoid, and an injector's reference valve too
        listed = []  # (index, entry, the valve it is)
        for i, n in enumerate(self.data.get("valve_files", [])):
            where = f"{self.label}: valve_files[{i}]"
            vd = load_valve_file(n, self.path.parent, where)
            if vd["name"] in self.valves:
                raise InputError(where, n, f"one file per valve (another entry is already the {vd['name']!r} valve)")
            self.valves[vd["name"]] = vd
            listed.append((i, n, vd["name"]))
            self.source_files.append(find_valve_file(n, self.path.parent))
        for _i, n, name in listed:
            ref = self.valves[name].get("reference_valve")
            if ref and ref not in self.valves:
                self.valves[ref] = load_valve_file(
                    ref, self.path.parent, f"{valve_label(find_valve_file(n, self.path.parent))}: reference_valve")
                self.source_files.append(find_valve_file(ref, self.path.parent))
        used = set(self.inlets) | {self.data.get("exhaust_valve")} | {v.get("reference_valve") for v in self.valves.values()}
        for i, n, name in listed:
            if name not in used:
                exhaust = self.data.get("exhaust_valve")
                raise InputError(f"{self.label}: valve_files[{i}]", n, f"a valve this machine uses: its file names it "
                                 f"{name!r}, and the machine's inlets are {', '.join(self.inlets)}"
                                 + (f" with exhaust valve {exhaust}" if exhaust else "")
                                 + " (a valve file's `name` says which valve it is)")
        for vname, vd in self.valves.items():
            for pname, d in (vd.get("calibration") or {}).items():
                self.calibration[f"{vname}_{pname}"] = calibration_entry(f"valves/{vname}.toml", pname, d)
        for name in (self.data.get("calibration") or {}):  # the machine's own entries for its valves' parameters
            for vname, vd in self.valves.items():
                unused = (unused_valve_parameter(name[len(vname) + 1:], vd.get("reference_valve"))
                          if name.startswith(f"{vname}_") else None)
                if unused:
                    raise InputError(f"{self.label}: calibration.{name}", "a table", unused)

    def source_digest(self) -> str:
        """sha256 of the files the machine was read from (its own, its valves'; the valves' timing tables):
        a run of it depends on their content, not on their names."""
        h = hashlib.sha256()
        files = list(self.source_files) + sorted(timings_dir().glob("*.csv"))
        for f in files:
            h.update(f"{Path(f).name}\0".encode())
            h.update(Path(f).read_bytes() if Path(f).is_file() else b"")  # a file's data; a dict spec has none
            h.update(b"\0")
        return h.hexdigest()

    def params(self) -> FileNumbers:
        return FileNumbers(self.label, self.data, self.calibration, self.type)

    @property
    def cycle_deg(self) -> float:
        return float(self._builder.cycle_deg(self))

    def default_inlet(self) -> str:
        return self.inlets[0]

    def tested_rpm(self, inlet: str | None = None) -> list[float]:
        """Speeds at which the thesis tested this machine with this inlet [rpm] (``[tested_rpm]``)."""
        inlet = self._check_inlet(inlet)
        tr = self.data.get("tested_rpm", {})
        v = tr.get(inlet) if isinstance(tr, dict) else None
        if not v:
            raise InputError(f"{self.label}: tested_rpm.{inlet}", "missing", "a list of speeds [rpm]")
        return [float(x) for x in v]

    def calibration_parameters(self) -> dict[str, Parameter]:
        """name -> Parameter (value, min, max, unit, source) of every parameter calibration may move."""
        return dict(self.calibration)

    def with_params(self, *, where_of: Callable[[str], str] | None = None, **values: float) -> "MachineSpec":
        """A copy with calibration parameters replaced (each checked against its [min, max]); ``where_of(name)``
        names where a value came from in the error (default: the parameter's calibration entry)."""
        new = copy.copy(self)
        new.calibration = dict(self.calibration)
        for k, v in values.items():
            if k not in new.calibration:
                raise InputError("calibration parameter", k, "one of " + ", ".join(sorted(new.calibration))
                                 if new.calibration else f"none: {self.label} has no [calibration] entries")
            field = where_of(k) if where_of else f"{self.label}: value of calibration.{k}"
            new.calibration[k] = new.calibration[k].with_value(v, field)
        return new

    def valve_calibrated_values(self) -> dict[str, float]:
        """The values the joint calibration wrote into the machine's valve files (``[calibrated]`` of
        valves/<valve>.toml, prefixed like the valve's parameters: ``solenoid_k_close_delay``): one valve
        type, one set of values on every machine that carries it (validation/joint.py)."""
        out = {}
        for vname, vd in self.valves.items():
            for k, v in (vd.get("calibrated") or {}).items():
                if f"{vname}_{k}" in self.calibration and is_number(v):
                    out[f"{vname}_{k}"] = float(v)
        return out

    def calibrated_values(self, inlet: str | None = None) -> dict[str, float]:
        """The calibrated values of this machine and inlet: its valves' jointly fitted ones, overridden by
        the machine file's ``[calibrated.<inlet>]`` (written by ``expsim calibrate``)."""
        inlet = self._check_inlet(inlet)
        block = (self.data.get("calibrated") or {}).get(inlet) or {}
        own = {k: float(v) for k, v in block.items() if k in self.calibration and is_number(v)}
        return {**self.valve_calibrated_values(), **own}

    def for_inlet(self, inlet: str | None = None) -> "MachineSpec":
        """A copy carrying the calibrated values of this inlet's machine-and-valve pair."""
        inlet = self._check_inlet(inlet)
        vals = self.calibrated_values(inlet)
        # a value out of its entry's range: the file and section it was written in (the machine's own block wins)
        where = {f"{v}_{k}": f"valves/{v}.toml: calibrated.{k}" for v, vd in self.valves.items()
                 for k in (vd.get("calibrated") or {})}
        where.update({k: f"{self.label}: calibrated.{inlet}.{k}"
                      for k in ((self.data.get("calibrated") or {}).get(inlet) or {})})
        return self.with_params(where_of=where.__getitem__, **vals) if vals else self

    def _check_inlet(self, inlet: str | None) -> str:
        if inlet is None:
            return self.default_inlet()
        if inlet not in self.inlets:
            raise InputError("inlet", inlet, f"one of {', '.join(self.inlets)} for {self.name}")
        return inlet

    def _check_op(self, op: OperatingPoint) -> str:
        check_range("rpm", op.rpm, *RPM_RANGE, unit="rpm")
        for flag, f in (("p", "p_supply"), ("p-exhaust", "p_exhaust")):  # named by the flags
            check_range(flag, getattr(op, f), 0.0, unit="Pa", lo_open=True)
        for flag in ("open", "close"):  # named by the flags --open / --close; the valve's own period
            if getattr(op, f"{flag}_deg") is not None:  # is checked with the timing (builders.common)
                check_range(flag, getattr(op, f"{flag}_deg"), -self.cycle_deg, self.cycle_deg, unit="crank deg")
        return self._check_inlet(op.inlet)

    def sample(self, op: OperatingPoint, n_grid: int | None = None) -> SampledMachine:
        """Sample the machine at the operating point on ``n_grid`` points (default 0.25 shaft deg)."""
        inlet = self._check_op(op)
        cyc_deg = self.cycle_deg
        if n_grid is None:
            n_grid = int(round(cyc_deg / DEFAULT_DEG_PER_POINT))
        if isinstance(n_grid, bool) or not isinstance(n_grid, (int, np.integer)) or not 16 <= n_grid <= 2_000_000:
            raise InputError("n_grid", n_grid, "an integer in [16, 2000000]")
        cyc = math.radians(cyc_deg)
        theta = np.arange(int(n_grid)) * (cyc / int(n_grid))
        sm = self._builder.sample(self, op, inlet, theta, cyc)
        for p in sm.paths:
            if p.CA.shape != theta.shape or not np.all(np.isfinite(p.CA)) or p.CA.min() < 0:
                raise RuntimeError(f"internal: path {p.name} of {self.name} has a bad CA row")
        return sm

    def __repr__(self) -> str:
        return f"MachineSpec({self.name!r}, type={self.type!r}, inlets={self.inlets}, path={str(self.path)!r})"


def _timing_files(data: dict) -> tuple:
    """The timing tables a machine file names, each with whether its CSV exists, and their directory (the data
    root's): what its checks read from the disk besides the file itself."""
    where = timings_dir()
    named = (data.get("timing_tables") if isinstance(data, dict) else None) or {}
    names = sorted({v for v in named.values() if isinstance(v, str)}) if isinstance(named, dict) else []
    return str(where), tuple((v, (where / f"{v}.csv").is_file()) for v in names)


def builtin_machines() -> list[str]:
    return sorted(p.stem for p in geometries_dir().glob("*.toml"))


def load_machine(name_or_path: str) -> MachineSpec:
    """Load a built-in machine (``uniflow``, ``counterflow``, ``wankel``, ``pdsim_piston``) or a TOML file."""
    if not isinstance(name_or_path, (str, os.PathLike)) or not str(name_or_path).strip():
        raise InputError("geometry", name_or_path, "a machine name or a path to a TOML file")
    s = str(name_or_path)
    p = Path(s)
    if p.suffix == ".toml" or os.sep in s or "/" in s:
        if not p.is_file():
            raise InputError("geometry", s, "an existing machine TOML file")
    else:
        p = geometries_dir() / f"{s}.toml"
        if not p.is_file():
            known = builtin_machines()
            raise InputError("geometry", s, ("one of " + ", ".join(known) if known else
                                             f"a machine of {geometries_dir()} (it holds none)") + " or a path to a TOML file")
    return MachineSpec(read_toml(p, "geometry"), p)
