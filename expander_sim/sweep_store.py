"""A sweep's CSV table on disk that survives being killed at any moment and resumes without duplicates.

Each row carries ``case_key``: every input of its point (:func:`case_key`), so a rerun of the same command
knows which points are done. A finished row is appended durably (durable.AppendLog: one ``write()`` of the
whole line, then fsync; a process killed at any instant, even by SIGKILL, leaves either the full line or
nothing of it, and a partial last line from a crash of the machine itself is cut off on resume). When
every point is in, the table is rewritten in the sweep's own order (write a temporary file, fsync, rename
over), so the final file does not depend on which worker finished first.
"""
from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Callable, Iterable

from .durable import AppendLog, fsync_dir
from .errors import InputError

KEY_COLUMN = "case_key"


def case_key(inputs: dict) -> str:
    """The canonical text of a point's inputs: sorted names, floats in shortest round-trip form, None as
    empty. Two points with the same key are the same computation."""
    parts = []
    for k in sorted(inputs):
        v = inputs[k]
        if v is None:
            continue  # an unset input is its default, the same as not naming it
        parts.append(f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}")
    return ";".join(parts)


#: the input of a case_key that names the machine files' content (cli.cmd_sweep), not the point
MACHINE_KEY = "machine_sha256"


def _point_of(key: str) -> str:
    """A row's key without the machine files' digest: the point it answers, whatever version of the machine."""
    return ";".join(p for p in key.split(";") if not p.startswith(f"{MACHINE_KEY}="))


def _line(columns: list[str], row: dict) -> str:
    buf = io.StringIO()
    csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n").writerow(row)
    return buf.getvalue()


class SweepStore:
    """The rows of one CSV file, keyed by ``case_key``; open it, :meth:`append` rows, :meth:`finish`."""

    def __init__(self, path: str | os.PathLike, columns: list[str],
                 check_row: Callable[[dict], str | None] = lambda row: None):
        self.path = Path(path)
        self.columns = list(columns) if KEY_COLUMN in columns else list(columns) + [KEY_COLUMN]
        self.rows: dict[str, dict] = {}   # key -> row as read back (strings), first occurrence wins
        self._check_row = check_row       # what is wrong with a row read back (an edited cell), or None
        self._open()

    def _open(self) -> None:
        header = ",".join(self.columns) + "\n"

        def ours(whole: str, cut: str) -> None:  # this sweep's header first, or (a crash mid-header) a piece of it
            if (whole and not whole.startswith(header)) or (not whole and cut and not header.startswith(cut)):
                raise InputError("out", str(self.path), "a new file or a table written by this `expsim sweep` "
                                 f"(columns {','.join(self.columns)})")

        self._log = AppendLog(self.path, ours, "out")
        try:
            self._read(header)
        except BaseException:  # whatever stops the reading (a csv error, Ctrl-C): the lock goes with it
            self._log.close()
            raise

    def _read(self, header: str) -> None:
        text = self._log.text
        if text:
            reader = csv.DictReader(io.StringIO(text))
            try:
                self._rows_of(reader)
            except csv.Error as e:  # a cell past the csv module's limit, a stray quote: not a table of ours
                raise InputError("out", str(self.path), f"a table written by this `expsim sweep` (line "
                                 f"{reader.line_num + 1}: {e})") from None  # the line it stopped in
        else:
            self._log.write(header)

    def _rows_of(self, reader: csv.DictReader) -> None:
        """The finished rows of the table (first occurrence of a key wins), each checked."""
        for row in reader:
            key = row.get(KEY_COLUMN)
            if key == KEY_COLUMN:  # a header line repeated is not a row
                continue
            # a finished row is kept as it stands: one this sweep could not have written (a cell too many or
            # too few, an edited cell) is refused, not carried into the table or silently dropped
            wrong = "not as many cells as columns" if None in row or None in row.values() else \
                None if key in self.rows else self._check_row(row)
            if wrong or not key:
                raise InputError("out", str(self.path), f"a table written by this `expsim sweep` (line "
                                 f"{reader.line_num}: {wrong or 'no ' + KEY_COLUMN}; remove that line to run "
                                 "its point again)")
            if key not in self.rows:
                self.rows[key] = row

    def __contains__(self, key: str) -> bool:
        return key in self.rows

    def append(self, key: str, row: dict) -> None:
        """Write one finished row (durably) unless its key is already in the table."""
        if key in self.rows:
            return
        full = {**row, KEY_COLUMN: key}
        self._log.write(_line(self.columns, full))
        self.rows[key] = {c: str(full.get(c, "")) for c in self.columns}

    def close(self) -> None:
        self._log.close()

    def finish(self, order: Iterable[str]) -> int:
        """Rewrite the table atomically: rows of other sweeps first (as found), then ``order``'s rows in
        that order; returns how many rows it dropped as the same points of an earlier version of the machine
        file (their keys differ from ``order``'s in ``machine_sha256`` alone: kept beside the new ones, a table
        held two answers to one point). A kill during the rewrite leaves the old, complete file. The table stays
        locked until the rewrite is in place (durable._Lock)."""
        order = list(order)
        wanted = set(order)
        points = {_point_of(k) for k in order}
        stale = {k for k in self.rows if k not in wanted and _point_of(k) in points}
        keys = [k for k in self.rows if k not in wanted and k not in stale] + [k for k in order if k in self.rows]
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        with open(tmp, "w", newline="") as f:
            f.write(",".join(self.columns) + "\n")
            for k in keys:
                f.write(_line(self.columns, self.rows[k]))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
        fsync_dir(self.path.parent)
        self.close()
        return len(stale)
