"""CMA-ES behind the strategy seam: deterministic on every backend, exact after kill -9,
its state JSON in the checkpoint, human marks honoured (evolution.strategies.cmaes)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from app.runs.config import RunConfig
from app.runs.headless import run_headless
from app.runs.runner import Runner, RunListener
from app.runs.store import Store
from evolution.strategies.marks import Marks, NoPicks
from evolution.strategies.cmaes import CmaesStrategy
from evolution.evaluation.factory import make_evaluator
from evolution.evaluation.fitness import Outcome
from evolution.genome import GenomeSpace
from evolution.individual import Evaluation, Individual
from evolution.settings import EvolutionSettings
from sim.parser import load_body
from sim.settings import PhysicsSettings
from support import kill_9_mid_run_then_resume, REPO, stats_without_time

SMALL = REPO / "bodies" / "small.body"
SETTINGS = EvolutionSettings(model="cmaes", families=6, members=1, rounds=1, generations=4)


def config(seed=5, variant="cpg", generations=4) -> RunConfig:
    b = load_body(SMALL)
    cfg = RunConfig.from_preset(b.name, b.source, "smoke", variant, seed, generations, "cmaes")
    return replace(cfg, evolution=replace(SETTINGS, generations=generations), physics=PhysicsSettings(episode_steps=80),
                   record_every=10)



def headless(tmp_path, name, backend, workers=None, listener=None, cfg=None):
    store = Store(tmp_path / name)
    cfg = cfg or config()
    run_id = store.create_run(cfg)
    run_headless(store, run_id, cfg, backend=backend, workers=workers, listener=listener)
    gens = store.generations(run_id)
    cp = store.checkpoint(run_id)
    store.close()
    return gens, cp


def test_same_seed_same_statistics_on_every_backend_and_worker_count(tmp_path):
    serial, cp = headless(tmp_path, "serial", "serial")
    one, _ = headless(tmp_path, "p1", "process", 1)
    two, _ = headless(tmp_path, "p2", "process", 2)
    ray, _ = headless(tmp_path, "ray", "ray", 2)
    assert stats_without_time(serial) == stats_without_time(one) == stats_without_time(two) == stats_without_time(ray)
    assert len(serial) == 4 and all(g.evaluations == 6 for g in serial)
    assert serial[-1].mean > serial[0].mean  # it learns something even in 4 generations (the population; CMA-ES keeps no elite)
    other, _ = headless(tmp_path, "other", "serial", cfg=config(seed=6))
    assert stats_without_time(other) != stats_without_time(serial)
    # the state is the checkpoint: JSON, with the RNG and the optimiser's mean and sigma
    state = json.loads(json.dumps(cp[1]))
    assert set(state) >= {"rng", "cmaes", "prev_best", "mode"}
    # told 3 times: the last generation's ranking is told when the next is bred (its marks known)
    assert len(state["cmaes"]["mean"]) > 0 and state["cmaes"]["sigma"] > 0 and state["cmaes"]["iteration"] == 3


def test_numpys_global_rng_does_not_change_a_run(tmp_path):
    class Scramble(RunListener):
        def on_generation(self, generation, stats, heads):
            np.random.seed(generation + 12345)  # what any other library in the process might do
            np.random.standard_normal(1000)

    plain, _ = headless(tmp_path, "plain", "serial")
    scrambled, _ = headless(tmp_path, "scrambled", "serial", listener=Scramble())
    assert stats_without_time(plain) == stats_without_time(scrambled)


def test_kill_9_mid_run_then_resume_gives_the_uninterrupted_statistics(tmp_path):
    args = ["--body", SMALL, "--preset", "smoke", "--model", "cmaes", "--variant", "cpg", "--generations", 6,
            "--seed", 9, "--backend", "process", "--workers", 2, "--json"]
    reference, resumed = kill_9_mid_run_then_resume(tmp_path, args, 6, seen=2)
    assert resumed["status"] == "finished" and len(resumed["generations"]) == 6
    assert stats_without_time(resumed["generations"]) == stats_without_time(reference["generations"])


# ---- human marks ------------------------------------------------------------------------
def evaluated(genome, fitness):
    return Individual(genome, Evaluation(fitness, Outcome.COMPLETED, 10, 0.0), "sample")


def told_ranking(strategy, heads, marks, mode="fitness"):
    told, ranks = strategy._ranking(heads, marks, mode)
    assert all(any(t is h for h in heads + marks.favour + marks.elite) for t in told)
    return told, ranks


def test_favour_ranks_first_veto_last_and_elite_is_carried_unchanged():
    space = GenomeSpace(5, 0.3)
    st = CmaesStrategy(SETTINGS, space)
    state = st.init(1)
    gen, state = st.generation(state, None, Marks(), "fitness")
    pop = gen.ask()
    assert len(pop) == 6 and all(i.origin == "initial" for i in pop)
    heads = [evaluated(i.genome, float(k)) for k, i in enumerate(pop)]  # fitness 0 .. 5
    marks = Marks()
    marks.apply("favour", heads[1])
    marks.apply("veto", heads[5])  # the fittest, vetoed
    marks.apply("elite", heads[2])
    order, ranks = told_ranking(st, heads, marks)
    assert order[0] is heads[1] and order[-1] is heads[5] and ranks == list(range(6))
    assert order[1:5] == [heads[4], heads[3], heads[2], heads[0]]  # the rest by fitness
    nxt, _ = st.generation(state, heads, marks, "fitness")
    new = nxt.ask()
    assert new[0].origin == "human-elite" and np.array_equal(new[0].genome, heads[2].genome)
    assert all(i.origin == "sample" for i in new[1:])
    # a vetoed elite is not carried
    marks.apply("elite", heads[5])
    marks.apply("veto", heads[5])
    again, _ = st.generation(state, heads, marks, "fitness")
    assert not any(np.array_equal(i.genome, heads[5].genome) for i in again.ask())


def test_a_favoured_outsider_replaces_the_worst_and_aesthetic_mode_learns_from_the_picks_only():
    st = CmaesStrategy(SETTINGS, GenomeSpace(5, 0.3))
    state = st.init(2)
    gen, state = st.generation(state, None, Marks(), "fitness")
    heads = [evaluated(i.genome, float(k)) for k, i in enumerate(gen.ask())]
    outsider = evaluated(np.full(5, 0.1), -1.0)  # of an earlier generation
    marks = Marks()
    marks.apply("favour", outsider)
    order, _ = told_ranking(st, heads, marks)
    assert order[0] is outsider and heads[0] not in order and len(order) == 6
    picks = Marks()
    picks.apply("favour", heads[0])
    picks.apply("favour", heads[3])
    order, _ = told_ranking(st, heads, picks, "aesthetic")
    assert set(map(id, order)) == {id(heads[0]), id(heads[3])} and len(order) == 6
    with pytest.raises(NoPicks, match="pick"):
        st.generation(state, heads, Marks(), "aesthetic")
    # the mean moves towards the picks
    nxt_state = st.generation(state, heads, picks, "aesthetic")[1]
    mean = np.array(nxt_state["cmaes"]["mean"])
    target = (heads[0].genome + heads[3].genome) / 2
    assert np.linalg.norm(mean - target) < np.linalg.norm(target)


def test_marks_through_the_runner_reach_the_next_cmaes_generation(tmp_path):
    store = Store(tmp_path)
    cfg = config(generations=2)
    run_id = store.create_run(cfg)
    with make_evaluator("serial", cfg.eval_context()) as ev:
        runner = Runner(store, run_id, ev)
        runner.run(1)
        elite_genome = runner.heads[3].genome.copy()
        runner.mark(0, 3, "elite")
        runner.run(1)
    heads = store.heads(run_id, 1)
    assert heads[0].origin == "human-elite" and np.array_equal(heads[0].genome, elite_genome)
    assert [a.applied_generation for a in store.actions(run_id)] == [1]
    store.close()


def test_separable_cma_for_long_genomes():
    long = CmaesStrategy(replace(SETTINGS, cma_full_max=10), GenomeSpace(50, 0.1))
    short = CmaesStrategy(SETTINGS, GenomeSpace(50, 0.1))
    assert long.separable and not short.separable
    s = long.init(0)
    assert s["cmaes"]["separable"] is True
    gen, _ = long.generation(s, None, Marks(), "fitness")
    assert len(gen.ask()) == 6


def test_the_taste_pull_moves_the_centre_by_exactly_its_step_after_the_tell():
    """docs/design.md §10, the pull: the same tell with and without ``Marks.pull`` gives
    centres exactly the pull apart, and the next samples follow the moved centre."""
    space = GenomeSpace(5, 0.3)
    st = CmaesStrategy(SETTINGS, space)
    state = st.init(3)
    gen, state = st.generation(state, None, Marks(), "fitness")
    heads = [evaluated(i.genome, float(k)) for k, i in enumerate(gen.ask())]
    pull = np.array([0.0, 0.15, 0.0, -0.05, 0.0])
    _, plain = st.generation(state, heads, Marks(), "fitness")
    pulled_gen, pulled = st.generation(state, heads, Marks(pull=pull), "fitness")
    moved = np.array(pulled["cmaes"]["mean"]) - np.array(plain["cmaes"]["mean"])
    np.testing.assert_allclose(moved, pull, atol=1e-12)
    assert plain["cmaes"]["sigma"] == pulled["cmaes"]["sigma"]  # the step size is the search's own
    plain_gen, _ = st.generation(state, heads, Marks(), "fitness")
    shift = np.mean([p.genome - q.genome for p, q in zip(pulled_gen.ask(), plain_gen.ask())], axis=0)
    np.testing.assert_allclose(shift, pull, atol=1e-9)  # the same draws, around the moved centre
    with pytest.raises(ValueError, match="a pull of 4 genes for a mean of 5"):
        st.generation(state, heads, Marks(pull=pull[:4]), "fitness")
