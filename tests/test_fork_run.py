"""Forking a stored run: app/runs/fork.py on real smoke runs of the small body."""


import numpy as np
import pytest

from app.runs.fork import fork_run
from app.runs.config import RunConfig
from app.runs.headless import run_headless
from app.runs.store import Store
from support import REPO

SMALL = (REPO / "bodies" / "small.body").read_text()


def drive(store, run_id, generations=None):
    return run_headless(store, run_id, generations=generations)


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
    assert "it reproduces the parent's later generations" in f.describe()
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


def test_a_fork_says_so_when_the_parent_had_human_marks_after_its_generation(parent):
    """The parent's later generations were shaped by a favour on generation 1 and an answer
    on generation 2: a fork from generation 1 continues the checkpoint without them, and its
    message says its later generations differ instead of promising a reproduction."""
    store, pid = parent
    store.add_action(pid, 0, 1, "veto")  # before G: the fork's checkpoint already holds its effect
    store.add_action(pid, 1, 0, "favour")
    store.add_preference(pid, 1, 2, 3, False)
    f = fork_run(store, pid, 1, generations=2)
    assert f.continues_checkpoint and f.parent_marks_after == 2
    said = f.describe()
    assert "reproduces" not in said and "without the parent's 2 human actions and answers from generation 1 on" in said
    assert store.get_run(f.run_id).fork["parent_marks_after"] == 2


def test_a_fork_with_a_seed_diverges(parent):
    store, pid = parent
    f = fork_run(store, pid, 1, seed=99, generations=1)
    assert not f.continues_checkpoint and f.reused_evaluations == 4
    drive(store, pid, 1)
    drive(store, f.run_id)
    pg = [h.genome for h in store.heads(pid, 2)]
    kg = [h.genome for h in store.heads(f.run_id, 1)]
    assert not all(np.array_equal(a, b) for a, b in zip(pg, kg))


@pytest.mark.parametrize("model", ["family", "cmaes"])
def test_a_fork_from_any_generation_without_a_seed_reproduces_the_parent(tmp_path, model):
    """Every generation's checkpoint is stored (migration 6), so a fork of generation G with
    nothing changed is the parent's generations G+1.. bit for bit, for every G."""
    store = Store(tmp_path)
    cfg = RunConfig.from_preset("small", SMALL, "smoke", "quant-joint", seed=3, generations=4, model=model)
    pid = store.create_run(cfg)
    drive(store, pid)
    p = store.generations(pid)
    assert len(store.checkpoint_sizes(pid)) == 4 and store.checkpoint(pid)[0] == 3
    for g in (0, 1, 2):
        f = fork_run(store, pid, g)
        assert f.continues_checkpoint and store.get_run(f.run_id).generations_target == 4 - g
        drive(store, f.run_id)
        k = store.generations(f.run_id)
        assert [comparable(s) for s in k] == [comparable(s) for s in p[g:]], g
        for j in range(1, len(k)):
            assert all(np.array_equal(a.genome, b.genome)
                       for a, b in zip(store.heads(pid, g + j), store.heads(f.run_id, j)))
    store.close()


def test_a_store_without_that_generations_checkpoint_needs_a_seed(parent):
    store, pid = parent
    with store.transaction() as db:  # as a store from before migration 6 (the latest kept only)
        db.execute("DELETE FROM strategy_states WHERE run_id=? AND generation=0", (pid,))
    with pytest.raises(ValueError, match="fork it with --seed"):
        fork_run(store, pid, 0)
    f = fork_run(store, pid, 0, seed=5)
    assert store.heads(f.run_id, 0)[0].fitness == store.heads(pid, 0)[0].fitness
    with pytest.raises(LookupError, match="generations 0..1"):
        fork_run(store, pid, 2)
    with pytest.raises(LookupError, match="no run"):
        fork_run(store, 99, 0)


def test_the_checkpoints_are_small(parent):
    store, pid = parent
    assert all(0 < n < 400 for n in store.checkpoint_sizes(pid))  # the family model's: the generator alone


def test_a_fork_with_another_model_keeps_the_evaluations_and_evolves(parent):
    store, pid = parent
    f = fork_run(store, pid, 1, model="ga", generations=1)
    rec = store.get_run(f.run_id)
    assert rec.config.evolution.model == "ga" and not f.continues_checkpoint and f.reused_evaluations == 4
    assert [h.fitness for h in store.heads(f.run_id, 0)] == [h.fitness for h in store.heads(pid, 1)]
    drive(store, f.run_id)
    assert store.get_run(f.run_id).generations_done == 2


def test_a_fork_into_cmaes_needs_enough_individuals(parent):
    store, pid = parent
    runs = len(store.list_runs())
    with pytest.raises(ValueError, match="needs at least mu = lambda/2 = 10 of its individuals.*has 4"):
        fork_run(store, pid, 1, model="cmaes")
    with pytest.raises(ValueError, match="needs at least mu"):
        fork_run(store, pid, 1, preset="walk")  # a preset brings its own model (CMA-ES)
    assert len(store.list_runs()) == runs  # nothing stored


