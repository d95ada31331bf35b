"""``evolab backup``: a consistent single-file copy of a data directory's store, also while
an ``evolab serve`` (or a run) writes to it.

SQLite's online backup API copies every page in one step, inside one read transaction: the
copy is the store as of one commit, whole generations only. The source is only read — a
read-only connection, no lock on the data directory (a running server keeps it), nothing
written there. Without a ``-wal`` beside it (nobody has it open) it is read with
``immutable=1``, which creates no side file; should the file change meanwhile the copy is
taken again through the WAL. The copy is made in a temporary file, checked as every store
is opened (:func:`~app.runs.datadir.check_database`), synced, and only then linked into
place as ``OUT/evolab.sqlite`` — a data directory of its own (``evolab runs --data OUT``).
"""

from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path
from typing import NamedTuple
from urllib.parse import quote

from .datadir import DataDirError, check_database, prepare, side_files
from .store import DB_NAME


class Backup(NamedTuple):
    path: Path
    runs: int
    generations: int
    bytes: int
    seconds: float


def _fingerprint(db: Path) -> tuple:
    st = db.stat()
    return st.st_ino, st.st_size, st.st_mtime_ns, side_files(db)[0].exists()


def _copy(db: Path, tmp: Path, immutable: bool) -> None:
    src = sqlite3.connect(f"file:{quote(str(db.resolve()))}?mode=ro" + ("&immutable=1" if immutable else ""),
                          uri=True, timeout=30)
    try:
        dst = sqlite3.connect(tmp, isolation_level=None)
        try:
            src.backup(dst)  # pages=-1: one step, one read transaction, one consistent snapshot
            dst.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        finally:
            dst.close()
    finally:
        src.close()


def _sync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def backup(data_dir: str | os.PathLike, out_dir: str | os.PathLike) -> Backup:
    """Copy ``DATA/evolab.sqlite`` to ``OUT/evolab.sqlite`` (OUT created if needed; an
    existing store there is never replaced)."""
    t0 = time.monotonic()
    src_dir = Path(data_dir)
    if not src_dir.is_dir():
        raise DataDirError(f"--data {src_dir} is not a directory")
    db = src_dir / DB_NAME
    if not check_database(db):
        raise DataDirError(f"no store to back up in {src_dir} ({DB_NAME} is missing or empty)")
    out = prepare(out_dir)
    target = out / DB_NAME
    if target.exists() or any(s.exists() for s in side_files(target)):
        raise DataDirError(f"{target} already exists: back up into a new or empty directory")
    tmp = out / f".{DB_NAME}.backup-{os.getpid()}"
    try:
        before = _fingerprint(db)
        immutable = not before[3]
        _copy(db, tmp, immutable)
        if immutable and _fingerprint(db) != before:  # opened and written meanwhile: copy through its WAL
            for f in (tmp, *side_files(tmp)):
                f.unlink(missing_ok=True)
            _copy(db, tmp, False)
        for side in side_files(tmp):
            side.unlink(missing_ok=True)
        check_database(tmp)  # the copy is a store: whole, quick_check, its tables
        con = sqlite3.connect(f"file:{quote(str(tmp.resolve()))}?mode=ro&immutable=1", uri=True)
        try:
            runs = con.execute("SELECT count(*) FROM runs").fetchone()[0]
            generations = con.execute("SELECT count(*) FROM generations").fetchone()[0]
        finally:
            con.close()
        _sync(tmp)
        try:
            os.link(tmp, target)  # never over a store made there meanwhile
        except FileExistsError:
            raise DataDirError(f"{target} already exists: back up into a new or empty directory") from None
        _sync(out)
    except (OSError, sqlite3.Error) as e:
        detail = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
        raise DataDirError(f"cannot back up {db} into {out}: {detail}") from None
    finally:
        for f in (tmp, *side_files(tmp)):
            f.unlink(missing_ok=True)
    return Backup(target, runs, generations, target.stat().st_size, time.monotonic() - t0)
