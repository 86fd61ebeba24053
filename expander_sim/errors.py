"""The one error type users see: a bad input, named by field, value and allowed range."""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


class UnusedInputWarning(UserWarning):
    """An input that was given and changes nothing (a wall heat model with the heat losses off): the run's figures
    stand, they are what was asked for; the warning says which input was not read and why."""


class InputError(ValueError):
    """Bad user input. Its message is one line: field, value, what is allowed."""

    def __init__(self, field: str, value: object, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}: {_shown(value)} is not allowed; expected {allowed}")

    def __reduce__(self):
        # raised in a worker process it must cross back to the parent: the default pickling calls
        # __init__ with the one message argument, and the pool then breaks instead of reporting it
        return type(self), (self.field, self.value, self.allowed)


def _shown(value: object, limit: int = 300) -> str:
    """The value as the message shows it: its repr, cut past ``limit`` characters (a path is kept whole; an
    int of 5000 digits has no repr at all in Python 3.11: it raises)."""
    try:
        text = repr(value)
    except ValueError:
        if not isinstance(value, int):
            raise
        text = f"<an int of about {value.bit_length() * 0.30103:.0f} digits>"
    return text if len(text) <= limit else f"{text[:limit - 30]}...({len(text)} characters)"


class SolverError(RuntimeError):
    """The solver left its valid domain (a state outside the property table, a NaN)."""


def check_output_path(flag: str, path: str, directory: bool = False) -> None:
    """Before a long job: ``path`` (a file, or with ``directory`` a folder made if missing) can be written, or
    an InputError naming ``flag``, so that no finished result is lost to a typo in an output path."""
    if not str(path).strip():  # Path("") is the current directory: an empty flag would write there or nowhere
        raise InputError(flag, path, "a path (not empty)")
    p = Path(path)
    if directory:
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InputError(flag, path, f"a directory that can be created ({e.strerror})") from None
        if not os.access(p, os.W_OK):
            raise InputError(flag, path, "a directory this user can write to")
        return
    if str(path).endswith(("/", os.sep)):  # Path() drops the slash: "t.csv/" would be written as the file t.csv
        raise InputError(flag, path, "a file path (a trailing slash names a directory)")
    parent = p.resolve().parent
    if not parent.is_dir():
        raise InputError(flag, path, f"a file in an existing directory ({parent} does not exist)")
    if p.is_dir() or not os.access(p if p.exists() else parent, os.W_OK):
        raise InputError(flag, path, "a file this user can write")
    if p.exists() and not p.is_file():  # a pipe would hold the command until something reads it
        raise InputError(flag, path, "a regular file (not a pipe, socket or device)")


def check_replaceable(flag: str, path: str | Path, signature: str, what: str) -> None:
    """An output file the command replaces whole: new, or one it wrote before (its first line holds
    ``signature``). Anything else is someone's data, refused rather than overwritten."""
    p = Path(path)
    if not p.is_file():
        return
    try:
        with open(p, encoding="utf-8", errors="replace") as f:
            first = f.readline()
    except OSError as e:
        raise InputError(flag, str(path), f"a file this user can read and write ({e.strerror})") from None
    if signature not in first:
        raise InputError(flag, str(path), f"a new file, or {what} (this one holds other data: not replaced)")


@contextmanager
def interruptible() -> Iterator[None]:
    """Around a compiled kernel's call (or a whole command): a Ctrl-C that arrives while a kernel runs is raised
    by Numba, when the call returns, as a SystemError ("returned a result with an exception set") over the
    KeyboardInterrupt: raise it as the interrupt it is, which the callers stop on."""
    try:
        yield
    except SystemError as e:
        if isinstance(e.__context__, KeyboardInterrupt) or isinstance(e.__cause__, KeyboardInterrupt):
            raise KeyboardInterrupt from None
        raise
