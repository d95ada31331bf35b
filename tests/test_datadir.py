"""Data-directory faults are one line each and lose nothing (issue: hostile pages and bad input)."""

from __future__ import annotations

import errno
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from app.runs.datadir import DataDirBusy, DataDirError, DataDirLock, check_database, prepare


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


def _real_db(path):
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE t (x INTEGER, y TEXT)")
    db.executemany("INSERT INTO t VALUES (?, ?)", [(i, "row %d" % i * 20) for i in range(2000)])
    db.commit()
    db.close()


def test_a_good_or_missing_database_passes(tmp_path):
    check_database(tmp_path / "missing.sqlite")
    _real_db(tmp_path / "good.sqlite")
    check_database(tmp_path / "good.sqlite")


def test_a_garbage_database_is_refused(tmp_path):
    p = tmp_path / "evolab.sqlite"
    p.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(DataDirError, match="not a usable evolab database"):
        check_database(p)


def test_a_truncated_database_is_refused(tmp_path):
    p = tmp_path / "evolab.sqlite"
    _real_db(p)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataDirError, match="corrupt|not a usable"):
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
