"""Evaluation throughput of the process pool against bare DART stepping, and seconds per generation.

1. A generation-like batch on the body (default: the humanoid, variant sin): ``--heads``
   random N(0, 1) genomes with ``--members`` − 1 mutated members each (σ = 0.1), evaluated
   as in a run (thesis fitness, pose recording, first generation: no early-out).
2. The same episodes stepped by bare dartpy: every evaluation's command sequence is
   recorded once, then replayed on the same world with nothing but
   ``skeleton.setCommands`` and ``world.step()`` — exactly the same physical states, so the
   comparison is fair whatever the episodes do. Bare stepping is measured in one process
   and in ``--workers`` processes at once (the machine's real parallel capacity).
3. The pool (:class:`evolution.evaluation.pool.ProcessEvaluator`) with 1 and with ``--workers``
   workers: evaluations/s, physics steps/s, speed-up, and the fraction of bare DART
   stepping × workers it keeps.
4. Seconds per generation of the ``interactive`` and ``thesis`` presets: real generations
   of real runs (``--interactive-generations``, ``--thesis-generations``; 0 skips).

    python tests/benchmarks/bench_evolution.py [--workers 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from evolution.evaluation.pool import ProcessEvaluator
from sim.parser import load_body
from sim.rollout import run

REPO = Path(__file__).resolve().parents[2]


class _Recorder:
    """Wraps a controller and keeps every command it gives."""

    def __init__(self, ctl):
        self.ctl = ctl
        self.commands = []

    def reset(self, ep):
        self.ctl.reset(ep)

    def act(self, ep):
        v = self.ctl.act(ep)
        self.commands.append(v.copy())
        return v


def make_batch(length: int, heads: int, members: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(heads):
        h = rng.standard_normal(length)
        out.append(h)
        out.extend(h + rng.normal(0, 0.1, length) for _ in range(members - 1))
    return out


def record_commands(ctx: EvalContext, genomes) -> list[np.ndarray]:
    """The DART generalised commands of each evaluation, as the episode sends them."""
    from evolution.evaluation.fitness import FitnessMonitor

    ev = EpisodeEvaluator(ctx)
    ep = ev.episode
    seqs = []
    for g in genomes:
        ev.controller.set_genome(g)
        rec = _Recorder(ev.controller)
        run(ep, rec, ctx.physics.episode_steps, FitnessMonitor(ctx.physics.episode_steps))
        full = np.zeros((len(rec.commands), ep._n_gen))
        v = np.clip(np.array(rec.commands), -ep._max_speed, ep._max_speed) * ep._sign
        full[:, ep._idx] = v
        seqs.append(full)
    return seqs


def _bare_worker(ctx: EvalContext, seqs, repeats: int, out) -> None:
    out.put(bare_stepping(ctx, seqs, repeats))


def bare_stepping(ctx: EvalContext, seqs, repeats: int = 3) -> float:
    """Physics steps/s of bare world.step() replaying the recorded episodes (best of repeats)."""
    ev = EpisodeEvaluator(ctx)
    ep = ev.episode
    world, skel, sub = ep._world, ep._skel, ep._substeps
    best = 0.0
    for _ in range(repeats):
        steps = 0
        elapsed = 0.0
        for cmds in seqs:
            ep.reset()
            t0 = time.perf_counter()
            for c in cmds:
                skel.setCommands(c)
                for _ in range(sub):
                    world.step()
            elapsed += time.perf_counter() - t0
            steps += len(cmds) * sub
        best = max(best, steps / elapsed)
    return best


def bare_parallel(ctx, seqs, workers: int, repeats: int) -> float:
    """Total physics steps/s of ``workers`` bare loops running at once."""
    ctxm = mp.get_context("spawn")
    q = ctxm.Queue()
    procs = [ctxm.Process(target=_bare_worker, args=(ctx, seqs, repeats, q)) for _ in range(workers)]
    for p in procs:
        p.start()
    rates = [q.get() for _ in procs]
    for p in procs:
        p.join()
    return sum(rates)


def pool_throughput(ctx, genomes, workers: int, repeats: int) -> dict:
    with ProcessEvaluator(ctx, workers) as pool:
        pool.evaluate(genomes[: workers * 2], None)  # warm up: workers built their worlds
        best = None
        for _ in range(repeats):
            t0 = time.perf_counter()
            evs = pool.evaluate(genomes, None)
            wall = time.perf_counter() - t0
            if best is None or wall < best[0]:
                best = (wall, evs)
    wall, evs = best
    steps = sum(e.steps for e in evs) * ctx.physics.substeps
    return {"workers": workers, "wall_seconds": wall, "evaluations_per_s": len(evs) / wall,
            "physics_steps_per_s": steps / wall, "control_steps": sum(e.steps for e in evs)}


def headless_run(body, preset: str, variant: str, seed: int, generations: int, workers: int) -> list[dict]:
    """A real run, as ``evolab run`` does it, in a throw-away store: its per-generation statistics."""
    from dataclasses import asdict

    from app.runs.config import RunConfig
    from app.runs.headless import run_headless
    from app.runs.store import Store

    with tempfile.TemporaryDirectory() as d:
        store = Store(d)
        cfg = RunConfig.from_preset(body.name, body.source, preset, variant, seed, generations)
        rid = store.create_run(cfg)
        run_headless(store, rid, cfg, backend="process", workers=workers)
        gens = [asdict(g) for g in store.generations(rid)]
        store.close()
    return gens


def generation_seconds(body, preset: str, variant: str, generations: int, workers: int, seed: int) -> list[dict]:
    gens = headless_run(body, preset, variant, seed, generations, workers)
    return [{"generation": g["generation"], "seconds": g["seconds"], "evaluations": g["evaluations"],
             "best": g["best"]} for g in gens]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", default=str(REPO / "bodies" / "humanoid.body"))
    ap.add_argument("--variant", default="sin")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--heads", type=int, default=16)
    ap.add_argument("--members", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--interactive-generations", type=int, default=3)
    ap.add_argument("--thesis-generations", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    body = load_body(args.body)
    ctx = EvalContext(body.source, body.name, args.variant)
    length = EpisodeEvaluator(ctx).genome_length
    genomes = make_batch(length, args.heads, args.members, args.seed)
    seqs = record_commands(ctx, genomes)
    bare1 = bare_stepping(ctx, seqs, args.repeats)
    bare_k = bare_parallel(ctx, seqs, args.workers, args.repeats)
    p1 = pool_throughput(ctx, genomes, 1, args.repeats)
    pk = pool_throughput(ctx, genomes, args.workers, args.repeats)
    res = {
        "body": body.name,
        "variant": args.variant,
        "batch": len(genomes),
        "control_steps": p1["control_steps"],
        "bare_physics_steps_per_s_1": bare1,
        f"bare_physics_steps_per_s_{args.workers}_at_once": bare_k,
        "pool_1": p1,
        f"pool_{args.workers}": pk,
        "speedup": pk["evaluations_per_s"] / p1["evaluations_per_s"],
        "pool_1_vs_bare": p1["physics_steps_per_s"] / bare1,
        "pool_k_vs_bare_times_workers": pk["physics_steps_per_s"] / (args.workers * bare1),
        "pool_k_vs_bare_parallel": pk["physics_steps_per_s"] / bare_k,
    }
    if args.interactive_generations:
        res["interactive"] = generation_seconds(body, "interactive", args.variant, args.interactive_generations,
                                                args.workers, args.seed)
    if args.thesis_generations:
        res["thesis"] = generation_seconds(body, "thesis", args.variant, args.thesis_generations, args.workers,
                                           args.seed)
    if args.json:
        print(json.dumps(res, indent=1))
        return
    k = args.workers
    print(f"{body.name}, variant {args.variant}: a batch of {len(genomes)} evaluations"
          f" ({res['control_steps']} control steps, {res['control_steps'] * ctx.physics.substeps} physics steps)")
    print(f"  bare DART world.step(), same episodes, 1 process     {bare1:10.0f} physics steps/s")
    print(f"  bare DART world.step(), {k} processes at once          {bare_k:10.0f} physics steps/s")
    for p in (p1, pk):
        print(f"  pool, {p['workers']} worker(s): {p['evaluations_per_s']:7.1f} evaluations/s"
              f"  {p['physics_steps_per_s']:10.0f} physics steps/s")
    print(f"  speed-up {k} workers vs 1: {res['speedup']:.2f}x")
    print(f"  pool 1 worker  / bare 1 process:         {res['pool_1_vs_bare']:.1%}")
    print(f"  pool {k} workers / (bare 1 process x {k}):  {res['pool_k_vs_bare_times_workers']:.1%}")
    print(f"  pool {k} workers / bare {k} processes:      {res['pool_k_vs_bare_parallel']:.1%}")
    for name in ("interactive", "thesis"):
        if name in res:
            secs = [g["seconds"] for g in res[name]]
            print(f"  {name} preset, {k} workers: seconds per generation "
                  + ", ".join(f"{s:.1f}" for s in secs)
                  + f" (evaluations {', '.join(str(g['evaluations']) for g in res[name])};"
                  f" median {statistics.median(secs):.1f} s)")


if __name__ == "__main__":
    main()
