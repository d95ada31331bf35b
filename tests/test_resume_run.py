"""The run browser's lab side: ``Lab.run_rows`` (every stored run with its model and best
fitness, newest first) and ``Lab.resume_run`` (a stored run becomes the current one, from
its last completed generation; a refusal leaves the current run going), also as
``POST /api/runs/{id}/resume``."""

from __future__ import annotations

import pytest

from app.lab import InvalidRequest, Lab, NotFound
from support import api_client, small_lab, wait_until


@pytest.fixture
def lab(tmp_path):
    with small_lab(tmp_path, start=False) as lab:
        yield lab


def one_generation(lab: Lab) -> None:
    run_id, done = lab.current_run_id, lab.snapshot().generation
    lab.step()
    wait_until(lambda: len(lab.generations(run_id)) > done and lab.snapshot().status == "paused", 60,
               what="a generation")


def test_run_rows_list_every_run_newest_first_with_model_and_best(lab):
    first = lab.start()
    one_generation(lab)
    second = lab.restart(variant="quant-joint")
    rows = lab.run_rows()
    assert [r.run.id for r in rows] == [second, first]
    assert [r.run.variant for r in rows] == ["quant-joint", "sin"]
    assert rows[0].model == rows[1].model == "family"
    assert rows[0].best is None  # no generation yet
    assert rows[1].best == pytest.approx(max(g.best for g in lab.generations(first)))


def test_resume_run_makes_a_stored_run_current_from_its_last_generation(lab):
    first = lab.start()
    one_generation(lab)
    second = lab.restart(variant="quant-joint", seed=3)
    lab.pause()
    assert lab.resume_run(first) == first
    snap = lab.snapshot()
    assert (snap.id, snap.variant) == (first, "sin")
    assert lab.run_summary(second).status == "stopped"
    lab.pause()
    wait_until(lambda: lab.snapshot().status in ("paused", "finished"), 60, what="the resumed run to pause")
    gens = lab.generations(first)
    assert [g.generation for g in gens] == list(range(len(gens))) and len(gens) >= 1  # no generation twice
    assert lab.resume_run(second) == second and lab.snapshot().id == second


def test_resume_run_refusals_leave_the_current_run(lab, monkeypatch):
    first = lab.start()
    one_generation(lab)
    runner = lab._state.current.runner
    with pytest.raises(NotFound):
        lab.resume_run(999)
    second = lab.restart(seed=5)
    runner = lab._state.current.runner

    def failing_probe(config):
        raise InvalidRequest("body small: the probe failed")

    monkeypatch.setattr(lab._runs, "probe", failing_probe)
    with pytest.raises(InvalidRequest):
        lab.resume_run(first)
    assert lab.current_run_id == second and lab._state.current.runner is runner  # untouched
    assert lab.run_summary(first).status == "stopped"


def test_resume_run_of_a_finished_run_goes_on(lab):
    first = lab.start()
    target = lab.run_summary(first).generations_target
    lab.resume()  # to its end (the smoke preset: a few small generations)
    wait_until(lambda: lab.snapshot().status == "finished", 120, what="the run to finish")
    second = lab.restart(seed=9)
    lab.pause()
    lab.resume_run(first)
    wait_until(lambda: len(lab.generations(first)) > target, 120, what="a generation past the old target")
    lab.pause()
    assert lab.current_run_id == first and lab.run_summary(second).status == "stopped"


def test_resume_over_the_api(lab):
    first = lab.start()
    one_generation(lab)
    second = lab.restart(seed=4)
    lab.pause()
    with api_client(lab) as client:
        assert client.post("/api/runs/999/resume").status_code == 404
        assert "no run 999" in client.post("/api/runs/999/resume").json()["detail"]
        assert client.get("/api/run").json()["id"] == second
        r = client.post(f"/api/runs/{first}/resume")
        assert r.status_code == 200, r.text
        assert r.json()["run_id"] == first
        info = client.get("/api/run").json()
        assert info["id"] == first and info["generation"] >= 1  # from its last completed generation
        assert {s["id"]: s["status"] for s in client.get("/api/runs").json()}[second] == "stopped"
        lab.pause()


def test_the_terminal_says_new_and_resumed_runs_and_never_prints_a_generation_twice(lab):
    """serve's terminal (:class:`app.cli.serve.Terminal`) as the lab's listener: a restart is a
    new run naming its parent; resuming the first run from the run browser says "resumed" and
    how far it had got, and does not print its last generation again."""
    import io

    from app.cli.serve import Terminal

    out = io.StringIO()
    terminal = Terminal(lab, out)
    lab.subscribe(terminal)
    first = lab.start()
    terminal.started(first, lab.resumed)
    terminal.ready()
    one_generation(lab)
    second = lab.restart(variant="quant-joint", seed=3)
    lab.pause()
    lab.resume_run(first)
    lab.pause()
    wait_until(lambda: lab.snapshot().status in ("paused", "finished"), 60, what="the resumed run to pause")
    lab.flush_events()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith(f"evolab: new run {first}: body small"), lines
    assert sum(f"run {first} generation 0: best" in x for x in lines) == 1, lines
    assert any(x.startswith(f"evolab: new run {second} (from run {first}): body small") for x in lines), lines
    assert any(x.startswith(f"evolab: resumed run {first}, 1 of 3 generations complete: body small")
               for x in lines), lines
    assert not any(x.startswith(f"evolab: new run {first}") for x in lines[1:]), lines  # it was resumed, not new
    assert "1 worker" in lines[0] and "1 workers" not in lines[0]
