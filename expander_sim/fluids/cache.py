"""On-disk cache of built property tables (.npz, one file per fluid/ranges/resolution/format/CoolProp)."""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

from .kernels import FluidTable

#: bump when the table layout or the build recipe changes: old cache files are then ignored
TABLE_FORMAT = 3


def cache_dir() -> Path:
    """Cache directory: $EXPSIM_CACHE if set, else ~/.cache/expsim (created on demand)."""
    env = os.environ.get("EXPSIM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "expsim"


def coolprop_version() -> str:
    """Installed CoolProp version, read from package metadata (no CoolProp import: that costs seconds)."""
    try:
        return metadata.version("CoolProp")
    except metadata.PackageNotFoundError:
        return "unknown"


def needs_compile(dispatcher) -> bool:
    """True if the @njit ``dispatcher`` has no compiled version in memory and none in Numba's disk cache
    (NUMBA_CACHE_DIR): its first call will compile it.

    Reads the cache index file of numba.core.caching.IndexDataCacheFile; if that layout is not found,
    says False: a missing first-run notice is better than a wrong one."""
    if dispatcher.overloads:
        return False
    try:
        index = dispatcher._cache._cache_file._index_path
    except AttributeError:
        return False
    return not os.path.exists(index)


def cache_path(name: str, ranges: dict) -> Path:
    """File of the table of fluid ``name`` (CoolProp name) built over ``ranges`` (incl. n_grid)."""
    blob = json.dumps({"fluid": name, "ranges": {k: float(v) for k, v in sorted(ranges.items())},
                       "format": TABLE_FORMAT, "coolprop": coolprop_version()}, sort_keys=True)
    key = hashlib.sha256(blob.encode()).hexdigest()[:20]
    return cache_dir() / f"{name}-{key}.npz"


def load(path: Path) -> FluidTable | None:
    """Table stored at ``path``, or None if missing or unreadable (it is then rebuilt)."""
    z = load_arrays(path, tuple(FluidTable.__annotations__))
    if z is None:
        return None
    fields = {}
    for f, ann in FluidTable.__annotations__.items():
        ann = getattr(ann, "__forward_arg__", ann)
        ann = getattr(ann, "__name__", ann)
        a = z[f]
        if ann == "float":
            fields[f] = float(a)
        elif ann == "int":
            fields[f] = int(a)
        else:
            fields[f] = np.ascontiguousarray(a)
    return FluidTable(**fields)


def load_arrays(path: Path, names: tuple[str, ...]) -> dict[str, np.ndarray] | None:
    """The arrays ``names`` of the .npz at ``path`` (:func:`save_arrays`), or None if it is missing,
    unreadable or lacks one of them."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {n: z[n] for n in names}
    except (OSError, KeyError, ValueError, EOFError):
        return None


def save(path: Path, tab: FluidTable) -> None:
    """Write ``tab`` atomically (:func:`save_arrays`)."""
    save_arrays(path, **tab._asdict())


def save_arrays(path: Path, **arrays) -> None:
    """Write an .npz of ``arrays`` atomically (temp file in the same directory + os.replace), so that
    concurrent processes never see a half-written cache file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
