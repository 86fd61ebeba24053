"""The project's CSV text rules, one place for every table it reads (measured tables, valve timings): UTF-8
with or without a byte-order mark, ``#`` comment lines (indented too) and blank lines skipped, cells after a
comma's space read without it, each row with its line number in the file for the messages."""
from __future__ import annotations

import csv
import io
from typing import Iterator

from .errors import InputError


def numbered_rows(raw: bytes, label: str) -> tuple[list[str], Iterator[tuple[int, dict]]]:
    """The header and the (line number, row dict) pairs of a CSV file's bytes; ``label`` names the file in the
    InputError of a byte that is not UTF-8. A row's cells beyond the header are under the key None (csv)."""
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark (some Windows editors write one) is not data
    except UnicodeDecodeError as exc:
        raise InputError(label, f"byte {exc.start}", "UTF-8 text") from None
    with io.StringIO(text, newline="") as fh:
        numbered = [(i, ln) for i, ln in enumerate(fh, 1) if ln.strip() and not ln.lstrip().startswith("#")]
    reader = csv.DictReader([ln for _, ln in numbered], skipinitialspace=True)  # "a, b" as "a,b"
    header = list(reader.fieldnames or [])

    def rows() -> Iterator[tuple[int, dict]]:
        for r in reader:  # a quoted cell may span lines: the row's number is its last line's
            yield numbered[min(reader.line_num, len(numbered)) - 1][0], r
    return header, rows()
