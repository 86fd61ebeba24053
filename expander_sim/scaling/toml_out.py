"""Write machine data (the dict ``tomllib`` reads) back as a TOML file: the scaled machines of
``--write-machine``. Only what machine files use: tables, arrays of tables, strings, numbers, booleans,
lists of scalars."""
from __future__ import annotations

import json
import math
from pathlib import Path

from ..durable import replace_files


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)   # a JSON string is a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_scalar(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def _is_table(v) -> bool:
    return isinstance(v, dict)


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _flat(d: dict) -> bool:
    """A table written inline: only scalars and lists of scalars inside."""
    return all(not isinstance(v, dict) and not _is_table_array(v) for v in d.values())


def _emit(d: dict, prefix: str, out: list[str], array_item: bool = False) -> None:
    simple = [(k, v) for k, v in d.items() if not (_is_table(v) and not _flat(v)) and not _is_table_array(v)]
    nested = [(k, v) for k, v in d.items() if (_is_table(v) and not _flat(v)) or _is_table_array(v)]
    if prefix:
        out.append(f"\n[[{prefix}]]" if array_item else f"\n[{prefix}]")
    for k, v in simple:
        out.append(f"{_key(k)} = {_scalar(v)}")
    for k, v in nested:
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        if _is_table_array(v):
            for item in v:
                _emit(item, name, out, array_item=True)
        else:
            _emit(v, name, out)


def dumps(data: dict) -> str:
    """TOML text of ``data``; ``tomllib.loads(dumps(d)) == d`` for machine data."""
    out: list[str] = []
    top = {k: v for k, v in data.items() if not _is_table(v) and not _is_table_array(v)}
    rest = {k: v for k, v in data.items() if k not in top}
    _emit(top, "", out)
    for k, v in rest.items():
        if _is_table_array(v):
            for item in v:
                _emit(item, _key(k), out, array_item=True)
        else:
            _emit(v, _key(k), out)
    return "\n".join(out).lstrip("\n") + "\n"


#: the words of the header every machine file `expsim scale` writes carries: such a file may be replaced
SCALED_BY = "by expsim scale"


def write_machine(data: dict, path: str | Path, header: str = "") -> Path:
    """Write machine data to ``path`` (a comment ``header`` first) and return the path."""
    p = Path(path)
    text = "".join(f"# {line}\n" for line in header.splitlines()) + dumps(data)
    replace_files({p: text}, "write-machine")  # whole or not at all: a killed run leaves no half a machine
    return p
