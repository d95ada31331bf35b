"""The data directory a lab or a headless run keeps its store in, checked before use.

Every fault a user can meet here is one readable line (a :class:`DataDirError`), never a
traceback: ``--data`` that is a file, that cannot be created or written (permissions, a
read-only file system), a database file that is not a valid evolab store, or a data
directory another ``evolab serve`` is using (one server per data directory: an exclusive
``flock`` on ``DIR/evolab.lock`` that names the holder's PID; the kernel drops it when the
holder dies, so a killed server never leaves a stale lock).

A database file is judged read-only before anything opens it for writing
(:func:`check_database`): only a missing or an empty (0-byte) file may become a new store.
Anything else must be an SQLite file whole to the length its header gives, pass SQLite's
``quick_check`` and hold the store's tables at a known schema version; otherwise it is
refused and left as it was, byte for byte, with no ``-wal``, ``-shm`` or journal created
beside it (without a ``-wal`` it is read with ``immutable=1``, which opens no side file;
with one it is a store in use or after a kill, read through its WAL).
"""

from __future__ import annotations

import errno
import fcntl
import os
import sqlite3
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import quote

from . import migrations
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


SQLITE_MAGIC = b"SQLite format 3\x00"
_FRESH = "; move it away to start a fresh store"


def side_files(db_path: Path) -> tuple[Path, Path, Path]:
    """The ``-wal``, ``-shm`` and ``-journal`` files SQLite keeps beside a database."""
    return tuple(db_path.with_name(db_path.name + s) for s in ("-wal", "-shm", "-journal"))


def _header_fault(p: Path, in_use: bool) -> str | None:
    """Why the file's first bytes are not a whole SQLite database, or None (its length is
    compared with its header's only when no WAL is beside it: a checkpoint in progress writes
    the header before the pages that extend the file)."""
    size = p.stat().st_size
    with open(p, "rb") as f:
        head = f.read(100)
    if not (head.startswith(SQLITE_MAGIC) or SQLITE_MAGIC.startswith(head)):
        return "not an SQLite file"
    if len(head) < 100:
        return f"cut short: {size} bytes, less than the 100-byte header"
    page = int.from_bytes(head[16:18], "big")
    page = 65536 if page == 1 else page
    if page < 512 or page & (page - 1):
        return f"corrupt: its header gives a page size of {page} bytes"
    pages = int.from_bytes(head[28:32], "big")
    if not in_use and pages and head[24:28] == head[92:96] and size < pages * page:  # the header's size is valid
        return f"cut short: {size} of the {pages * page} bytes its header gives"
    return None


def _inspect(p: Path, uri: str) -> str | None:
    """Why the database at ``uri`` (read-only) is not a store, or None; raises StoreTooNew."""
    try:
        db = sqlite3.connect(uri, uri=True, timeout=30)
    except sqlite3.Error as e:
        return str(e)
    try:
        check = db.execute("PRAGMA quick_check(1)").fetchall()
        if not check or check[0][0] != "ok":
            return f"corrupt: SQLite quick check says {check[0][0] if check else 'nothing'}"
        have = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        have.discard("sqlite_sequence")
        v = db.execute("PRAGMA user_version").fetchone()[0]
    except sqlite3.DatabaseError as e:
        return str(e)
    finally:
        db.close()
    if not have:
        return "it has no tables: cut short, or the first page of a store whose -wal file is gone"
    missing = migrations.TABLES - have
    if missing == migrations.TABLES:
        return f"another program's SQLite file, with tables {', '.join(sorted(have)[:5])}"
    if missing:
        return f"tables missing: {', '.join(sorted(missing))}"
    if v > migrations.VERSION:
        raise migrations.StoreTooNew(f"{p} has schema version {v}; this evolab knows up to {migrations.VERSION}"
                                     " (a newer evolab wrote it)")
    return None


def check_database(db_path: str | os.PathLike) -> bool:
    """True if ``db_path`` is an evolab store, False if it may become a new one (missing or
    0 bytes); otherwise DataDirError (StoreTooNew for a newer schema), and the file and its
    directory are as they were."""
    p = Path(db_path)
    wal, shm, _ = side_files(p)
    if p.is_dir():
        raise DataDirError(f"{p} is a directory, not a database file")
    if not p.exists() or p.stat().st_size == 0:
        if wal.exists() and wal.stat().st_size > 0:
            raise DataDirError(f"{p} is {'missing' if not p.exists() else 'empty'} but {wal.name} is beside it"
                               f" (a store that lost its main file?); move {wal.name} away to start a fresh store")
        return False
    in_use = wal.exists()  # a store open elsewhere, or after a kill: read it through its WAL
    had_shm = shm.exists()
    try:
        fault = _header_fault(p, in_use)
    except OSError as e:
        raise DataDirError(f"cannot read the database {p}: {_why(e)}") from None
    if fault is None:
        uri = f"file:{quote(str(p.resolve()))}?mode=ro" + ("" if in_use else "&immutable=1")
        fault = _inspect(p, uri)
        if fault is not None and not in_use and wal.exists():  # opened meanwhile: look again, properly
            fault = _inspect(p, f"file:{quote(str(p.resolve()))}?mode=ro")
        if fault is not None and in_use and not had_shm:
            shm.unlink(missing_ok=True)  # the read-only look created it; a refused file keeps nothing new
    if fault is not None:
        raise DataDirError(f"{p} is not a usable evolab database ({fault}){_FRESH}")
    return True


@contextmanager
def creating(data_dir: str | os.PathLike):
    """Held while a new store is made in ``data_dir`` (an exclusive ``flock`` on the
    directory itself), so two processes never both make one."""
    fd = os.open(data_dir, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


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
