"""Data-directory faults are one line each and lose nothing: a file that is not a store is
refused, read-only, and left as it was, byte for byte."""

from __future__ import annotations

import errno
import hashlib
import random
import re
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from app.runs.datadir import DataDirBusy, DataDirError, DataDirLock, check_database, prepare
from support import REPO



def test_data_that_is_a_file(tmp_path):
    f = tmp_path / "notadir"
    f.write_text("x")
    with pytest.raises(DataDirError, match="is a file, not a directory"):
        prepare(f)


def test_data_below_a_file_cannot_be_created(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(DataDirError, match="cannot create the data directory"):
        prepare(f / "sub")


def test_read_only_file_system_is_named(tmp_path, monkeypatch):
    import builtins

    real_open = builtins.open

    def ro_open(path, *a, **k):
        if ".evolab-write-test" in str(path):
            raise OSError(errno.EROFS, "Read-only file system")
        return real_open(path, *a, **k)

    monkeypatch.setattr(builtins, "open", ro_open)
    with pytest.raises(DataDirError, match="cannot write in the data directory .*: the file system is read-only"):
        prepare(tmp_path)


def test_a_fine_directory_is_created_and_left_clean(tmp_path):
    d = prepare(tmp_path / "a" / "b")
    assert d.is_dir() and list(d.iterdir()) == []


def _other_db(path, wal: bool = False):
    """Another program's SQLite database: one table of its own, 2000 rows."""
    db = sqlite3.connect(path)
    if wal:
        db.execute("PRAGMA journal_mode=WAL")
    db.execute("CREATE TABLE t (x INTEGER, y TEXT)")
    db.executemany("INSERT INTO t VALUES (?, ?)", [(i, "row %d" % i * 20) for i in range(2000)])
    db.commit()
    db.close()


@pytest.fixture(scope="module")
def store_bytes(tmp_path_factory):
    """A real store (small body, smoke preset, two generations), closed: (its bytes, the
    first page of a store whose schema is in its WAL, as SQLite leaves a new WAL database
    before its first checkpoint: what a copy of the ``.sqlite`` alone was before stores
    were made whole and closed checkpointed)."""
    from app.runs.config import RunConfig
    from app.runs.migrations import migrate
    from app.runs.headless import run_headless
    from app.runs.store import DB_NAME, Store
    from sim.parser import load_body

    d = tmp_path_factory.mktemp("store")
    small = load_body(REPO / "bodies" / "small.body")
    store = Store(d)
    cfg = RunConfig.from_preset(small.name, small.source, "smoke", "sin", 0, 2)
    assert run_headless(store, store.create_run(cfg), cfg) == "finished"
    assert store.close()
    assert not (d / (DB_NAME + "-wal")).exists()
    raw = sqlite3.connect(d / "raw.sqlite", isolation_level=None)
    raw.execute("PRAGMA journal_mode=WAL")
    migrate(raw)
    first_page = (d / "raw.sqlite").read_bytes()
    raw.close()
    assert len(first_page) == 4096
    return (d / DB_NAME).read_bytes(), first_page


def test_a_store_a_missing_or_an_empty_file_passes(tmp_path, store_bytes):
    assert check_database(tmp_path / "missing.sqlite") is False
    (tmp_path / "empty.sqlite").write_bytes(b"")
    assert check_database(tmp_path / "empty.sqlite") is False
    (tmp_path / "store.sqlite").write_bytes(store_bytes[0])
    assert check_database(tmp_path / "store.sqlite") is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.sqlite", "store.sqlite"]  # nothing beside


def _untouched(path, fault: str):
    """``check_database(path)`` and ``Store`` refuse it with ``fault``; its bytes and its
    directory's files are as they were."""
    from app.runs.store import Store

    digest, listing = hashlib.sha256(path.read_bytes()).hexdigest(), sorted(p.name for p in path.parent.iterdir())
    with pytest.raises(DataDirError, match=f"{re.escape(str(path))} is not a usable evolab database .*{fault}"):
        check_database(path)
    if path.name == "evolab.sqlite":
        with pytest.raises(DataDirError, match=fault):
            Store(path.parent)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest
    assert sorted(p.name for p in path.parent.iterdir()) == listing


HOSTILE = {
    "text": (lambda s, o: b"this is not sqlite" * 100, "not an SQLite file"),
    "random bytes": (lambda s, o: random.Random(1).randbytes(40000), "not an SQLite file"),
    "the header cut": (lambda s, o: s[:60], "cut short: 60 bytes"),
    "its first page": (lambda s, o: s[:4096], "cut short: 4096 of the"),
    "cut mid-page": (lambda s, o: s[: len(s) // 2 + 1234], "cut short"),
    "the first page, WAL gone": (lambda s, o: o, "no tables"),
}


@pytest.mark.parametrize("kind", list(HOSTILE))
def test_a_file_that_is_not_a_store_is_refused_and_left_as_it_was(tmp_path, store_bytes, kind):
    make, fault = HOSTILE[kind]
    p = tmp_path / "evolab.sqlite"
    p.write_bytes(make(*store_bytes))
    _untouched(p, fault)


@pytest.mark.parametrize("wal", [False, True])
def test_another_programs_database_is_refused_and_left_as_it_was(tmp_path, wal):
    p = tmp_path / "evolab.sqlite"
    _other_db(p, wal)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["evolab.sqlite"]
    _untouched(p, "another program's SQLite file, with tables t")


def test_a_store_cut_anywhere_is_refused(tmp_path, store_bytes):
    data, _ = store_bytes
    page = int.from_bytes(data[16:18], "big")
    assert len(data) % page == 0 and len(data) // page > 20
    p = tmp_path / "cut.sqlite"
    for n in sorted({k * page + o for k in range(len(data) // page) for o in (0, 1, 100, page // 2, page - 1)} - {0}):
        p.write_bytes(data[:n])
        with pytest.raises(DataDirError, match="not a usable evolab database"):
            check_database(p)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["cut.sqlite"]


def test_a_wal_beside_a_missing_or_empty_main_file_is_refused(tmp_path, store_bytes):
    p = tmp_path / "evolab.sqlite"
    (tmp_path / "evolab.sqlite-wal").write_bytes(b"\x37\x7f\x06\x82" + bytes(60))
    with pytest.raises(DataDirError, match="is missing but evolab.sqlite-wal is beside it"):
        check_database(p)
    p.write_bytes(b"")
    with pytest.raises(DataDirError, match="is empty but evolab.sqlite-wal is beside it"):
        check_database(p)


def test_one_server_per_data_directory(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys, os
            sys.path.insert(0, {str(__import__('pathlib').Path(__file__).resolve().parent.parent)!r})
            from app.runs.datadir import DataDirLock
            lock = DataDirLock({str(tmp_path)!r}).acquire()
            print(os.getpid(), flush=True)
            sys.stdin.read()
        """)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        pid = holder.stdout.readline().strip()
        assert pid.isdigit()
        with pytest.raises(DataDirBusy, match=f"in use by another evolab server \\(process {pid}\\)"):
            DataDirLock(tmp_path).acquire()
    finally:
        holder.stdin.close()
        holder.wait(10)
    with DataDirLock(tmp_path):  # the holder is gone: the kernel dropped its lock
        with pytest.raises(DataDirBusy):
            DataDirLock(tmp_path).acquire()  # and we hold it now
    DataDirLock(tmp_path).acquire().release()


def test_a_killed_holder_leaves_no_stale_lock(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys, time
            sys.path.insert(0, {str(__import__('pathlib').Path(__file__).resolve().parent.parent)!r})
            from app.runs.datadir import DataDirLock
            lock = DataDirLock({str(tmp_path)!r}).acquire()
            print("held", flush=True)
            time.sleep(60)
        """)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    holder.kill()
    holder.wait(10)
    DataDirLock(tmp_path).acquire().release()
