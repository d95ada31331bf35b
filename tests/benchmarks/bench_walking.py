"""From falling to walking: configurations evolved for the same wall-clock budget, one table.

    python tests/benchmarks/bench_walking.py [--minutes 10] [--seeds 0 1 2] [--configs walk cpg/family ...]
                                             [--workers 2] [--save-best bodies/walker.genome.json]
                                             [--rows rows.json] [--json] [--until-walk]

Every configuration × seed is a real run (the runner, the store, a process pool of
``--workers``) on the humanoid, stopped when its budget of ``--minutes`` of wall-clock
time is spent: the generation in flight is abandoned, so a row counts completed
generations only. A configuration is ``walk`` (the preset exactly) or
``VARIANT/MODEL[/FITNESS[/INIT_SIGMA]]`` on 10 s episodes: ``family`` is the
``interactive`` preset's family model (12 families × 5 members × 3 rounds), ``ga`` the
plain GA of its budget, ``cmaes`` the walk preset's CMA-ES (λ = 16); the fitness defaults
to the variant's (§7.1.4 for the thesis' variants, walking for cpg and hybrid).
``thesis-variants`` stands for the five thesis variants under the family model, ``animation``
for cpg and hybrid under the family model and CMA-ES.

Per row: evaluations and generations completed, minutes used, the best elite's fitness
and its multiple of the null-AI under the same fitness, its recorded ``upright_s``,
``forward_m`` and gait (fewest touchdowns of a foot, airborne fraction), whether it
stays upright when replayed for 20 s, and *evaluations to walk*: the evaluations done
when the first elite met the walking target (CPU-independent, unlike minutes): upright
the whole 10 s episode, ≥ 2.0 m forward, ≥ 10 touchdowns per foot, no foot on the
ground < 5 % of the time, and upright for a 20 s replay.

The machine's cores may be shared with other work: minutes are then pessimistic, the
evaluations-to-walk are not. So the run ends with a summary per configuration: over its
seeds, the median and the worst of the wall seconds and of the evaluations to the first
walking elite (a seed that did not walk within ``--minutes`` counts as beyond the limit),
how many of the N seeds walked, and the bare DART humanoid's physics rate measured in the
same run (before the first row and after each, as ``tests/support.py``'s slowdown measures
it: 1 000 physics steps, the best of three), with the median seconds scaled to a machine of
7 000 steps/s (median × rate / 7 000; the reference the test suite's deadlines assume).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from app.runs.export import export_genome  # noqa: E402
from app.runs.config import RunConfig  # noqa: E402
from app.runs.runner import Runner  # noqa: E402
from app.runs.store import Store  # noqa: E402
from evolution.controllers.factory import make_controller  # noqa: E402
from evolution.evaluation.factory import make_evaluator  # noqa: E402
from evolution.settings import ANIMATION_VARIANTS, PRESETS, THESIS_VARIANTS, preset  # noqa: E402
from sim.episode import Episode  # noqa: E402
from sim.parser import load_body, parse_body  # noqa: E402
from sim.rollout import run  # noqa: E402
from support import bare_dart_rate  # noqa: E402  (the suite's measure of bare DART)

WALK_MIN_FORWARD_M = 2.0
WALK_MIN_TOUCHDOWNS = 10
WALK_MAX_AIRBORNE = 0.05
ENDURANCE_S = 20.0
REFERENCE_STEPS_PER_S = 7000.0  # bare DART humanoid physics steps/s the suite's deadlines assume (tests/support.py)


def _median(values: list[float]) -> float:
    """The median; ``inf`` (beyond the limit) when a middle value is."""
    v = sorted(values)
    n = len(v)
    return v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2.0


def summary(rows: list[dict], minutes: float, rates: list[float]) -> list[str]:
    """Per configuration, over its seeds: median and worst wall seconds and evaluations to
    the first walking elite (inf = not within the limit), n of N walked; the physics rate
    measured in this run and the median seconds scaled to 7 000 steps/s."""
    rate = statistics.median(rates) if rates else None
    lines = [f"bare DART humanoid physics in this run: median {rate:,.0f} steps/s"
             f" ({', '.join(f'{r:,.0f}' for r in rates)}; reference {REFERENCE_STEPS_PER_S:,.0f})"
             if rate else "bare DART humanoid physics: not measured"]
    limit = f"> {minutes * 60:.0f} s (not within the limit)"
    for spec in dict.fromkeys(r["config"] for r in rows):
        mine = [r for r in rows if r["config"] == spec]
        walked = [r["walked"] for r in mine if r["walked"]]
        secs = [w["minutes"] * 60.0 if (w := r["walked"]) else math.inf for r in mine]
        evals = [float(w["evaluations"]) if (w := r["walked"]) else math.inf for r in mine]

        def s(x: float) -> str:
            return limit if math.isinf(x) else f"{x:.0f} s"

        def e(x: float) -> str:
            return "not reached" if math.isinf(x) else f"{x:.0f}"

        med = _median(secs)
        scaled = ("—" if math.isinf(med) or not rate else
                  f"{med * rate / REFERENCE_STEPS_PER_S:.0f} s (median × {rate:,.0f} / {REFERENCE_STEPS_PER_S:,.0f})")
        lines.append(f"`{spec}` time to the first walking elite over seeds {', '.join(str(r['seed']) for r in mine)}:"
                     f" {len(walked)} of {len(mine)} walked within {minutes:g} min; wall seconds median {s(med)},"
                     f" worst {s(max(secs))}; evaluations median {e(_median(evals))}, worst {e(max(evals))};"
                     f" median scaled to {REFERENCE_STEPS_PER_S:,.0f} steps/s: {scaled}")
    return lines


def walks(upright_s: float, forward_m: float, gait: dict | None, episode_s: float) -> bool:
    """The walking target on one episode's measurements: upright the whole episode, ≥ 2 m
    forward, ≥ 10 touchdowns per foot, no foot on the ground < 5 % of the time."""
    return (
        upright_s >= episode_s - 1e-9
        and forward_m >= WALK_MIN_FORWARD_M
        and gait is not None
        and min(gait["touchdowns"].values()) >= WALK_MIN_TOUCHDOWNS
        and gait["airborne_fraction"] < WALK_MAX_AIRBORNE
    )


def endurance(cfg: RunConfig, genome, seconds: float = ENDURANCE_S):
    """Replay a genome for ``seconds`` (longer than its episode): its measurements."""
    body = parse_body(cfg.body_text, cfg.body_name)
    ep = Episode(body, cfg.physics)
    ctl = make_controller(body, cfg.variant, cfg.physics, cfg.controller, genome)
    return run(ep, ctl, round(seconds / cfg.physics.control_dt)).measurements


def expand(configs: list[str]) -> list[str]:
    out = []
    for c in configs:
        if c == "thesis-variants":
            out += [f"{v}/family" for v in THESIS_VARIANTS]
        elif c == "animation":
            out += [f"{v}/{m}" for v in ANIMATION_VARIANTS for m in ("family", "cmaes")]
        else:
            out.append(c)
    return out


def config_for(spec: str, body, seed: int) -> RunConfig:
    if spec in PRESETS:
        return RunConfig.from_preset(body.name, body.source, spec, None, seed, 10**6)
    parts = spec.split("/")
    if not 2 <= len(parts) <= 4:
        raise SystemExit(f"configuration {spec!r}: expected a preset or VARIANT/MODEL[/FITNESS[/INIT_SIGMA]]")
    variant, model = parts[0], parts[1]
    fitness = parts[2] if len(parts) > 2 and parts[2] else None
    sigma = float(parts[3]) if len(parts) > 3 else None
    base = "walk" if model == "cmaes" else "interactive"
    cfg = RunConfig.from_preset(body.name, body.source, base, variant, seed, 10**6,
                                None if model == "cmaes" else model, fitness, sigma)
    walk = preset("walk")
    return replace(cfg, physics=replace(cfg.physics, **walk.physics_overrides()))


def bench(spec: str, seed: int, minutes: float, workers: int, data: Path, body, until_walk: bool = False) -> dict:
    cfg = config_for(spec, body, seed)
    store = Store(data)
    run_id = store.create_run(cfg)
    with make_evaluator("process", cfg.eval_context(), workers) as ev:
        runner = Runner(store, run_id, ev)
        runner.ensure_null_fitness()  # before the clock starts: not part of the search
        episode_s = cfg.physics.episode_seconds
        walked: dict = {}
        checked: set[str] = set()

        class Watch:
            """After every generation: does its elite meet the target? (20 s replay, off the clock)"""

            def on_generation(self, g, stats, heads):
                if walked:
                    return
                elite = heads[stats.elite_index]
                e = elite.evaluation
                if elite.key in checked or not walks(e.upright_s, e.forward_m, stats.elite_gait, episode_s):
                    return
                checked.add(elite.key)
                paused = time.perf_counter()
                m = endurance(cfg, elite.genome)
                clock.extend(time.perf_counter() - paused)
                if m.upright_s >= ENDURANCE_S - 1e-9:
                    done = sum(s.evaluations for s in store.generations(run_id))
                    walked.update(generation=g, evaluations=done, minutes=(clock.used()) / 60.0)
                    if until_walk:
                        runner.stop()

            def on_progress(self, *a):
                pass

            def on_status(self, *a):
                pass

        class Clock:
            def __init__(self):
                self.t0 = time.perf_counter()
                self.extra = 0.0

            def extend(self, s):
                self.extra += s

            def used(self):
                return time.perf_counter() - self.t0 - self.extra

        runner.listener = Watch()
        clock = Clock()
        stop = threading.Event()

        def timer():
            while not stop.wait(0.2):
                if clock.used() >= minutes * 60.0:
                    runner.stop()
                    return

        t = threading.Thread(target=timer, daemon=True)
        t.start()
        try:
            runner.run()
        finally:
            stop.set()
    used = clock.used()
    gens = store.generations(run_id)
    row = {"config": spec, "seed": seed, "variant": cfg.variant, "model": cfg.evolution.model,
           "fitness_kind": cfg.fitness.kind, "generations": len(gens),
           "evaluations": sum(g.evaluations for g in gens), "minutes": used / 60.0,
           "null_fitness": runner.null_fitness, "walked": walked or None, "run_id": run_id}
    if gens:
        best = max(gens, key=lambda g: g.best)
        heads = store.heads(run_id, best.generation)
        h = heads[best.elite_index]
        m = endurance(cfg, h.genome)
        row.update(elite_generation=best.generation, elite_fitness=best.best,
                   x_null=best.best / runner.null_fitness if runner.null_fitness else None,
                   upright_s=h.metrics["upright_s"], forward_m=h.metrics["forward_m"],
                   gait=h.metrics["gait"], endurance_upright_s=m.upright_s, endurance_forward_m=m.forward_m,
                   meets_target=walks(h.metrics["upright_s"], h.metrics["forward_m"], h.metrics["gait"],
                                      episode_s) and m.upright_s >= ENDURANCE_S - 1e-9)
    store.close()
    return row


def fmt(r: dict) -> str:
    if "elite_fitness" not in r:
        return f"| `{r['config']}` | {r['seed']} | 0 | 0 | {r['minutes']:.1f} | — | — | — | — | — | — | — | — |"
    g = r["gait"] or {}
    td = min(g["touchdowns"].values()) if g.get("touchdowns") else 0
    w = r["walked"]
    return (f"| `{r['config']}` | {r['seed']} | {r['evaluations']} | {r['generations']} | {r['minutes']:.1f} |"
            f" {r['elite_fitness']:.2f} | {r['x_null']:.1f}× | {r['upright_s']:.2f} | {r['forward_m']:.2f} |"
            f" {td} | {g.get('airborne_fraction', 0):.1%} | {r['endurance_upright_s']:.1f} s |"
            f" {w['evaluations'] if w else '—'} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--configs", nargs="+", default=["walk"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--save-best", default=None, help="write the best walker (by forward_m) as a genome file")
    ap.add_argument("--rows", default=None, help="also write the rows as JSON to this file")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--until-walk", action="store_true", help="stop a row at its first elite that meets the target")
    args = ap.parse_args()
    body = load_body(REPO / "bodies" / "humanoid.body")
    rows = []
    rates = [bare_dart_rate(body)]  # before the first row, then after each (the machine may be shared)
    with tempfile.TemporaryDirectory() as tmp:
        for spec in expand(args.configs):
            for seed in args.seeds:
                data = Path(tmp) / f"{spec.replace('/', '_')}-{seed}"
                r = bench(spec, seed, args.minutes, args.workers, data, body, args.until_walk)
                rows.append(r)
                rates.append(bare_dart_rate(body))
                print(fmt(r) if not args.json else json.dumps(r), file=sys.stderr, flush=True)
                if args.rows:
                    Path(args.rows).write_text(json.dumps(rows, indent=1))
                if args.save_best and r.get("meets_target"):
                    best = max((x for x in rows if x.get("meets_target")), key=lambda x: x["forward_m"])
                    if best is r:
                        store = Store(data)
                        gf = export_genome(store, r["run_id"], r["elite_generation"])
                        store.close()
                        Path(args.save_best).write_text(gf.to_json())
    lines = summary(rows, args.minutes, rates)
    if args.json:
        print(json.dumps(rows, indent=1))
        print("\n".join(lines), file=sys.stderr)
        return
    print(f"walking benchmark: humanoid, {args.minutes:g} min of evolution per row, {args.workers} workers,"
          f" 10 s episodes; the best elite of the completed generations")
    print("| configuration | seed | evaluations | generations | minutes | elite fitness | × null-AI | upright_s |"
          " forward_m | touchdowns (min foot) | airborne | 20 s replay upright | evaluations to walk |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(fmt(r))
    print()
    print("\n".join(lines))


if __name__ == "__main__":
    main()
