"""Integration: short real runs through the CLI, the store and every evaluator backend."""

import json
import os
import signal
import threading
from dataclasses import asdict

import numpy as np

from app.runs.config import RunConfig
from app.runs import headless
from app.runs.store import Store
from evolution.evaluation.episode import EpisodeEvaluator
from evolution.evaluation.pool import ProcessEvaluator
from evolution.evaluation.serial import SerialEvaluator
from sim.parser import load_body
from support import evolab, kill_9_mid_run_then_resume, REPO, stats_without_time

SMALL = REPO / "bodies" / "small.body"



def small_config(seed=3, generations=4, variant="sin"):
    body = load_body(SMALL)
    return RunConfig.from_preset(body.name, body.source, "smoke", variant, seed, generations)


def run_headless(tmp_path, backend, workers=2, seed=3, generations=4, variant="sin"):
    store = Store(tmp_path / backend)
    cfg = small_config(seed, generations, variant)
    run_id = store.create_run(cfg)
    headless.run_headless(store, run_id, cfg, backend=backend, workers=workers)
    gens = [asdict(g) for g in store.generations(run_id)]
    store.close()
    return gens


def test_smoke_run_completes_and_best_never_decreases(tmp_path):
    r = evolab("run", "--body", SMALL, "--preset", "smoke", "--generations", 5, "--seed", 1,
               "--data", tmp_path, "--backend", "serial", "--json")
    out = json.loads(r.stdout)
    gens = out["generations"]
    assert out["status"] == "finished" and len(gens) == 5
    best = [g["best"] for g in gens]
    assert all(b2 >= b1 for b1, b2 in zip(best, best[1:]))
    for g in gens:
        assert 0.0 <= g["dropped"] <= 1.0 and 0.0 <= g["rejected"] <= 1.0
        assert g["dropped"] + g["rejected"] + g["failed"] <= 1.0 + 1e-12
        assert g["evaluations"] > 0 and g["null_fitness"] > 0
        assert g["best"] >= g["median"] >= 0 and g["best"] >= g["mean"]
    listed = json.loads(evolab("runs", "--data", tmp_path, "--json").stdout)
    assert listed[0]["id"] == out["run_id"] and listed[0]["status"] == "finished"
    assert listed[0]["generations_done"] == 5


def test_same_seed_same_statistics_for_serial_process_and_ray(tmp_path):
    serial = run_headless(tmp_path, "serial")
    process = run_headless(tmp_path, "process", workers=2)
    ray = run_headless(tmp_path, "ray", workers=2)
    assert stats_without_time(serial) == stats_without_time(process) == stats_without_time(ray)
    other_seed = run_headless(tmp_path / "other", "serial", seed=4)
    assert stats_without_time(other_seed) != stats_without_time(serial)


def test_a_dead_worker_is_replaced_and_its_individuals_evaluated_again():
    cfg = small_config()
    ctx = cfg.eval_context()
    rng = np.random.default_rng(0)
    length = EpisodeEvaluator(ctx).genome_length
    genomes = [rng.standard_normal(length) for _ in range(16)]
    expected = SerialEvaluator(ctx).evaluate(genomes, None, record=False)
    with ProcessEvaluator(ctx, workers=2) as pool:
        victim = pool.pids[0]
        killed = threading.Event()

        def progress(done, total):
            if done == 2 and not killed.is_set():
                os.kill(victim, signal.SIGKILL)
                killed.set()

        got = pool.evaluate(genomes, None, record=False, progress=progress)
        assert killed.is_set() and pool.replaced >= 1 and victim not in pool.pids
        assert [(e.fitness, e.outcome, e.steps) for e in got] == [(e.fitness, e.outcome, e.steps) for e in expected]
        # and the pool keeps working
        again = pool.evaluate(genomes[:4], None, record=False)
        assert [e.fitness for e in again] == [e.fitness for e in expected[:4]]


def test_kill_9_mid_run_then_resume_gives_the_uninterrupted_statistics(tmp_path):
    args = ["--body", SMALL, "--preset", "smoke", "--generations", 7, "--seed", 9, "--backend", "process",
            "--workers", 2, "--json"]
    reference, resumed = kill_9_mid_run_then_resume(tmp_path, args, 7, seen=3)
    assert resumed["status"] == "finished" and len(resumed["generations"]) == 7
    assert stats_without_time(resumed["generations"]) == stats_without_time(reference["generations"])


