"""The walking fitness' robustness options: training pushes (the same for every episode of a
generation, different between generations, stored and replayed) and the heading term; the
``walk-robust`` preset (README "Walking: robustness")."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from app.runs.config import RunConfig
from app.runs.export import export_genome
from app.runs.generation import generation_pushes
from app.runs.genome_file import read_genome_file
from app.runs.headless import run_headless
from app.runs.store import Store
from app.runs.verify import verify_run
from evolution.evaluation.episode import EpisodeEvaluator
from evolution.evaluation.fitness import FitnessRule, training_pushes
from evolution.evaluation.pool import ProcessEvaluator
from evolution.evaluation.serial import SerialEvaluator
from evolution.settings import PRESETS, EvolutionSettings
from sim.parser import load_body
from sim.settings import PhysicsSettings
from support import REPO, evolab, kill_9_mid_run_then_resume, stats_without_time

SMALL = REPO / "bodies" / "small.body"
WALKER = REPO / "bodies" / "walker.genome.json"
PUSHED = FitnessRule(kind="walking", pushes=2, push_min=0.2, push_max=1.0, push_after=0.5, push_before=0.5)


def pushed_config(seed: int = 4, generations: int = 3, rule: FitnessRule = PUSHED) -> RunConfig:
    """The small body's cpg under CMA-ES (λ = 6), 2.5 s episodes, two training pushes each."""
    body = load_body(SMALL)
    return RunConfig(body.name, body.source, "cpg", "walk-robust", seed,
                     EvolutionSettings(model="cmaes", families=6, members=1, rounds=1, generations=generations),
                     PhysicsSettings(episode_steps=250), fitness=rule)


def stored_run(tmp_path, cfg: RunConfig, backend: str = "serial"):
    store = Store(tmp_path)
    run_id = store.create_run(cfg)
    run_headless(store, run_id, cfg, backend=backend, workers=2)
    return store, run_id


def test_the_pushes_are_the_same_for_a_whole_generation_and_differ_between_generations(tmp_path):
    cfg = pushed_config()
    store, run_id = stored_run(tmp_path, cfg)
    per_generation = []
    for g in range(3):
        heads = store.head_individuals(run_id, g, frames=False)
        pushes = {h.evaluation.pushes for h in heads}
        assert len(pushes) == 1 and len(heads) == 6  # one schedule for every individual
        (p,) = pushes
        state = store.checkpoint(run_id, g - 1)[1] if g else None
        assert p == generation_pushes(cfg, state if g else _initial_state(cfg))  # from the run's generator
        assert len(p) == 2 and p == tuple(sorted(p))
        (t0, dv0, a0), (t1, dv1, a1) = p
        assert 0.5 <= t0 <= 1.25 <= t1 <= 2.0  # one in each half of [push_after, 2.5 s - push_before]
        assert all(0.2 <= dv <= 1.0 and -180.0 <= a <= 180.0 for _, dv, a in p)
        per_generation.append(p)
    assert len(set(per_generation)) == 3
    store.close()


def test_sideways_pushes_scale_along_an_ellipse_to_push_side_max():
    rule = replace(PUSHED, pushes=40, push_min=1.0, push_side_max=0.5, push_angles="axes")
    drawn = training_pushes(rule, {"state": {"state": 12345, "inc": 7}}, 10.0)
    sizes = {a: {round(dv, 12) for _, dv, b in drawn if b == a} for a in (0.0, 90.0, 180.0, -90.0)}
    assert sizes[0.0] == sizes[180.0] == {1.0} and sizes[90.0] == sizes[-90.0] == {0.5}
    tilted = training_pushes(replace(rule, push_angles="any"), {"state": {"state": 5, "inc": 9}}, 10.0)
    for _, dv, a in tilted:  # on the ellipse with half-axes 1 (forward, back) and 0.5 (sideways)
        r = math.radians(a)
        assert (dv * math.cos(r)) ** 2 + (dv * math.sin(r) / 0.5) ** 2 == pytest.approx(1.0)
    assert training_pushes(PUSHED, {"state": {"state": 5, "inc": 9}}, 10.0) == training_pushes(
        replace(PUSHED, push_side_max=PUSHED.push_max), {"state": {"state": 5, "inc": 9}}, 10.0)