def test_a_cmaes_run_forks_with_a_seed_and_into_the_ga(tmp_path):
    store = Store(tmp_path)
    pid = store.create_run(RunConfig.from_preset("small", SMALL, "smoke", "quant-joint", seed=1, generations=2,
                                                 model="cmaes"))
    drive(store, pid)
    seeded = fork_run(store, pid, 1, seed=7, generations=1)
    ga = fork_run(store, pid, 0, model="ga", generations=1)
    for f in (seeded, ga):
        assert not f.continues_checkpoint and f.reused_evaluations == 20
        drive(store, f.run_id)
        assert store.get_run(f.run_id).generations_done == 2
    assert store.get_run(ga.run_id).config.evolution.model == "ga"
    assert not all(np.array_equal(a.genome, b.genome) for a, b in zip(store.heads(seeded.run_id, 1),
                                                                     store.heads(pid, 1)))
    store.close()


def test_a_fork_with_another_preset_re_simulates_with_its_episodes(parent):
    store, pid = parent
    f = fork_run(store, pid, 1, preset="interactive", generations=1)
    rec = store.get_run(f.run_id)
    assert rec.config.preset == "interactive" and rec.config.evolution.families == 12
    assert rec.config.physics != store.get_run(pid).config.physics
    assert f.reused_evaluations == 0 and not f.continues_checkpoint and f.remap is None
    fork_heads, parent_heads = store.heads(f.run_id, 0), store.heads(pid, 1)
    assert [h.genome_key for h in fork_heads] == [h.genome_key for h in parent_heads]  # the same genomes
    # simulated again (under the preset's episodes), not carried: new wall times, no early-out reference
    assert all(h.wall_seconds != p.wall_seconds and h.prev_best is None for h, p in zip(fork_heads, parent_heads))
    drive(store, f.run_id)
    assert len(store.heads(f.run_id, 1)) == 12  # the preset's number of families from the parent's 4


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
    assert [g for g, _, _ in reports] == [0, 1]
    assert all(r.identical and r.localised and r.frames_compared > 1 for _, r, _ in reports)
    for g, r, traj in reports:  # the hash stored with the elite (migration 7) is today's
        assert traj.hash is not None and r.hash_recorded == traj.hash == r.hash_now
        assert traj.platform["dartpy"] == r.platform["dartpy"] and "machine" in traj.platform
    f = fork_run(store, pid, 1, generations=0)
    ((g, r, traj),) = verify_run(store, f.run_id)
    assert g == 0 and r.identical and traj.hash == reports[1][2].hash  # the carried elite keeps its hash
    f = fork_run(store, pid, 0, generations=0)  # not the latest: its elite's hash comes from its elite row
    ((g, r, traj),) = verify_run(store, f.run_id)
    assert r.identical and traj.hash == reports[0][2].hash
    with store.transaction() as db:  # a hash recorded elsewhere: the frames match, the hash does not
        db.execute("UPDATE trajectories SET hash='0' WHERE run_id=? AND generation=0", (pid,))
    ((g, r, _),) = verify_run(store, pid, generations=[0])
    assert not r.identical and r.first_differing_step is None and r.fitness_now == r.fitness_recorded
    with pytest.raises(LookupError):
        verify_run(store, 999)


def test_the_animation_variants_fork_onto_an_edited_body_and_hybrid_but_not_a_network_variant(tmp_path):
    store = Store(tmp_path)
    cfg = RunConfig.from_preset("small", SMALL, "smoke", "cpg", seed=2, generations=1)
    pid = store.create_run(cfg)
    drive(store, pid)
    f = fork_run(store, pid, 0, seed=4, generations=1)
    assert f.reused_evaluations == len(store.heads(pid, 0))
    drive(store, f.run_id)
    assert store.get_run(f.run_id).generations_done == 2
    edited = SMALL.replace("segmentDimension 0.8, 0.3, 1.6", "segmentDimension 0.8, 0.3, 1.4")
    f = fork_run(store, pid, 0, body_text=edited, body_name="small-foot", generations=0)
    assert f.remap["unit"] == "genes" and f.remap["new"] == 0 and "genes carried, 0 new" in f.describe()
    assert [h.genome.tobytes() for h in store.heads(f.run_id, 0)] == [h.genome.tobytes() for h in store.heads(pid, 0)]
    f = fork_run(store, pid, 0, variant="hybrid", generations=0)  # the network is added, silent
    assert f.remap["carried"] == store.heads(pid, 0)[0].genome.size and f.remap["new"] > 0
    assert all(not h.genome[f.remap["carried"]:].any() for h in store.heads(f.run_id, 0))
    with pytest.raises(ValueError, match="cannot remap variant 'cpg' genomes onto variant 'quant-joint'"):
        fork_run(store, pid, 0, variant="quant-joint")
    assert len(store.list_runs()) == 4  # the refused fork stored nothing
    store.close()
