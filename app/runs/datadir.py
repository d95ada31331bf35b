"""The data directory a lab or a headless run keeps its store in, checked before use.

Every fault a user can meet here is one readable line (a :class:`DataDirError`), never a
traceback: ``--data`` that is a file, that cannot be created or written (permissions, a
read-only file system), a database file that is corrupt or truncated (SQLite's own
``PRAGMA integrity_check``, read-only, before the store opens it for writing), or a data
directory another ``evolab serve`` is using (one server per data directory: an exclusive
``flock`` on ``DIR/evolab.lock`` that names the holder's PID; the kernel drops it when the
holder dies, so a killed server never leaves a stale lock).
"""

from __future__ import annotations

import errno
import fcntl
import os
import sqlite3
from pathlib import Path

from .errors import UserError

LOCK_NAME = "evolab.lock"


class DataDirError(UserError):
    """The data directory or its database cannot be used; the message says why."""


class DataDirBusy(DataDirError):
    """Another evolab process holds the data directory."""


def _why(e: OSError) -> str:
    if e.errno == errno.EROFS:
        return "the file system is read-only"
    if e.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if e.errno == errno.ENOSPC:
        return "the disk is full"
    return e.strerror or str(e)


def prepare(data_dir: str | os.PathLike) -> Path:
    """The data directory, created if needed and checked writable (DataDirError otherwise)."""
    d = Path(data_dir)
    if d.exists() and not d.is_dir():
        raise DataDirError(f"--data {d} is a file, not a directory")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise DataDirError(f"cannot create the data directory {d}: {_why(e)}") from None
    probe = d / f".evolab-write-test-{os.getpid()}"
    try:
        with open(probe, "wb") as f:
            f.write(b"x")
        probe.unlink()
    except OSError as e:
        raise DataDirError(f"cannot write in the data directory {d}: {_why(e)}") from None
    return d


def check_database(db_path: str | os.PathLike) -> None:
    """Refuse a database file that SQLite cannot read or that fails its integrity check
    (opened read-only, so a broken file is never made worse). A missing file is fine."""
    p = Path(db_path)
    if not p.exists():
        return
    if p.is_dir():
        raise DataDirError(f"{p} is a directory, not a database file")
    try:
        db = sqlite3.connect(f"file:{p}?mode=ro", uri=True, timeout=30)
    except sqlite3.Error as e:
        raise DataDirError(f"cannot open the database {p}: {e}") from None
    try:
        rows = db.execute("PRAGMA integrity_check(1)").fetchall()
    except sqlite3.DatabaseError as e:
        raise DataDirError(f"{p} is not a usable evolab database ({e}); move it away to start a fresh store") from None
    finally:
        db.close()
    if not rows or rows[0][0] != "ok":
        detail = rows[0][0] if rows else "no answer"
        raise DataDirError(f"{p} is corrupt (SQLite integrity check: {detail}); move it away to start a fresh store")


class DataDirLock:
    """An exclusive lock on a data directory for the life of one process (``serve``)."""

    def __init__(self, data_dir: str | os.PathLike):
        self.path = Path(data_dir) / LOCK_NAME
        self._fd: int | None = None

    def acquire(self) -> "DataDirLock":
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise DataDirError(f"cannot create the lock file {self.path}: {_why(e)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            raise DataDirBusy(f"{self.path.parent} is in use by another evolab server (process {holder});"
                              " one server per data directory: stop it or use another --data") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            try:
                os.ftruncate(self._fd, 0)
            finally:
                os.close(self._fd)  # closing drops the flock
                self._fd = None

    def __enter__(self) -> "DataDirLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
