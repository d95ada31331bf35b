"""The store file is the run: after every clean stop (a run to its end or interrupted,
resume, fork, serve on Ctrl-C or SIGTERM) the ``.sqlite`` file alone — copied without its
``-wal`` and ``-shm`` — holds every run and generation; a file that is not a store is
refused by ``runs``, ``run`` and ``serve`` in one line and left as it was, byte for byte;
commits are synced (``synchronous=FULL``)."""

from __future__ import annotations

import hashlib
import json
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from app.runs.config import RunConfig
from app.runs.datadir import side_files
from app.runs.migrations import VERSION, migrate
from app.runs.records import GenerationStats
from app.runs.headless import run_headless
from app.runs.store import DB_NAME, Store
from sim.parser import load_body
from support import evolab, free_port, get, kill_group, newest_run_done, REPO, scaled, start_serve, stats_without_time, wait_until

SMALL = REPO / "bodies" / "small.body"
RUN = ("--body", "small", "--preset", "smoke", "--backend", "serial")


def file_alone(data: Path, into: Path) -> dict[int, list[GenerationStats]]:
    """Copy ``DATA/evolab.sqlite`` alone into ``into``; the copy lists the same runs as the
    original and every one of their generations ({run id: generations of the copy})."""
    db = data / DB_NAME
    assert not any(s.exists() for s in side_files(db)), sorted(p.name for p in data.iterdir())  # checkpointed, closed
    into.mkdir()
    shutil.copy(db, into / DB_NAME)
    listed = json.loads(evolab("runs", "--data", into, "--json").stdout)
    assert listed == json.loads(evolab("runs", "--data", data, "--json").stdout) and listed
    with Store(into) as copy, Store(data) as whole:
        gens = {r["id"]: copy.generations(r["id"]) for r in listed}
        for r in listed:
            assert gens[r["id"]] == whole.generations(r["id"])
            assert [g.generation for g in gens[r["id"]]] == list(range(r["generations_done"]))
    return gens


def test_a_run_to_its_end_then_resume_then_fork(tmp_path):
    data = tmp_path / "data"
    ran = json.loads(evolab("run", *RUN, "--generations", 2, "--data", data, "--json").stdout)
    gens = file_alone(data, tmp_path / "after-run")
    assert stats_without_time(gens[ran["run_id"]]) == stats_without_time(ran["generations"]) and len(gens[1]) == 2

    resumed = json.loads(evolab("resume", 1, "--generations", 2, "--data", data, "--backend", "serial",
                                "--json").stdout)
    gens = file_alone(data, tmp_path / "after-resume")
    assert stats_without_time(gens[1]) == stats_without_time(resumed["generations"]) and len(gens[1]) == 4

    forked = json.loads(evolab("fork", 1, "--generation", 1, "--generations", 1, "--data", data,
                               "--backend", "serial", "--json").stdout)
    gens = file_alone(data, tmp_path / "after-fork")
    assert forked["run_id"] == 2 and len(gens[2]) == 2 and len(gens[1]) == 4
    assert stats_without_time(gens[2]) == stats_without_time(forked["generations"])


def test_a_run_interrupted_by_sigint(tmp_path):
    data = tmp_path / "data"
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "run", *RUN, "--generations", "200", "--data", str(data)],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: proc.poll() is not None or newest_run_done(data / DB_NAME) >= 2, 120, 0.05,
                   what="two generations")
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=scaled(60))
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "interrupted: run 1 keeps" in err, err
    gens = file_alone(data, tmp_path / "copy")
    assert 2 <= len(gens[1]) < 200
    assert f"keeps {len(gens[1])} complete generations" in err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_serve_stopped_by_a_signal(tmp_path, sig):
    data = tmp_path / "data"
    proc, base, _ = start_serve(data, "--backend", "serial")
    try:
        wait_until(lambda: get(base + "/api/run")["generation"] >= 1, 120, 0.05, what="a committed generation")
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=scaled(60))
    finally:
        kill_group(proc)
    assert proc.returncode == 0 and "committed generations are safe" in out and "Traceback" not in out, out
    gens = file_alone(data, tmp_path / "copy")
    assert len(gens[1]) >= 1


