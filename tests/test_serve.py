"""`evolab serve` as a real process: it starts, serves both URLs, refuses unsafe binding,
and after SIGKILL in the middle of a generation a new `evolab serve` resumes the run from its
last complete generation."""

import os
import signal
import subprocess
import sys
import threading
import time
import urllib.request

import pytest

from app.runs.store import Store
from support import free_port, get, kill_group, newest_run_done, REPO, scaled, spawn_serve, start_serve, wait_until



def test_sigkill_during_a_generation_then_serve_again_resumes(tmp_path):
    proc, base, vport = start_serve(tmp_path)
    try:
        run = get(base + "/api/run")
        run_id = run["id"]
        # both servers answer
        with urllib.request.urlopen(f"http://127.0.0.1:{vport}/", timeout=5) as r:
            assert r.status == 200
        with urllib.request.urlopen(base + "/", timeout=5) as r:
            assert b"evolab" in r.read()
        # a generation in flight, after at least one complete one
        wait_until(lambda: (lambda r: r["generation"] >= 1 and r["progress"]["done"] > 0
                          and r["status"] == "running")(get(base + "/api/run")), 120.0, 0.05,
                   what="a generation in flight")
        before = get(base + "/api/run")["generation"]
        os.killpg(proc.pid, signal.SIGSTOP)  # stopped where we look: the store as it is when killed
        seen = newest_run_done(tmp_path / "evolab.sqlite")
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        kill_group(proc)
    s = Store(tmp_path)
    done = s.get_run(run_id).generations_done
    assert done == seen >= before and len(s.generations(run_id)) == done  # whole generations only
    s.close()
    proc, base, _ = start_serve(tmp_path)
    try:
        run = get(base + "/api/run")
        assert run["id"] == run_id  # the same run, resumed
        assert run["generation"] == done
        wait_until(lambda: get(base + "/api/run")["generation"] > done or get(base + "/api/run")["status"] == "finished",
                 120.0, 0.05, what="the resumed run to advance")
        gens = get(base + f"/api/runs/{run_id}/generations")
        assert [g["generation"] for g in gens] == list(range(len(gens)))
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=scaled(60))
        except subprocess.TimeoutExpired:
            kill_group(proc)
            raise
    assert proc.returncode == 0, out
    assert "committed generations are safe" in out


