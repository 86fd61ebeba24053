"""The refits of a cross-validation kept on disk as they finish, so that a killed ``expsim validate --cross
--checkpoint FILE`` loses no finished refit and the same command resumes where it stopped.

A cross-validation is a handful of refits (one per left-out series; a joint refit takes minutes) and then
cheap runs with their values. Each finished refit is one JSON line of FILE (durable.AppendLog: written
whole or not at all). A line is reused only when its key matches: a digest of everything the refit's
numbers depend on (the fold, the budget, the torque targets, every source file of the package and every
data file of the machines, valves and measurements, and the numerical libraries' versions). Any change
there makes the refit run again rather than pass off an old number as today's; lines of other inputs stay
in the file and are not used.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Callable

from ..durable import AppendLog
from ..errors import InputError
from ..paths import DATA_DIRS, data_root

_PACKAGE = Path(__file__).resolve().parent.parent
_RECORD_START = '{"fold": '  # how every record line begins (RefitCheckpoint.fit writes the fold first)


def _library_versions() -> str:
    # from the installed distributions' metadata: importing CoolProp only to ask costs seconds
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for name in ("numpy", "scipy", "numba", "CoolProp"):
        try:
            out.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            out.append(f"{name} ?")
    return "; ".join(out)


def inputs_digest() -> str:
    """sha256 of the package's Python sources, the data directories' files (geometries, valves,
    validation_data) and the numerical libraries' versions: what a refit's numbers depend on besides its own
    arguments."""
    h = hashlib.sha256(_library_versions().encode())
    root = data_root()
    files = [("package", _PACKAGE, f) for f in sorted(_PACKAGE.rglob("*.py")) if "__pycache__" not in f.parts]
    files += [("data", root, f) for d in DATA_DIRS for f in sorted((root / d).rglob("*")) if f.is_file()]
    for where, base, f in files:
        h.update(f"{where}/{f.relative_to(base).as_posix()}\0".encode())
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _fit_digest(fit: dict) -> str:
    """sha256 of a refit record as written (its own key order): a line whose record was edited no longer matches."""
    return hashlib.sha256(json.dumps(fit).encode()).hexdigest()


class RefitCheckpoint:
    """Finished refits in FILE by key; :meth:`fit` returns a kept refit or runs and keeps a new one."""

    def __init__(self, path: str | os.PathLike, context: dict):
        """``context``: the settings every refit of this run shares (budget, targets, mode), in the key."""
        self.path = Path(path)
        self._base = hashlib.sha256((inputs_digest() + json.dumps(context, sort_keys=True)).encode()).hexdigest()
        self.kept: dict[str, dict] = {}
        self.reused = 0
        self.run = 0
        records: list[tuple[str, dict]] = []

        def ours(whole: str, cut: str) -> None:  # refit records, and (a crash mid-write) the start of one
            for n, line in enumerate(whole.splitlines(), 1):
                try:
                    rec = json.loads(line)
                    key, fit, digest = rec["key"], rec["fit"], rec.get("fit_sha256")
                    if not isinstance(fit, dict):
                        raise TypeError
                except (ValueError, KeyError, TypeError):
                    raise InputError("checkpoint", str(path), f"a new file or one written by `expsim validate "
                                     f"--cross --checkpoint` (line {n} is not a refit record)") from None
                if digest is None:  # an older version's record: not reused (its key would not match anyway)
                    continue
                if digest != _fit_digest(fit):  # edited by hand: its values would pass for a refit's
                    raise InputError("checkpoint", str(path), f"a file written by `expsim validate --cross "
                                     f"--checkpoint` (line {n}'s refit was edited: its digest does not match; "
                                     "remove that line to run its refit again)")
                records.append((key, fit))
            if cut and not _RECORD_START.startswith(cut[:len(_RECORD_START)]):
                raise InputError("checkpoint", str(path), "a new file or one written by `expsim validate --cross "
                                 "--checkpoint` (its last line is not a refit record)")

        self._log = AppendLog(self.path, ours, "checkpoint")
        for key, fit in records:
            self.kept.setdefault(key, fit)

    def key(self, fold: str) -> str:
        return hashlib.sha256((self._base + fold).encode()).hexdigest()

    def fit(self, fold: str, compute: Callable[[], dict]) -> dict:
        """The refit ``fold`` (a label naming what it fits) from FILE, else ``compute()``, kept in FILE."""
        k = self.key(fold)
        if k in self.kept:
            self.reused += 1
            return self.kept[k]
        fit = compute()
        # JSON keeps a float's shortest round-trip text: the values read back are the computed ones, bit for bit
        self._log.write(json.dumps({"fold": fold, "key": k, "fit": fit, "fit_sha256": _fit_digest(fit)}) + "\n")
        self.kept[k] = fit
        self.run += 1
        return fit

    def close(self) -> None:
        self._log.close()


def kept(checkpoint: RefitCheckpoint | None, fold: str, compute: Callable[[], dict]) -> dict:
    """``compute()``, through ``checkpoint`` when there is one."""
    return compute() if checkpoint is None else checkpoint.fit(fold, compute)
