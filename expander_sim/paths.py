"""Where the data files live: machines (``geometries/``), valves (``valves/``), measured tables
(``validation_data/``).

Order: the ``EXPSIM_DATA`` environment variable; the repository the package runs from (a source
checkout or an editable install); the copy shipped inside an installed wheel (``expander_sim/_data``,
made by ``setup.py`` at build time, so that the top-level folders stay the one source of truth).
"""
from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

DATA_DIRS = ("geometries", "valves", "validation_data")


#: this package's directory, resolved once (resolving it costs 0.4 ms, asked for several times per run)
_HERE = Path(__file__).resolve().parent


def data_root() -> Path:
    env = os.environ.get("EXPSIM_DATA")
    if env:
        if not os.path.isdir(env):  # else every machine name "is not one of" an empty list
            from .errors import InputError

            raise InputError("EXPSIM_DATA", env, "a directory holding " + ", ".join(f"{d}/" for d in DATA_DIRS)
                             + " (or unset: the data shipped with expsim)")
        return Path(env)
    return _package_root()


@lru_cache(maxsize=1)
def _package_root() -> Path:
    # where the package itself runs from does not change while it runs: found once (a run asks ~10 times, and
    # each stat and path join is ~5 us of Python); EXPSIM_DATA, which a process may set, is read every time
    if (_HERE.parent / "geometries").is_dir():
        return _HERE.parent
    return _HERE / "_data"