def test_serve_refuses_a_public_host_without_token(tmp_path):
    r = subprocess.run([sys.executable, "-m", "app.cli", "serve", "--host", "0.0.0.0", "--data", str(tmp_path)],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "requires --token" in r.stderr and "Traceback" not in r.stderr


def test_serve_reports_a_broken_body_with_line_and_column(tmp_path):
    bad = tmp_path / "bad.body"
    bad.write_text("basesegment 0\n\nsegment\nsegmentID 0\nsegmentType 7\n")
    r = subprocess.run([sys.executable, "-m", "app.cli", "serve", "--body", str(bad), "--data", str(tmp_path),
                        "--port", str(free_port()), "--viser-port", str(free_port())],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and r.stderr.startswith(f"{bad}:5:13:") and "Traceback" not in r.stderr


def _lines(proc) -> tuple[list[str], threading.Thread]:
    """A thread reading ``proc``'s stdout into a list (the test polls it; join the thread
    once the process has ended for all it printed)."""
    out: list[str] = []

    def read():
        for line in proc.stdout:
            out.append(line.rstrip("\n"))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    return out, reader


def _stop(proc) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(60)
    except subprocess.TimeoutExpired:
        kill_group(proc)
        raise


def test_the_terminal_says_what_runs_where_and_one_line_per_generation(tmp_path):
    import re

    proc, base, vport = start_serve(tmp_path, "--paused")  # a new run, paused before generation 0
    out, reader = _lines(proc)
    try:
        wait_until(lambda: any("Ctrl-C to stop" in x for x in out), 30, 0.05, what="the opening lines")
        run_id = get(base + "/api/run")["id"]
    finally:
        _stop(proc)
    reader.join(10)
    opening = [x for x in out if x.startswith("evolab: ")]
    assert opening[0] == f"evolab: new run {run_id}: body small, preset smoke, variant sin, seed 0, 2 workers"
    assert f"evolab: open the lab: http://127.0.0.1:{vport}" in opening
    assert any(x.startswith("evolab: Ctrl-C to stop") for x in opening)
    assert not any("viser" in x.lower() and "http" in x.lower() for x in out)  # one URL to open, ours
    assert not any(re.search(r"generation \d+: best", x) for x in out)  # paused: no generation ran

    proc, base, vport = start_serve(tmp_path, "--paused")  # resumed; one generation stepped, then stopped
    out, reader = _lines(proc)
    try:
        wait_until(lambda: any("Ctrl-C to stop" in x for x in out), 30, 0.05, what="the opening lines")
        req = urllib.request.Request(base + "/api/run/step", data=b"{}", method="POST",
                                     headers={"Content-Type": "application/json"})
        urllib.request.urlopen(req, timeout=30).close()
        wait_until(lambda: any(f"run {run_id} generation 0: best" in x for x in out), 120, 0.1,
                   what="generation 0's line")
    finally:
        _stop(proc)
    reader.join(10)
    assert out[0].startswith(f"evolab: resumed run {run_id}, 0 of 3 generations complete: "), out[0]

    proc, base, vport = start_serve(tmp_path)  # resumed again: its last 2 generations, generation 0 not re-printed
    out, reader = _lines(proc)
    try:
        wait_until(lambda: any(f"run {run_id} finished" in x for x in out), 180, 0.1, what="the run to finish")
        run = get(base + "/api/run")
        gens = get(base + f"/api/runs/{run_id}/generations")
    finally:
        _stop(proc)
    reader.join(10)
    assert out[0] == (f"evolab: resumed run {run_id}, 1 of 3 generations complete: body small, preset smoke,"
                      " variant sin, seed 0, 2 workers")
    pattern = re.compile(rf"evolab: run {run_id} generation (\d+): best (\S+)  mean (\S+)  null-AI (\S+)  (\S+) s$")
    rows = [pattern.match(x) for x in out if pattern.match(x)]
    assert [int(m[1]) for m in rows] == [g["generation"] for g in gens][1:] == [1, 2]
    for m, g in zip(rows, gens[1:]):
        assert float(m[2]) == pytest.approx(g["best"], abs=5e-4) and float(m[3]) == pytest.approx(g["mean"], abs=5e-4)
        assert float(m[4]) == pytest.approx(run["null_fitness"], abs=5e-4)
        assert float(m[5]) == pytest.approx(g["seconds"], abs=0.05)
    first_gen = next(i for i, x in enumerate(out) if pattern.match(x))
    assert first_gen > next(i for i, x in enumerate(out) if "Ctrl-C to stop" in x)  # after the opening lines


def test_ctrl_c_at_any_moment_of_the_start_ends_serve_without_a_traceback(tmp_path):
    """Ctrl-C as a terminal sends it (to the whole process group: serve and its workers) at
    moments spread over the start — modules loading, the store and the run's probe, the
    workers spawning — and once it serves: ``serve`` ends with one line or its stop message,
    never a traceback from it or a worker (measured before: pydantic-core turned the
    interrupt into a SchemaError, a half-imported module into a TypeError, a worker spawned
    as its parent stopped into an EOFError)."""
    moments = (0.2, 0.5, 0.9, 1.4, "serving")  # s after the process starts; the start takes ~2-4 s here
    for moment in moments:
        proc, _, _ = spawn_serve(tmp_path / str(moment))
        out, reader = _lines(proc)
        try:
            if moment == "serving":
                wait_until(lambda: any("Ctrl-C to stop" in line for line in out), 90, what="serve to be ready")
            else:
                time.sleep(moment)  # a moment of the start, not a condition: nothing shows where it is
            os.killpg(proc.pid, signal.SIGINT)
            rc = proc.wait(60)
        finally:
            kill_group(proc)
        reader.join(10)  # everything it and its workers printed
        text = "\n".join(out)
        assert "Traceback" not in text and "Error" not in text, (moment, text)
        assert rc in (0, 130, -signal.SIGINT), (moment, rc, text)
        if moment == "serving":  # uvicorn's own Ctrl-C, no word about a deferred one
            assert rc == 0 and "evolab: stopping; committed generations are safe" in text
            assert "stopping once started" not in text, text
