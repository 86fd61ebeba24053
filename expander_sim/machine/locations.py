"""Where a machine's data files live: machines, valves and measured timing tables under the data root."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from ..paths import data_root


def geometries_dir() -> Path:
    return _under(data_root(), "geometries")


def valves_dir() -> Path:
    return _under(data_root(), "valves")


def timings_dir() -> Path:
    return _under(data_root(), "valves/timings")


@lru_cache(maxsize=64)
def _under(root: Path, sub: str) -> Path:
    # a path join is a few us of pathlib's Python, asked ~10 times a run with the same root
    return root / sub
