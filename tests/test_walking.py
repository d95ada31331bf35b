"""The walking fitness, metrics in the store and the CLI, presets and the bundled walker."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from app.runs.config import RunConfig
from app.runs.headless import run_headless
from app.runs.store import Store
from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from evolution.evaluation.fitness import FitnessMonitor, FitnessRule, Outcome, WalkingMonitor, make_monitor
from evolution.settings import PRESETS, EvolutionSettings, default_fitness
from sim.controllers import HoldController, NoneController
from sim.episode import Episode
from sim.parser import load_body
from sim.rollout import run
from sim.settings import PhysicsSettings
from support import evolab, old_store_with_one_head, REPO

HUMANOID = REPO / "bodies" / "humanoid.body"
SMALL = REPO / "bodies" / "small.body"
WALKER = REPO / "bodies" / "walker.genome.json"
EVOLAB = [sys.executable, "-m", "app.cli"]
sys.path.insert(0, str(REPO / "tests" / "benchmarks"))


# ---- the walking fitness ----------------------------------------------------------------
def test_the_walking_fitness_is_upright_seconds_plus_forward_metres_minus_control():
    b = load_body(HUMANOID)
    ep = Episode(b, PhysicsSettings(episode_steps=300))
    rule = FitnessRule(kind="walking")
    mon = make_monitor(300, None, rule)
    assert isinstance(mon, WalkingMonitor)
    r = run(ep, HoldController(), monitor=mon)
    fitness, outcome = mon.finish(r.steps, r.blown_up)
    m = r.measurements
    assert outcome == Outcome.COMPLETED and m.upright_s == pytest.approx(3.0)
    expected = rule.upright_weight * m.upright_s + rule.forward_weight * m.forward_m
    assert expected - 1e-3 < fitness <= expected + 1e-9  # minus a small control cost: hold barely moves
    # pushed backwards, every foot staying down: the forward term is negative
    mon = make_monitor(300, None, rule)
    r = run(ep, HoldController(), monitor=mon, pushes=[(0.5, 0.15)])
    fitness, _ = mon.finish(r.steps, r.blown_up)
    m = r.measurements
    assert m.forward_m < -0.005 and m.gait.airborne_fraction == 0.0
    assert fitness == pytest.approx(rule.upright_weight * m.upright_s + rule.forward_weight * m.forward_m, abs=1e-3)
    # a step with no foot on the ground earns nothing: flung backwards, the feet leave the ground
    mon = make_monitor(300, None, rule)
    r = run(ep, HoldController(), monitor=mon, pushes=[(0.5, 0.6)])
    fitness, _ = mon.finish(r.steps, r.blown_up)
    m = r.measurements
    assert m.gait.airborne_fraction > 0.0
    assert fitness > rule.upright_weight * m.upright_s + rule.forward_weight * m.forward_m + 0.01
    # the null-AI falls: the drop rule is kept, nothing counts after it
    mon = make_monitor(300, None, rule)
    r = run(ep, NoneController(), monitor=mon)
    fitness, outcome = mon.finish(r.steps, r.blown_up)
    assert outcome == Outcome.DROPPED and mon.steps == round(r.measurements.upright_s / 0.01) + 1
    assert 0.0 < fitness <= rule.upright_weight * r.measurements.upright_s + abs(rule.forward_weight
                                                                                 * r.measurements.forward_m)


def test_the_thesis_fitness_stays_the_default_of_the_thesis_variants():
    assert default_fitness("sin") == "thesis" and default_fitness("qual-joint") == "thesis"
    assert default_fitness("cpg") == "walking" == default_fitness("hybrid")
    b = load_body(SMALL)
    assert RunConfig.from_preset(b.name, b.source, "interactive", "sin").fitness.kind == "thesis"
    assert RunConfig.from_preset(b.name, b.source, "interactive", "cpg").fitness.kind == "walking"
    assert RunConfig.from_preset(b.name, b.source, "interactive", "sin", fitness="walking").fitness.kind == "walking"
    assert type(make_monitor(10, None, FitnessRule())) is FitnessMonitor
    with pytest.raises(ValueError):
        FitnessRule(kind="running")


def test_the_walk_preset_is_the_humanoid_cpg_under_cmaes_with_10_s_episodes():
    p = PRESETS["walk"]
    b = load_body(HUMANOID)
    cfg = RunConfig.from_preset(b.name, b.source, "walk")
    assert cfg.variant == p.variant == "cpg" and cfg.evolution.model == "cmaes" and cfg.fitness.kind == "walking"
    assert cfg.physics.episode_seconds == 10.0 and p.body == "humanoid"
    assert RunConfig.from_preset(b.name, b.source, "walk", "hybrid").variant == "hybrid"


def test_init_sigma_starts_the_thesis_variants_near_zero_output(tmp_path):
    b = load_body(SMALL)
    cfg = RunConfig.from_preset(b.name, b.source, "smoke", "sin", 0, 1, init_sigma=0.1)
    assert cfg.evolution.init_sigma == 0.1
    store = Store(tmp_path)
    run_id = store.create_run(cfg)
    run_headless(store, run_id, cfg)
    g = np.concatenate([h.genome for h in store.heads(run_id, 0)])
    assert 0.05 < g.std() < 0.15  # N(0, 0.1) opinions (the thesis preset's are N(0, 1))
    store.close()
    with pytest.raises(ValueError):
        EvolutionSettings(init_sigma=0.0)


# ---- metrics in the store, the stats, the CLI -----------------------------------------------
def test_every_head_stores_its_metrics_and_generations_carry_best_and_elite(tmp_path):
    out = json.loads(evolab("run", "--body", SMALL, "--preset", "smoke", "--variant", "cpg", "--generations", 2,
                            "--seed", 3, "--data", tmp_path, "--backend", "serial", "--json").stdout)
    g = out["generations"][-1]
    for key in ("best_upright_s", "best_forward_m", "elite_upright_s", "elite_forward_m", "elite_gait"):
        assert key in g
    assert set(g["elite_gait"]) == {"touchdowns", "cadence_hz", "mean_stride_m", "airborne_fraction"}
    store = Store(tmp_path)
    heads = store.heads(out["run_id"], 1)
    ms = [h.metrics for h in heads]
    assert g["best_upright_s"] == max(m["upright_s"] for m in ms)
    assert g["best_forward_m"] == max(m["forward_m"] for m in ms)
    assert g["elite_forward_m"] == ms[g["elite_index"]]["forward_m"]
    ind = store.head_individuals(out["run_id"], 1)[g["elite_index"]]
    assert ind.evaluation.upright_s == g["elite_upright_s"] and ind.evaluation.gait.to_dict() == g["elite_gait"]
    store.close()


def test_an_older_store_gains_the_metrics_column(tmp_path):
    old_store_with_one_head(tmp_path)
    store = Store(tmp_path)
    h = store.heads(1, 0)[0]
    assert h.fitness == 1.5 and h.metrics is None  # old rows: no metrics, nothing lost
    ind = store.head_individuals(1, 0)[0]
    assert ind.evaluation.upright_s == 0.0 and ind.evaluation.gait is None
    store.close()


def test_simulate_reports_metrics_runs_longer_and_pushes():
    d = json.loads(evolab("simulate", HUMANOID, "--controller", "hold", "--seconds", 6, "--push", "1:0.2",
                          "--json").stdout)
    assert d["steps"] == 600 and d["upright_s"] == pytest.approx(6.0) and d["forward_m"] < -0.005
    assert d["pushes"] == [[1.0, 0.2, 180.0]] and set(d["gait"]["touchdowns"]) == {"8", "11"}
    drift = {}
    for where in ("left", "right"):  # 0.3 s after the shove (a standing body then rocks back and over)
        side = json.loads(evolab("simulate", HUMANOID, "--controller", "hold", "--seconds", 1.3, "--push",
                                 f"1:0.4:{where}", "--json").stdout)
        assert side["pushes"] == [[1.0, 0.4, 90.0 if where == "left" else -90.0]]
        drift[where] = side["style"]["lateral_m"]
        assert side["lateral_m"] == drift[where] and side["heading_deg"] == side["style"]["heading_deg"]
    assert drift["left"] > 0.02 and drift["right"] < -0.02, drift  # carried sideways, each its own way
    fell = json.loads(evolab("simulate", HUMANOID, "--controller", "hold", "--push", "1:1.5", "--json").stdout)
    assert fell["upright_s"] < 5.0 and fell["outcome"] == "dropped"
    bad = evolab("simulate", HUMANOID, "--controller", "hold", "--push", "soon", check=False)
    assert bad.returncode == 2 and "T:DV" in bad.stderr
    bad = evolab("simulate", HUMANOID, "--controller", "hold", "--push", "1:0.2:up", check=False)
    assert bad.returncode == 2 and "back, forward, left, right or an angle in degrees, found 'up'" in bad.stderr
    text = evolab("simulate", SMALL, "--controller", "random", "--variant", "cpg").stdout
    assert "upright (s)" in text and "touchdowns per foot" in text


# ---- the bundled walker -------------------------------------------------------------------
def test_the_bundled_walker_replays_walks_and_keeps_walking_for_20_s():
    from bench_walking import ENDURANCE_S, walks

    gf = json.loads(WALKER.read_text())
    assert gf["variant"] in ("cpg", "hybrid") and gf["body_name"] == "humanoid"
    rep = json.loads(evolab("simulate", HUMANOID, "--genome", WALKER, "--json").stdout)
    assert rep["fitness"] == gf["fitness"] and rep["outcome"] == "completed" == gf["outcome"]  # exactly
    episode_s = gf["physics"]["episode_steps"] * gf["physics"]["control_dt"]
    assert episode_s == 10.0 and rep["upright_s"] == pytest.approx(episode_s)
    assert walks(rep["upright_s"], rep["forward_m"], rep["gait"], episode_s)  # ≥ 2 m, alternating steps
    long = json.loads(evolab("simulate", HUMANOID, "--genome", WALKER, "--seconds", ENDURANCE_S, "--json").stdout)
    assert long["upright_s"] == pytest.approx(ENDURANCE_S) and long["forward_m"] > rep["forward_m"]
    assert long["fitness"] == gf["fitness"]  # the fitness is the genome's own 10 s episode's


def test_the_evaluator_records_the_same_metrics_as_a_replay():
    b = load_body(SMALL)
    ctx = EvalContext(b.source, b.name, "cpg", PhysicsSettings(episode_steps=150), fitness=FitnessRule(kind="walking"))
    ev = EpisodeEvaluator(ctx)
    g = ev.controller.random_genome(np.random.default_rng(0))
    e = ev.evaluate(g)
    again = ev.evaluate(g)
    assert (e.fitness, e.upright_s, e.forward_m, e.gait) == (again.fitness, again.upright_s, again.forward_m, again.gait)
    assert e.to_dict()["gait"] == e.gait.to_dict() and e.to_dict()["upright_s"] == e.upright_s
