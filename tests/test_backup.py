"""``evolab backup``: a consistent single-file copy of a store while a real ``evolab serve``
commits generations to it (the server keeps its lock on the data directory; the backup
only reads), which ``evolab runs --data OUT`` opens as a data directory of its own."""

from __future__ import annotations

import json
import signal
import subprocess
import urllib.request
from pathlib import Path

import pytest

from app.runs.store import DB_NAME, Store
from support import evolab, get, kill_group, start_serve, stats_without_time, wait_until

SERVE_FILES = {"evolab.lock", DB_NAME, DB_NAME + "-wal", DB_NAME + "-shm"}


def post(url: str, body: dict) -> dict:
    req = urllib.request.Request(url, json.dumps(body).encode(), {"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


@pytest.fixture
def live(tmp_path):
    """A real ``evolab serve`` (small body, smoke preset, serial backend) whose current run
    is a 200-generation fork of its first: it commits a generation every fraction of a
    second while the test backs it up. (process, API base URL, data directory)."""
    data = tmp_path / "data"
    proc, base, _ = start_serve(data, "--backend", "serial")
    try:
        wait_until(lambda: get(base + "/api/run")["status"] == "finished", 120, 0.05, what="run 1 to finish")
        assert post(base + "/api/runs/1/fork", {"generation": 2, "generations": 200})["run_id"] == 2
        wait_until(lambda: get(base + "/api/run")["generation"] >= 2, 120, 0.05, what="the fork to commit")
        yield proc, base, data
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                pass
        kill_group(proc)


def copied(out: Path) -> tuple[list[dict], list, int]:
    """The runs ``evolab runs --data OUT`` lists, the fork's generations in the copy, and
    its count of stored checkpoints."""
    runs = json.loads(evolab("runs", "--data", out, "--json").stdout)
    with Store(out) as s:
        return runs, s.generations(2), len(s.checkpoint_sizes(2))


def test_a_backup_while_serve_commits_is_consistent_and_opens_as_a_data_directory(live, tmp_path):
    proc, base, data = live
    done_before = 0
    for i in range(3):
        out = tmp_path / f"backup{i}"
        r = evolab("backup", "--data", data, "--out", out)  # serve holds the data directory's lock meanwhile
        assert r.stdout.startswith(f"wrote {out / DB_NAME}: 2 runs, ") and "Traceback" not in r.stderr, r.stdout
        assert sorted(p.name for p in out.iterdir()) == [DB_NAME]  # one file
        assert set(p.name for p in data.iterdir()) <= SERVE_FILES  # nothing written beside the live store
        runs, gens, checkpoints = copied(out)
        fork = next(x for x in runs if x["id"] == 2)
        done = fork["generations_done"]
        # one commit's state: whole generations, each with its checkpoint, as the live store had them
        assert [g.generation for g in gens] == list(range(done)) and checkpoints == done and done > max(1, done_before)
        live_gens = get(base + "/api/runs/2/generations")
        assert stats_without_time(live_gens[:done]) == stats_without_time(gens)
        assert [x["id"] for x in runs] == [2, 1] and runs[1]["generations_done"] == 3
        if i < 2:  # the next backup after the server has committed more
            wait_until(lambda: get(base + "/api/run")["generation"] > done, 120, 0.05, what="another generation")
        done_before = done
    assert proc.poll() is None and get(base + "/api/run")["id"] == 2  # the server went on throughout


def test_a_backup_of_a_closed_store_then_refusals(tmp_path):
    data = tmp_path / "data"
    evolab("run", "--body", "small", "--preset", "smoke", "--backend", "serial", "--data", data)
    before = (data / DB_NAME).read_bytes()
    r = evolab("backup", "--data", data, "--out", tmp_path / "out")
    assert r.stdout.startswith(f"wrote {tmp_path / 'out' / DB_NAME}: 1 runs, 3 generations")
    assert (data / DB_NAME).read_bytes() == before and sorted(p.name for p in data.iterdir()) == [DB_NAME]
    with Store(data) as a, Store(tmp_path / "out") as b:
        assert a.list_runs() == b.list_runs() and a.generations(1) == b.generations(1)
        assert a.checkpoint(1) == b.checkpoint(1) and a.elite_trajectory(1, 2).hash == b.elite_trajectory(1, 2).hash

    def refused(r, words):
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 1 and len(lines) == 1 and words in lines[0] and "Traceback" not in r.stderr, r.stderr

    out = tmp_path / "out"
    stamp = (out / DB_NAME).read_bytes()
    refused(evolab("backup", "--data", data, "--out", out, check=False), "already exists")  # never over a store
    assert (out / DB_NAME).read_bytes() == stamp
    refused(evolab("backup", "--data", tmp_path / "nothing", "--out", tmp_path / "o2", check=False), "not a directory")
    (tmp_path / "empty").mkdir()
    refused(evolab("backup", "--data", tmp_path / "empty", "--out", tmp_path / "o3", check=False), "no store to back up")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / DB_NAME).write_bytes(before[: len(before) // 3])
    refused(evolab("backup", "--data", tmp_path / "bad", "--out", tmp_path / "o4", check=False),
            "is not a usable evolab database (cut short")
    assert not (tmp_path / "o4" / DB_NAME).exists() and sorted(p.name for p in (tmp_path / "bad").iterdir()) == [DB_NAME]
