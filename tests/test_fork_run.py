"""Forking a stored run (issue 12 item 1): app/runs/fork.py on real smoke runs of the small body."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.runs.fork import fork_run
from app.runs.config import RunConfig
from app.runs.runner import Runner
from app.runs.store import Store
from evolution.evaluation.serial import SerialEvaluator

REPO = Path(__file__).resolve().parent.parent
SMALL = (REPO / "bodies" / "small.body").read_text()


def drive(store, run_id, generations=None):
    rec = store.get_run(run_id)
    ev = SerialEvaluator(rec.config.eval_context())
    try:
        return Runner(store, run_id, ev).run(generations)
    finally:
        ev.close()


def comparable(stats) -> dict:
    return {k: v for k, v in stats.to_dict().items() if k not in ("seconds", "generation")}


@pytest.fixture
def parent(tmp_path):
    store = Store(tmp_path)
    cfg = RunConfig.from_preset("small", SMALL, "smoke", "quant-joint", seed=2, generations=2)
    run_id = store.create_run(cfg)
    drive(store, run_id)
    yield store, run_id
    store.close()


def test_a_fork_with_nothing_changed_reproduces_the_parents_later_generations(parent):
    store, pid = parent
    before = store.generations(pid)
    f = fork_run(store, pid, 1, generations=2)
    assert f.continues_checkpoint and f.reused_evaluations == 4 and f.remap is None
    rec = store.get_run(f.run_id)
    assert (rec.parent_run, rec.parent_generation) == (pid, 1)
    assert rec.fork == {"continues_checkpoint": True, "reused_evaluations": 4, "remap": None}
    assert store.generations(pid) == before  # the parent is untouched
    drive(store, pid, 2)  # the parent goes on: generations 2 and 3
    drive(store, f.run_id)  # the fork: its generations 1 and 2
    p, k = store.generations(pid), store.generations(f.run_id)
    assert len(p) == 4 and len(k) == 3
    assert comparable(k[0]) == comparable(p[1])
    for j in (1, 2):
        assert comparable(k[j]) == comparable(p[1 + j]), j
        pg = [h.genome for h in store.heads(pid, 1 + j)]
        kg = [h.genome for h in store.heads(f.run_id, j)]
        assert all(np.array_equal(a, b) for a, b in zip(pg, kg))
    assert store.elite_trajectory(f.run_id, 0) is not None  # the elite's replay came along


def test_a_fork_with_a_seed_diverges(parent):
    store, pid = parent
    f = fork_run(store, pid, 1, seed=99, generations=1)
    assert not f.continues_checkpoint and f.reused_evaluations == 4
    drive(store, pid, 1)
    drive(store, f.run_id)
    pg = [h.genome for h in store.heads(pid, 2)]
    kg = [h.genome for h in store.heads(f.run_id, 1)]
    assert not all(np.array_equal(a, b) for a, b in zip(pg, kg))


def test_an_earlier_generation_needs_a_seed(parent):
    store, pid = parent
    with pytest.raises(ValueError, match="fork generation 0 with --seed"):
        fork_run(store, pid, 0)
    f = fork_run(store, pid, 0, seed=5)
    assert store.heads(f.run_id, 0)[0].fitness == store.heads(pid, 0)[0].fitness
    with pytest.raises(LookupError, match="generations 0..1"):
        fork_run(store, pid, 2)
    with pytest.raises(LookupError, match="no run"):
        fork_run(store, 99, 0)


def test_a_fork_with_an_edited_body_keeps_the_weights_and_evolves(parent):
    store, pid = parent
    edited = SMALL.replace("segmentDimension 0.8, 0.3, 1.6", "segmentDimension 0.8, 0.3, 1.4")  # a shorter foot
    assert edited != SMALL
    f = fork_run(store, pid, 1, body_text=edited, body_name="small-foot", generations=1)
    assert f.remap["carried"] > 0 and f.remap["new"] == 0 and f.reused_evaluations == 0
    rec = store.get_run(f.run_id)
    assert rec.config.body_text == edited and (rec.parent_run, rec.parent_generation) == (pid, 1)
    assert rec.fork == {"continues_checkpoint": False, "reused_evaluations": 0, "remap": f.remap}
    parent_genomes = [h.genome for h in store.heads(pid, 1)]
    fork_heads = store.heads(f.run_id, 0)
    assert all(np.array_equal(a, h.genome) for a, h in zip(parent_genomes, fork_heads))
    assert any(h.fitness != p.fitness for h, p in zip(fork_heads, store.heads(pid, 1)))  # re-simulated
    drive(store, f.run_id)
    assert store.get_run(f.run_id).generations_done == 2


def test_a_fork_with_another_variant_remaps(parent):
    store, pid = parent
    f = fork_run(store, pid, 1, variant="quant-vector", seed=3, generations=1)
    assert f.remap["carried"] > 0 and f.remap["new"] > 0
    drive(store, f.run_id)
    assert store.get_run(f.run_id).config.variant == "quant-vector" and store.get_run(f.run_id).generations_done == 2


def test_verify_run_checks_every_stored_elite(parent):
    """``evolab verify``'s core on a real stored run: every generation's elite replays
    identically; a fork's generation 0 (the parent's generation G, carried) does too."""
    from app.runs.verify import verify_run

    store, pid = parent
    reports = verify_run(store, pid)
    assert [g for g, _ in reports] == [0, 1]
    assert all(r.identical and r.localised and r.frames_compared > 1 for _, r in reports)
    f = fork_run(store, pid, 1, generations=0)
    ((g, r),) = verify_run(store, f.run_id)
    assert g == 0 and r.identical
    with pytest.raises(LookupError):
        verify_run(store, 999)


def test_the_animation_variants_fork_unchanged_but_are_not_remapped(tmp_path):
    store = Store(tmp_path)
    cfg = RunConfig.from_preset("small", SMALL, "smoke", "cpg", seed=2, generations=1)
    pid = store.create_run(cfg)
    drive(store, pid)
    f = fork_run(store, pid, 0, seed=4, generations=1)
    assert f.reused_evaluations == len(store.heads(pid, 0))
    drive(store, f.run_id)
    assert store.get_run(f.run_id).generations_done == 2
    with pytest.raises(ValueError, match="cannot remap variant 'cpg'"):
        fork_run(store, pid, 0, variant="quant-joint")
    assert len(store.list_runs()) == 2  # the refused fork stored nothing
    store.close()
