"""Progress of multi-point commands: a tqdm bar on stderr (count, rate, ETA).

Silent when stderr is not a terminal (a log file, a pipe, a test's captured output) or with ``--quiet``,
so that redirected output carries only results and errors.
"""
from __future__ import annotations

import argparse
import sys
from typing import TextIO


def add_quiet_arg(p: argparse.ArgumentParser) -> None:
    """``--quiet``, the same on every multi-point command."""
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar (it is off anyway when stderr is not a terminal)")


class Progress:
    """``with Progress(total, "sweep", quiet) as bar: bar.update(label)`` once per finished point."""

    def __init__(self, total: int, desc: str, quiet: bool = False, stream: TextIO | None = None,
                 initial: int = 0):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = not quiet and _is_tty(self.stream)
        self._bar = None
        if self.enabled:
            from tqdm import tqdm

            tqdm.monitor_interval = 0  # no monitor thread: worker processes may be forked after this
            self._bar = tqdm(total=total, desc=desc, initial=initial, file=self.stream, unit="pt",
                             dynamic_ncols=True, leave=True)

    def update(self, label: str = "") -> None:
        if self._bar is not None:
            if label:
                self._bar.set_postfix_str(label, refresh=False)
            self._bar.update(1)

    def note(self, line: str) -> None:
        """Write one line to the stream, above the bar while it shows (a warning about one point, say)."""
        if self._bar is not None:
            self._bar.write(line, file=self.stream)
        else:
            self.stream.write(line + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _is_tty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # closed or not a file
        return False
