"""Hostile input at the command line and in the store: limits at every door (one line, exit 1),
data directory faults (one line), disk full during a commit (the run stops, what was
committed stays readable), SIGINT on a backgrounded `evolab run` (SIGINT ignored by the
shell) stops it and `evolab resume` ends at the uninterrupted statistics."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from app.runs.config import RunConfig
from app.runs.errors import StoreWriteError
from app.runs.runner import Runner
from app.runs.store import DB_NAME, Store
from evolution.evaluation.serial import SerialEvaluator
from sim.parser import MAX_BODY_BYTES, MAX_SEGMENTS
from support import REPO, degenerate_body, free_port, newest_run_done, scaled, stats_without_time

SMALL = REPO / "bodies" / "small.body"
EVOLAB = [sys.executable, "-m", "app.cli"]


def evolab(*args, timeout=120):
    return subprocess.run(EVOLAB + [str(a) for a in args], capture_output=True, text=True, cwd=REPO,
                          timeout=timeout)


def one_line_failure(r, *words):
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def hostile_bodies(tmp_path_factory):
    d = tmp_path_factory.mktemp("bodies")
    big = d / "big.body"
    big.write_text(SMALL.read_text() + "# " + "x" * MAX_BODY_BYTES + "\n")
    many = d / "many.body"
    many.write_text(degenerate_body(MAX_SEGMENTS + 1))
    return {"too large": big, "segments": many}


@pytest.mark.parametrize("kind", ["too large", "segments"])
@pytest.mark.parametrize("command", ["check-body", "simulate", "run", "serve"])
def test_the_body_limits_apply_at_every_cli_door(tmp_path, hostile_bodies, kind, command):
    f = hostile_bodies[kind]
    if command in ("check-body", "simulate"):
        r = evolab(command, f)
    elif command == "run":
        r = evolab("run", "--body", f, "--preset", "smoke", "--data", tmp_path, "--backend", "serial")
    else:
        r = evolab("serve", "--body", f, "--data", tmp_path, "--port", free_port(), "--viser-port", free_port())
    line = one_line_failure(r, str(f))
    assert ("too large" in line) if kind == "too large" else (str(MAX_SEGMENTS) in line), line


def test_data_directory_faults_are_one_line(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("not a directory")
    one_line_failure(evolab("runs", "--data", a_file), "is a file, not a directory")
    one_line_failure(evolab("run", "--body", SMALL, "--preset", "smoke", "--data", a_file), "is a file")
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / DB_NAME).write_bytes(b"SQLite format 3\x00" + b"\x13" * 5000)
    one_line_failure(evolab("runs", "--data", corrupt), "not a usable evolab database")
    one_line_failure(evolab("serve", "--data", corrupt, "--port", free_port(), "--viser-port", free_port()),
                     "not a usable evolab database")
    under_a_file = a_file / "runs"
    one_line_failure(evolab("runs", "--data", under_a_file), "cannot create the data directory")


def test_a_truncated_database_is_refused(tmp_path):
    data = tmp_path / "data"
    assert evolab("run", "--body", SMALL, "--preset", "smoke", "--generations", 1, "--data", data,
                  "--backend", "serial").returncode == 0
    db = data / DB_NAME
    with sqlite3.connect(db) as con:  # everything into the main file, then cut it in half
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.close()
    raw = db.read_bytes()
    db.write_bytes(raw[: len(raw) // 2])
    one_line_failure(evolab("runs", "--data", data), str(db))


def test_disk_full_during_a_commit_stops_the_run_and_keeps_the_completed_generations(tmp_path):
    store = Store(tmp_path)
    cfg = RunConfig.from_preset("small", SMALL.read_text(), "smoke", "sin", 4, generations=6)
    run_id = store.create_run(cfg)
    with SerialEvaluator(cfg.eval_context()) as ev:
        runner = Runner(store, run_id, ev)
        assert runner.run(2) == "finished"
        pages = store._db.execute("PRAGMA page_count").fetchone()[0]
        store._db.execute(f"PRAGMA max_page_count = {pages}")  # the disk is now full
        with pytest.raises(StoreWriteError) as e:
            runner.run(2)
    msg = str(e.value)
    assert "\n" not in msg and "cannot store generation 2" in msg and "2 completed generations are safe" in msg
    store.close()
    again = Store(tmp_path)  # readable, whole generations only
    assert [g.generation for g in again.generations(run_id)] == [0, 1]
    assert again.checkpoint(run_id)[0] == 1
    again.close()


def _ignore_sigint():  # what a shell does for a command started with `&`
    signal.signal(signal.SIGINT, signal.SIG_IGN)



def test_sigint_stops_a_backgrounded_run_and_resume_gives_the_uninterrupted_statistics(tmp_path):
    args = ["--body", SMALL, "--preset", "smoke", "--generations", 6, "--seed", 8, "--backend", "process",
            "--workers", 1, "--json"]
    reference = json.loads(evolab("run", *args, "--data", tmp_path / "ref", timeout=300).stdout)
    data = tmp_path / "int"
    proc = subprocess.Popen(EVOLAB + ["run"] + [str(a) for a in args] + ["--data", str(data)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_ignore_sigint)
    try:
        deadline = time.monotonic() + scaled(120)
        while newest_run_done(data / DB_NAME) < 2 and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        assert newest_run_done(data / DB_NAME) < 6, "the run finished before it could be interrupted"
        at_signal = newest_run_done(data / DB_NAME)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=scaled(30))
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "interrupted" in err, (proc.returncode, err)
    s = Store(data)
    rec = s.list_runs()[0]
    # stopped at once: the generation in flight at the signal is the last one (none begun after it)
    assert rec.status == "stopped" and 2 <= rec.generations_done <= at_signal + 1 and rec.generations_done < 6
    s.close()
    r = evolab("resume", rec.id, "--data", data, "--backend", "process", "--workers", 1, "--json", timeout=300)
    resumed = json.loads(r.stdout)
    assert resumed["status"] == "finished"
    assert stats_without_time(resumed["generations"]) == stats_without_time(reference["generations"])
