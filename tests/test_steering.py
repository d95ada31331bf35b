"""Steering by taste in a real run: pairwise answers and standing preferences stored, taken at the
next breeding, kept in the checkpoint (resume and forks exact), and over the API."""

from __future__ import annotations

import numpy as np
import pytest

from app.runs.config import RunConfig
from app.runs.runner import Runner
from app.runs.store import Store
from evolution.evaluation.fitness import Outcome
from evolution.evaluation.serial import SerialEvaluator
from evolution.individual import Evaluation, Individual
from evolution.strategies.preference import Taste, features, steer
from sim.measure import STYLE_KEYS, Style
from sim.parser import load_body
from support import REPO, api_client, completed, small_lab, stats_without_time

SMALL = load_body(REPO / "bodies" / "small.body")


def cfg(seed: int = 4, generations: int = 4) -> RunConfig:
    return RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", "cpg", seed, generations, "cmaes")


def runner(store: Store, run_id: int) -> Runner:
    return Runner(store, run_id, SerialEvaluator(store.get_run(run_id).config.eval_context()))


def styled(knee: float, fitness: float, outcome=Outcome.COMPLETED) -> Individual:
    style = Style(**{k: (knee if k == "knee_flexion_deg" else 0.0) for k in STYLE_KEYS})
    return Individual(np.array([knee, fitness]), Evaluation(fitness, outcome, 10, 0.0, style=style), "sample")


def test_the_blend_ranks_by_the_taste_and_the_fallen_last():
    heads = [styled(k, f) for k, f in ((10, 5.0), (40, 1.0), (20, 3.0), (90, 9.0))]
    heads[3] = styled(90, 9.0, Outcome.DROPPED)  # the most knee, but it fell
    z, eligible = features(heads)
    taste = Taste()
    taste.stand("0-1", z[1], +1)  # more like the bent-knee one
    only_taste = steer([heads], taste, 1.0)
    order = sorted(range(4), key=lambda i: -only_taste[heads[i].key])
    assert order == [1, 2, 0, 3]
    assert steer([heads], taste, 0.0) == {} and steer([heads], Taste(), 1.0) == {}  # fitness alone


def play(store: Store, run_id: int, steps) -> list:
    """Run generation by generation, doing ``steps[g](runner)`` after generation g; a new
    Runner (a restart from the store) after every generation when ``restart``."""
    r = runner(store, run_id)
    for g in range(cfg().evolution.generations):
        r.run_generation()
        if g in steps:
            steps[g](r)
    return store.generations(run_id)


def say(r: Runner) -> None:
    """What a person does after a generation: an answer, a standing preference, a favour."""
    g = r.next_generation - 1
    assert r.prefer(g, 0, 1).recorded
    assert not r.prefer(g, 0, 1).recorded  # the same answer again: once
    assert r.prefer(g, 2, 3, same=True).recorded
    assert r.mark(g, 2, "more").recorded


def test_answers_and_standing_preferences_are_stored_applied_and_resumed_exactly(tmp_path):
    ref_store = Store(tmp_path / "ref")
    ref = ref_store.create_run(cfg())
    reference = play(ref_store, ref, {0: say, 1: lambda r: r.mark(1, 0, "favour")})
    prefs = ref_store.preferences(ref)
    assert [(p.generation, p.better, p.worse, p.same, p.applied_generation) for p in prefs] == [
        (0, 0, 1, False, 1), (0, 2, 3, True, 1)]
    _, state = ref_store.checkpoint(ref)
    taste = Taste.from_dict(state["taste"])
    assert "0-2" in taste.directions and len(taste.diffs) >= 3  # the model's state is the checkpoint's
    unsteered_store = Store(tmp_path / "plain")
    plain = unsteered_store.create_run(cfg())
    unsteered = play(unsteered_store, plain, {})
    assert stats_without_time(unsteered)[:1] == stats_without_time(reference)[:1]
    assert stats_without_time(unsteered)[1:] != stats_without_time(reference)[1:]  # the answers changed the run

    # killed after generation 0 with the answers pending: the next Runner takes them from the store
    store = Store(tmp_path / "killed")
    run_id = store.create_run(cfg())
    r = runner(store, run_id)
    r.run_generation()
    say(r)
    del r
    again = runner(store, run_id)
    again.run_generation()
    again.mark(1, 0, "favour")
    del again
    last = runner(store, run_id)  # killed after generation 1: taste and weight from the checkpoint
    assert "0-2" in last.taste.directions and last.standing() == ["0-2"]
    while not last.finished:
        last.run_generation()
    assert stats_without_time(store.generations(run_id)) == stats_without_time(reference)
    for s in (ref_store, unsteered_store, store):
        s.close()


def test_a_clear_ends_a_standing_preference(tmp_path):
    store = Store(tmp_path)
    run_id = store.create_run(cfg())
    r = runner(store, run_id)
    r.run_generation()
    r.mark(0, 2, "more")
    r.run_generation()
    assert r.standing() == ["0-2"]
    assert r.mark(0, 2, "clear").recorded  # applied already, but its direction is still held
    assert r.standing() == []
    r.run_generation()
    _, state = store.checkpoint(run_id)
    assert state["taste"]["directions"] == {}
    store.close()


def test_the_pairwise_api(tmp_path):
    with small_lab(tmp_path, seed=5, variant="cpg") as lab, api_client(lab) as client:
        assert client.get("/api/pair").status_code == 404  # nothing complete yet
        run = completed(client)
        pair = client.get("/api/pair").json()
        assert pair["generation"] == 0 and pair["a"] != pair["b"] and pair["run_id"] == run["id"]
        body = {"better": pair["a"], "worse": pair["b"]}
        first = client.post("/api/preference", json=body)
        assert first.status_code == 200 and first.json()["recorded"] and first.json()["applies_at"] == 1
        assert client.post("/api/preference", json=body).json()["recorded"] is False  # idempotent
        for bad, code in (({"better": "0-x", "worse": "0-1"}, 422), ({"better": "0-0", "worse": "0-99"}, 404),
                          ({"better": "0-0", "worse": "1-1"}, 422), ({"better": "0-0", "worse": "0-0"}, 422),
                          ({"better": "5-0", "worse": "5-1"}, 404), ({"better": "0-0"}, 422)):
            r = client.post("/api/preference", json=bad)
            assert r.status_code == code, (bad, r.text)
            assert "detail" in r.json()
        assert client.post("/api/run/steering", json={"weight": 1.5}).status_code == 422
        assert client.post("/api/run/steering", json={"weight": 0.8}).status_code == 200
        assert client.get("/api/run").json()["steer_weight"] == pytest.approx(0.8)
        assert client.post("/api/selection", json={"individual": pair["a"], "action": "more"}).json()["recorded"]
        assert client.get("/api/run").json()["standing"] == [pair["a"]]
        stored = client.get(f"/api/runs/{run['id']}/preferences").json()
        assert [(p["generation"], p["better"], p["same"], p["applied_generation"]) for p in stored] == [
            (0, int(pair["a"].split("-")[1]), False, None)]
        completed(client, 2)
        stored = client.get(f"/api/runs/{run['id']}/preferences").json()
        assert stored[0]["applied_generation"] == 1
        assert client.get("/api/run").json()["steer_weight"] == pytest.approx(0.8)  # in the checkpoint
