"""Files that survive their writer being killed at any moment: an append-only log of whole lines, and the
fsync of a directory after an atomic rename.

A line is appended with one ``write()`` of all of it, then fsynced: a process killed at any instant (even
SIGKILL) leaves either the full line or nothing of it. A partial last line (a crash of the machine itself
mid-write) is cut off when the log is opened again. Used by the sweep table (sweep_store.py) and by the
refits a cross-validation keeps (validation/checkpoint.py).
"""
from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Callable

from .errors import InputError


def _unusable(field: str, path, e: OSError, how: str) -> InputError:
    """The one line for a table the system will not let this user ``how`` (read and write, write)."""
    return InputError(field, str(path), f"a file this user can {how} ({e.strerror})")


def fsync_dir(path: Path) -> None:
    """Make a rename inside directory ``path`` durable (where the platform allows it)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def replace_files(texts: dict[Path, str], field: str) -> None:
    """Give each file of ``texts`` its new text all or nothing: every new text is written and fsynced to a
    temporary file beside its target first, and only when all are written are they renamed over the targets
    (a rename is atomic). A file that cannot be written is one line naming ``field`` and the file, and leaves
    every target as it was (not some files new and others old)."""
    done: list[tuple[Path, Path]] = []
    try:
        for path, text in texts.items():
            path = Path(path)
            tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
            try:
                if path.exists() and not stat.S_ISREG(os.stat(path).st_mode):
                    raise InputError(field, str(path), "a regular file (not a pipe, device or directory)")
                with open(tmp, "w", encoding="utf-8", newline="") as f:
                    done.append((tmp, path))
                    f.write(text)
                    f.flush()
                    os.fsync(f.fileno())
            except OSError as e:
                raise _unusable(field, path, e, "write") from None
        for i, (tmp, path) in enumerate(done):
            try:
                os.replace(tmp, path)
            except OSError as e:  # an immutable target (chattr +i) passes the access checks, and refuses here
                if i:  # the renames before it stand: say which, as the all-or-nothing promise is broken here
                    e = OSError(e.errno, f"{e.strerror}; already replaced: "
                                + ", ".join(str(p) for _t, p in done[:i]))
                raise _unusable(field, path, e, "replace") from None
        for d in {path.parent for _tmp, path in done}:
            fsync_dir(d)
        done = []
    finally:
        for tmp, _path in done:  # a failure before the renames: no target touched, no temporary left
            try:
                tmp.unlink()
            except OSError:
                pass


def writable(field: str, path: Path) -> None:
    """Before a long job that ends by rewriting ``path`` (:func:`replace_files`): an InputError now if it
    could not, instead of after the work."""
    path = Path(path)
    if not (os.access(path, os.W_OK) and os.access(path.parent, os.W_OK | os.X_OK)):
        raise InputError(field, str(path), "a file this user can rewrite (it and its directory writable)")


class AppendLog:
    """A text file opened for durable appends; ``text`` is what it held when opened (whole lines only).

    ``ours(whole, cut)`` is asked first, with the file's whole lines and its cut last line (or ""): it raises an
    InputError for a file this log's writer did not write. Only then is a cut line dropped, so that a file of
    someone else's (notes without a final newline, say) is refused as it is, never shortened. ``field`` names
    the flag that gave the path, for the errors."""

    def __init__(self, path: str | os.PathLike, ours: Callable[[str, str], None] = lambda whole, cut: None,
                 field: str = "file"):
        self.path = Path(path)
        self._fd: int | None = None
        try:
            mode = os.stat(self.path).st_mode
        except FileNotFoundError:
            mode = None
        except OSError as e:
            raise _unusable(field, path, e, "read and write") from None
        if mode is not None and not stat.S_ISREG(mode):
            # a device, a pipe or a directory: reading it as a table could block, or never end (/dev/zero)
            raise InputError(field, str(path), "a regular file: a new path or a file written by expsim")
        self._lock = _Lock(self.path, field)  # before reading: another writer's lines would go into a deleted file
        try:
            self._open(mode, ours, field)
        except BaseException:
            self._lock.release()
            raise

    def _open(self, mode: int | None, ours: Callable[[str, str], None], field: str) -> None:
        path = self.path
        try:
            text = self.path.read_text() if mode is not None else ""
        except UnicodeDecodeError as e:
            raise InputError(field, str(path), f"a new file or a text file written by expsim (byte {e.start} is not "
                             "UTF-8)") from None
        except OSError as e:
            raise _unusable(field, path, e, "read and write") from None
        cut = text[text.rfind("\n") + 1:]
        whole = text[: len(text) - len(cut)]
        ours(whole, cut)
        if cut:
            # a line cut by a crash mid-write: drop it (its work is simply done again)
            try:
                with open(self.path, "r+") as f:
                    f.truncate(len(whole.encode()))
                    f.flush()
                    os.fsync(f.fileno())
            except OSError as e:
                raise _unusable(field, path, e, "write") from None
        self.text = whole
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as e:  # a directory that takes no new files (/proc), a read-only file system, no permission
            raise _unusable(field, path, e, "write") from None

    def write(self, text: str) -> None:
        """Append ``text`` (whole lines) with one system call, then fsync."""
        data = text.encode()
        n = os.write(self._fd, data)  # one system call: a kill leaves all of the line or none of it
        if n != len(data):
            raise OSError(f"short write to {self.path} ({n} of {len(data)} bytes)")
        os.fsync(self._fd)

    def close(self) -> None:
        """Close the file and let other writers have it."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        self._lock.release()


class _Lock:
    """An exclusive lock on ``path`` for one writer at a time, held on ``.<name>.lock`` beside it (not on the
    file itself, which a rewrite replaces by rename: a second writer holding the old file would append to a
    deleted one). A second writer is refused at once, in one line naming ``field``; the kernel drops the lock
    of a writer that dies, so a killed run leaves none behind (its empty lock file stays, harmless)."""

    def __init__(self, path: Path, field: str):
        self._fd: int | None = None
        try:
            import fcntl
        except ImportError:  # no advisory locks on this platform: one writer at a time is the user's to keep
            return
        real = Path(os.path.realpath(path))  # a symlink and its target are one table
        lock = real.with_name(f".{real.name}.lock")
        try:
            fd = os.open(lock, os.O_RDONLY | os.O_CREAT, 0o644)  # read access is enough for flock
        except OSError:
            return  # a directory that takes no new files: the table's own open says so, in its words
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise InputError(field, str(path), "a file no other expsim process is writing (another sweep or "
                             "cross-validation has it open: wait for it, or give another file)") from None
        except OSError:  # a file system without locks (NFS without its lock daemon): run unlocked, as above
            os.close(fd)
            return
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the lock
            self._fd = None