def test_exported_elite_replays_to_its_recorded_fitness_exactly(tmp_path):
    out = json.loads(evolab("run", "--body", SMALL, "--preset", "smoke", "--generations", 3, "--seed", 2,
                            "--data", tmp_path, "--backend", "serial", "--json").stdout)
    genome = tmp_path / "elite.json"
    for g in (0, 2):
        evolab("export", out["run_id"], "--generation", g, "--data", tmp_path, "--out", genome)
        gf = json.loads(genome.read_text())
        assert gf["fitness"] == out["generations"][g]["best"]
        rep = json.loads(evolab("simulate", SMALL, "--genome", genome, "--json").stdout)
        assert rep["fitness"] == gf["fitness"]  # exactly, not approximately
        assert rep["outcome"] == gf["outcome"] and rep["recorded_fitness"] == gf["fitness"]
    bad = evolab("export", 99, "--data", tmp_path, "--out", genome, check=False)
    assert bad.returncode == 1 and "no run 99" in bad.stderr and "Traceback" not in bad.stderr


def test_resume_of_a_finished_run_can_extend_it(tmp_path):
    out = json.loads(evolab("run", "--body", SMALL, "--preset", "smoke", "--generations", 2, "--seed", 5,
                            "--data", tmp_path, "--backend", "serial", "--json").stdout)
    more = json.loads(evolab("resume", out["run_id"], "--generations", 2, "--data", tmp_path,
                             "--backend", "serial", "--json").stdout)
    assert len(more["generations"]) == 4
    straight = json.loads(evolab("run", "--body", SMALL, "--preset", "smoke", "--generations", 4, "--seed", 5,
                                 "--data", tmp_path / "b", "--backend", "serial", "--json").stdout)
    assert stats_without_time(more["generations"]) == stats_without_time(straight["generations"])


def test_cli_errors_are_one_readable_line(tmp_path):
    bad = tmp_path / "bad.body"
    bad.write_text("basesegment 0\nsegment\nsegmentID x\n")
    r = evolab("run", "--body", bad, "--data", tmp_path, check=False)
    assert r.returncode == 1 and r.stderr.strip().startswith(f"{bad}:3:11:") and "Traceback" not in r.stderr
    r = evolab("resume", 12, "--data", tmp_path, check=False)
    assert r.returncode == 1 and "no run 12" in r.stderr
    r = evolab("simulate", SMALL, "--genome", bad, check=False)
    assert r.returncode == 1 and "not a genome file" in r.stderr


def test_batch_retries_a_lost_task_then_records_it_failed():
    from evolution.evaluation.protocol import MAX_ATTEMPTS, Batch
    from evolution.evaluation.fitness import Outcome

    seen = []
    b = Batch(2, prev_best=1.5, progress=lambda d, n: seen.append((d, n)))
    for _ in range(MAX_ATTEMPTS):
        t = b.take()
        assert t == 0
        b.lost(t)
    assert b.results[0].outcome == Outcome.FAILED and b.results[0].fitness == 0.0
    assert b.results[0].prev_best == 1.5 and seen == [(1, 2)]
    t = b.take()
    b.give_back(t)  # never reached a worker: not an attempt
    assert b.attempts[1] == 0 and list(b.queue) == [1] and not b.finished


def test_simulate_cut_short_by_seconds_reports_an_incomplete_outcome():
    short = json.loads(evolab("simulate", SMALL, "--controller", "hold", "--seconds", 1, "--json").stdout)
    assert short["steps"] == 100 and short["outcome"] == "incomplete"
    full = json.loads(evolab("simulate", SMALL, "--controller", "hold", "--json").stdout)
    assert full["outcome"] == "completed" and full["fitness"] > short["fitness"]
    fell = json.loads(evolab("simulate", SMALL, "--controller", "none", "--seconds", 1, "--json").stdout)
    assert fell["outcome"] == "dropped"  # decided before the cut