def _initial_state(cfg: RunConfig) -> dict:
    from evolution.genome import GenomeSpace
    from evolution.strategies.factory import make_strategy

    ev = EpisodeEvaluator(cfg.eval_context())
    return make_strategy(cfg.evolution, GenomeSpace.of(ev.controller, cfg.evolution)).init(cfg.seed)


def test_the_pushes_reach_the_episodes_and_the_process_pool_carries_them():
    cfg = pushed_config()
    ctx = cfg.eval_context()
    ev = EpisodeEvaluator(ctx)
    rng = np.random.default_rng(1)
    genomes = [rng.standard_normal(ev.genome_length) * 0.3 for _ in range(4)]
    pushes = ((0.6, 0.9, 180.0), (1.4, 0.7, 90.0))
    calm = SerialEvaluator(ctx, ev).evaluate(genomes, None, record=False)
    serial = SerialEvaluator(ctx, ev).evaluate(genomes, None, record=False, pushes=pushes)
    with ProcessEvaluator(ctx, workers=2) as pool:
        pooled = pool.evaluate(genomes, None, record=False, pushes=pushes)
    assert [(e.fitness, e.steps, e.pushes) for e in pooled] == [(e.fitness, e.steps, e.pushes) for e in serial]
    assert all(e.pushes == pushes for e in serial) and all(e.pushes == () for e in calm)
    assert [e.fitness for e in serial] != [e.fitness for e in calm]


def test_a_run_with_pushes_is_deterministic_and_its_elites_replay_exactly(tmp_path):
    cfg = pushed_config(seed=7, generations=2)
    a, ra = stored_run(tmp_path / "a", cfg)
    b, rb = stored_run(tmp_path / "b", cfg, backend="process")
    assert stats_without_time(a.generations(ra)) == stats_without_time(b.generations(rb))
    assert all(r.identical for _, r, _ in verify_run(a, ra))  # re-simulated with the stored pushes
    gf = export_genome(a, ra, 1)
    assert gf.pushes and gf.pushes == a.head_individuals(ra, 1, frames=False)[0].evaluation.pushes
    path = tmp_path / "elite.json"
    path.write_text(gf.to_json())
    assert read_genome_file(str(path)).pushes == gf.pushes
    rep = json.loads(evolab("simulate", SMALL, "--genome", path, "--json").stdout)
    assert rep["fitness"] == gf.fitness and rep["pushes"] == [list(p) for p in gf.pushes]  # exactly
    given = json.loads(evolab("simulate", SMALL, "--genome", path, "--push", "1:0.1:left", "--json").stdout)
    assert given["pushes"] == [[1.0, 0.1, 90.0]]  # given pushes replace the training ones
    other = stored_run(tmp_path / "c", replace(cfg, seed=8))
    assert export_genome(*other, 0).pushes != export_genome(a, ra, 0).pushes
    a.close(), b.close(), other[0].close()


def test_a_walk_robust_run_killed_mid_run_resumes_to_the_uninterrupted_statistics(tmp_path):
    args = ["--body", SMALL, "--preset", "walk-robust", "--generations", 5, "--seed", 3, "--backend", "process",
            "--workers", 2, "--json"]
    reference, resumed = kill_9_mid_run_then_resume(tmp_path, args, 5, seen=2)
    assert resumed["status"] == "finished" and len(resumed["generations"]) == 5
    assert stats_without_time(resumed["generations"]) == stats_without_time(reference["generations"])
    store = Store(tmp_path / "killed")
    rec = store.list_runs()[0]
    assert rec.preset == "walk-robust"
    pushes = [store.head_individuals(rec.id, g, frames=False)[0].evaluation.pushes for g in range(5)]
    rules = store.get_run(rec.id).config.fitness.pushes
    assert all(len(p) == rules >= 1 for p in pushes) and len(set(pushes)) == 5
    store.close()