# ---- files that are not a store ------------------------------------------------------------
@pytest.fixture(scope="module")
def hostile(tmp_path_factory) -> dict[str, bytes]:
    """Database files that are not a store: a real store cut mid-page, the first page of a
    store whose schema and runs are in a WAL that is gone, another program's database,
    random bytes."""
    d = tmp_path_factory.mktemp("hostile")
    small = load_body(SMALL)
    cfg = RunConfig.from_preset(small.name, small.source, "smoke", "sin", 0, 2)
    with Store(d / "store") as store:
        run_headless(store, store.create_run(cfg), cfg)
    whole = (d / "store" / DB_NAME).read_bytes()
    raw = sqlite3.connect(d / "wal.sqlite", isolation_level=None)
    raw.execute("PRAGMA journal_mode=WAL")
    migrate(raw)
    first_page = (d / "wal.sqlite").read_bytes()
    raw.close()
    other = sqlite3.connect(d / "other.sqlite")
    other.execute("CREATE TABLE invoices (id INTEGER PRIMARY KEY, total REAL)")
    other.executemany("INSERT INTO invoices (total) VALUES (?)", [(i * 1.5,) for i in range(500)])
    other.commit()
    other.close()
    return {"cut mid-page": whole[: len(whole) // 2 + 1000], "first page, WAL gone": first_page,
            "another program's": (d / "other.sqlite").read_bytes(), "random bytes": random.Random(3).randbytes(20000)}


FAULTS = {"cut mid-page": "cut short", "first page, WAL gone": "no tables",
          "another program's": "another program's SQLite file, with tables invoices",
          "random bytes": "not an SQLite file"}


@pytest.mark.parametrize("command", ["runs", "run", "serve"])
@pytest.mark.parametrize("kind", list(FAULTS))
def test_a_file_that_is_not_a_store_is_refused_and_never_written(tmp_path, hostile, kind, command):
    data = tmp_path / "data"
    data.mkdir()
    db = data / DB_NAME
    db.write_bytes(hostile[kind])
    digest = hashlib.sha256(db.read_bytes()).hexdigest()
    if command == "runs":
        r = evolab("runs", "--data", data, check=False)
    elif command == "run":
        r = evolab("run", *RUN, "--data", data, check=False)
    else:
        r = evolab("serve", "--body", "small", "--preset", "smoke", "--data", data, "--port", free_port(),
                   "--viser-port", free_port(), check=False, timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1 and "Traceback" not in r.stderr, (r.returncode, r.stderr)
    assert lines[0] == f"evolab: {db} is not a usable evolab database ({lines[0].split('(', 1)[1]}"
    assert FAULTS[kind] in lines[0] and lines[0].endswith("move it away to start a fresh store"), lines[0]
    assert hashlib.sha256(db.read_bytes()).hexdigest() == digest
    assert sorted(p.name for p in data.iterdir()) == sorted([DB_NAME] + (["evolab.lock"] if command == "serve" else []))


def test_a_store_of_a_newer_evolab_is_one_line_and_untouched(tmp_path):
    Store(tmp_path).close()
    db = sqlite3.connect(tmp_path / DB_NAME)
    db.execute(f"PRAGMA user_version = {VERSION + 1}")
    db.close()
    digest = hashlib.sha256((tmp_path / DB_NAME).read_bytes()).hexdigest()
    r = evolab("runs", "--data", tmp_path, check=False)
    assert r.returncode == 1 and r.stderr.strip().splitlines() == [
        f"evolab: {tmp_path / DB_NAME} has schema version {VERSION + 1}; this evolab knows up to {VERSION}"
        " (a newer evolab wrote it)"]
    assert hashlib.sha256((tmp_path / DB_NAME).read_bytes()).hexdigest() == digest
    assert sorted(p.name for p in tmp_path.iterdir()) == [DB_NAME]


def test_an_empty_file_becomes_a_store_made_whole(tmp_path):
    (tmp_path / DB_NAME).write_bytes(b"")
    with Store(tmp_path) as store:
        assert store.migrated_from == 0
        main_alone = sqlite3.connect(f"file:{tmp_path / DB_NAME}?mode=ro&immutable=1", uri=True)
        try:  # the schema is in the file itself before anything is committed: not in a WAL
            assert main_alone.execute("PRAGMA user_version").fetchone()[0] == VERSION
            assert main_alone.execute("SELECT count(*) FROM runs").fetchone()[0] == 0
        finally:
            main_alone.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == [DB_NAME]


def test_commits_are_synced(tmp_path):
    """``synchronous=FULL`` in WAL mode: the WAL is synced at every commit, so a completed
    generation survives a power loss (NORMAL would survive a crash of evolab only)."""
    with Store(tmp_path) as store:
        assert store._db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert store._db.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
