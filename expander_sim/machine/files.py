"""The machine layer's files: where machines, valves and timing tables live, reading a TOML file with
errors that name it, and number lookup in a machine file with range checks."""
from __future__ import annotations

import hashlib
import pickle
import tomllib
from pathlib import Path
from typing import Callable

from ..errors import InputError
from ..parameter import Parameter, check_range
from .file_check import check_valve_file
from .locations import valves_dir
from .schema import check_number, key_of


# parsed files by their bytes: a machine's files are read at every run (a validation makes ~660), 1 ms a
# parse against 10 us to read them; kept pickled, so that every caller gets a dict of its own (20 us a copy)
_PARSED: dict[bytes, bytes] = {}


# the checks a file's data has passed, by that data: the same data under the same name passes the same checks,
# so a machine loaded again (each run_case by name) skips its schema and nominal-point checks, 1-3 ms of a 4-50
# ms case. The spec is still built from whatever files each load resolves; only a repeated check is skipped.
_PASSED: set[bytes] = set()


def check_once(what: str, label: str, inputs: tuple, check: Callable[[], None]) -> None:
    """Run the check ``what``, ``check()`` (which raises on bad data), unless it has passed before on equal
    ``inputs``: everything it reads, with ``label``, the name its messages and rules use. Inputs that do not
    pickle are checked every time."""
    try:
        key = hashlib.sha256(pickle.dumps((what, label, inputs), protocol=5)).digest()
    except Exception:  # noqa: BLE001 - an object pickle refuses: no memo, the check runs (below, not in here,
        key = None     # so that its error does not carry the pickling one as its context)
    if key is not None and key in _PASSED:
        return
    check()
    if key is None:
        return
    if len(_PASSED) >= 1024:
        _PASSED.clear()
    _PASSED.add(key)


def read_toml(path: Path, label: str) -> dict:
    try:
        with open(path, "rb") as f:
            raw = f.read()
        known = _PARSED.get(raw)
        if known is not None:
            return pickle.loads(known)
        d = tomllib.loads(raw.decode("utf-8-sig"))  # a byte-order mark (some Windows editors write one) is not data
        if len(raw) < 1 << 18:  # machine and valve files are a few kB: at most 128 x 256 kB kept
            if len(_PARSED) > 128:
                _PARSED.clear()
            _PARSED[raw] = pickle.dumps(d)
        return d
    except FileNotFoundError as exc:
        raise InputError(label, str(path), "an existing TOML file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(label, str(path), f"valid TOML ({str(exc).splitlines()[0]})") from exc
    except UnicodeDecodeError as exc:
        raise InputError(label, str(path), f"a UTF-8 text file (TOML; byte {exc.start} is not UTF-8)") from None
    except OSError as exc:  # a directory, no permission, a file that cannot be read (/proc/self/mem)
        raise InputError(label, str(path), f"a readable TOML file ({exc.strerror})") from None


def calibration_entry(label: str, name: str, d) -> Parameter:
    """A ``[calibration.<name>]`` table (value, min, max, unit, source) as a checked Parameter."""
    where = f"{label}: calibration.{name}"
    if not isinstance(d, dict):
        raise InputError(where, d, "a table with value, min, max, source")
    for k in ("value", "min", "max"):
        if k not in d:
            raise InputError(f"{where}.{k}", "missing", "a number")
        check_range(f"{where}.{k}", d[k])
    lo, hi = float(d["min"]), float(d["max"])
    check_range(f"{where}.min", lo, hi=hi)
    check_range(f"{where}.value", d["value"], lo, hi)
    return Parameter(float(d["value"]), lo, hi, str(d.get("unit", "-")), str(d.get("source", "")))


class FileNumbers:
    """Number lookup over the machine's sections and its calibration table, with the range and default
    each key has in the schema (machine/schema.py SECTIONS: the one place the ranges are written)."""

    def __init__(self, label: str, data: dict, calibration: dict, machine_type: str):
        self.label = label
        self.data = data
        self.cal = calibration
        self.type = machine_type

    def num(self, section: str, key: str) -> float:
        """Value of ``key``: from ``[calibration.key]`` if present there, else ``[section].key`` (a number
        or a table with ``value``, or the schema's default); checked against the key's physical range."""
        spec = key_of(self.type, section, key)
        where = f"{self.label}: {section}.{key}"
        if key in self.cal:
            return check_range(f"{self.label}: calibration.{key}.value", self.cal[key].value, spec.lo, spec.hi,
                               lo_open=spec.lo_open)
        sec = self.data.get(section, {})
        if not isinstance(sec, dict):
            raise InputError(f"{self.label}: {section}", sec, "a table")
        if key not in sec:
            if spec.default is not None:
                return float(spec.default)
            raise InputError(where, "missing", spec.allowed())
        return check_number(where, spec, sec[key])

    def str_(self, section: str, key: str, allowed: tuple[str, ...] | None = None,
             default: str | None = None) -> str:
        sec = self.data.get(section, {}) if section else self.data
        v = sec.get(key, default) if isinstance(sec, dict) else None
        where = f"{self.label}: {section + '.' if section else ''}{key}"
        if v is None:
            raise InputError(where, "missing", "one of " + ", ".join(allowed) if allowed else "a string")
        if not isinstance(v, str) or (allowed and v not in allowed):
            raise InputError(where, v, "one of " + ", ".join(allowed) if allowed else "a string")
        return v


def find_valve_file(name: str, here: Path) -> Path | None:
    """The valve TOML a machine file's ``name`` stands for (``valves/<name>.toml``, or next to the machine
    file in ``here``, or a path), or None."""
    cands = [here / name, Path(name)] if name.endswith(".toml") else [valves_dir() / f"{name}.toml",
                                                                     here / f"{name}.toml"]
    return next((c for c in cands if c.is_file()), None)


def valve_label(path: Path) -> str:
    """How messages name a valve file: ``valves/solenoid.toml`` for a built-in one, else its file name."""
    return f"valves/{path.name}" if path.parent == valves_dir() else path.name


def load_valve_file(name: str, here: Path, where: str = "valve_files") -> dict:
    """A valve TOML by name or path (:func:`find_valve_file`). ``where`` names the key that gave the name,
    with its file (``uniflow.toml: valve_files[0]``), for the error."""
    if not isinstance(name, str) or not name:
        raise InputError(where, name, "valve names such as \"solenoid\"")
    c = find_valve_file(name, here)
    if c is None:
        raise InputError(where, name, f"a valve in {valves_dir()} or a path to a valve TOML")
    d = read_toml(c, f"valve file {name}")
    label = valve_label(c)
    check_once("valve file", label, (d,), lambda: check_valve_file(label, d))
    d.setdefault("name", Path(name).stem)
    return d