def test_the_heading_term_costs_its_weight_per_metre_sideways_and_radian_turned():
    gf = read_genome_file(str(WALKER))  # the bundled walker drifts to its right and turns right
    ctx = replace(gf.config.eval_context(), physics=replace(gf.config.physics, episode_steps=300))
    plain = EpisodeEvaluator(ctx).evaluate(gf.genome)
    w = 3.0
    steered = EpisodeEvaluator(replace(ctx, fitness=replace(ctx.fitness, heading_weight=w))).evaluate(gf.genome)
    s = plain.style
    assert abs(s.lateral_m) > 0.05 and abs(s.heading_deg) > 1.0  # it does drift and turn in 3 s
    off = abs(s.lateral_m) + abs(math.radians(s.heading_deg))
    assert plain.fitness - steered.fitness == pytest.approx(w * off, rel=1e-9, abs=1e-9)
    assert steered.style == s and steered.steps == plain.steps  # the physics is untouched
    # pushed to its left: the drift it keeps costs the same way
    pushes = ((1.0, 0.4, 90.0),)
    p0 = EpisodeEvaluator(ctx).evaluate(gf.genome, pushes=pushes)
    p1 = EpisodeEvaluator(replace(ctx, fitness=replace(ctx.fitness, heading_weight=w))).evaluate(
        gf.genome, pushes=pushes)
    off = abs(p0.style.lateral_m) + abs(math.radians(p0.style.heading_deg))
    assert p0.fitness - p1.fitness == pytest.approx(w * off, rel=1e-9, abs=1e-9)


def test_without_the_options_the_walking_fitness_and_the_presets_are_unchanged():
    gf = read_genome_file(str(WALKER))
    assert gf.pushes == () and gf.fitness_rule == FitnessRule(kind="walking")
    ev = EpisodeEvaluator(gf.config.eval_context()).evaluate(gf.genome, gf.prev_best)
    assert ev.fitness == gf.fitness and ev.pushes == ()  # the recorded fitness, bit for bit
    assert "pushes" not in ev.metrics()  # stored evaluations keep their old form
    assert training_pushes(FitnessRule(kind="walking"), {"state": {"state": 1, "inc": 3}}, 10.0) == ()
    walk = RunConfig.from_preset("humanoid", "", "walk")
    assert walk.fitness == FitnessRule(kind="walking")
    old = walk.to_dict()["fitness"]
    for k in ("heading_weight", "pushes", "push_min", "push_max", "push_after", "push_before", "push_angles"):
        del old[k]  # a run stored before the options existed
    assert RunConfig.from_dict({**walk.to_dict(), "fitness": old}).fitness == walk.fitness
    with pytest.raises(ValueError, match="walking fitness"):
        FitnessRule(kind="thesis", pushes=1)
    with pytest.raises(ValueError, match="push_angles"):
        FitnessRule(kind="walking", pushes=1, push_angles="sideways")


def test_the_walk_robust_preset_is_the_walk_preset_with_pushes_and_the_heading_term(tmp_path):
    robust, walk = PRESETS["walk-robust"], PRESETS["walk"]
    assert (robust.evolution, robust.physics, robust.variant, robust.fitness) == (
        walk.evolution, walk.physics, walk.variant, walk.fitness)
    out = json.loads(evolab("run", "--body", "humanoid", "--preset", "walk-robust", "--generations", 0,
                            "--data", tmp_path, "--json").stdout)
    store = Store(tmp_path)
    cfg = store.get_run(out["run_id"]).config
    assert cfg.preset == "walk-robust" and cfg.variant == "cpg" and cfg.evolution.model == "cmaes"
    assert cfg.fitness.pushes >= 1 and cfg.fitness.push_max == 1.0 and cfg.fitness.heading_weight > 0
    assert cfg.fitness == FitnessRule(kind="walking", **robust.fitness_overrides())
    store.close()
    listed = json.loads(evolab("runs", "--data", tmp_path, "--json").stdout)
    assert listed[0]["preset"] == "walk-robust"
