"""A walker's robustness: push survival at random gait phases, sideways drift, endurance.

    python tests/benchmarks/bench_robust.py [GENOME_FILE ...] [--trials 20] [--seed 0] [--json]

``GENOME_FILE`` is a path or ``walker`` (the bundled walker; default). For each genome, on the
body it was evolved on, through the episode ``evolab simulate FILE --genome GENOME --push
T:DV:DIR`` runs (:func:`sim.rollout.run`; the genome's own training pushes, if any, are not
applied — only the trial's push):

* its own episode replayed (no push): the fitness, which must equal the recorded one, upright
  seconds, forward metres, ``style.lateral_m`` and ``style.heading_deg``, and the drift per 5 m
  forward (|lateral_m| · 5 / forward_m);
* per push kind — back 1.0 m/s, forward 0.8 m/s, sideways 0.5 m/s (left and right in turn) —
  ``--trials`` episodes of the genome's length, each pushed once at a time drawn uniformly in
  [2 s, 6 s] (a random gait phase, seeded by ``--seed``: the same times for every genome),
  *survived* when the head never drops below 75 % in the whole episode;
* on other ground (no push, the genome's length): a 5° uphill, a 5° downhill and random
  3 cm steps of ``--step-seeds`` layouts (``steps:0.03:K``), each *walked* when upright the
  whole episode and ≥ 2 m forward;
* a 60 s endurance replay (no push): upright seconds and forward metres.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from app.runs.bodies import resolve_genome  # noqa: E402
from bench_walking import WALK_MIN_FORWARD_M  # noqa: E402
from app.runs.genome_file import read_genome_file  # noqa: E402
from evolution.controllers.factory import make_controller  # noqa: E402
from evolution.evaluation.episode import EpisodeEvaluator  # noqa: E402
from sim.episode import PUSH_DIRECTIONS, Episode  # noqa: E402
from sim.parser import parse_body  # noqa: E402
from sim.rollout import run  # noqa: E402

KINDS = (("back", 1.0, ("back",)), ("forward", 0.8, ("forward",)), ("sideways", 0.5, ("left", "right")))
PUSH_WINDOW = (2.0, 6.0)  # s
ENDURANCE_S = 60.0
SLOPES = ("slope:5", "slope:-5")


def _walk(body, physics, ctl, terrain: str) -> dict:
    m = run(Episode(body, replace(physics, terrain=terrain)), ctl).measurements
    ok = m.upright_s >= physics.episode_steps * physics.control_dt - 1e-9 and m.forward_m >= WALK_MIN_FORWARD_M
    return {"terrain": terrain, "upright_s": m.upright_s, "forward_m": m.forward_m, "walked": bool(ok)}


def measure(genome_file: str, trials: int, seed: int, step_seeds: int = 5) -> dict:
    gf = read_genome_file(str(resolve_genome(genome_file)))
    cfg = gf.config
    body = parse_body(cfg.body_text, cfg.body_name)
    replayed = EpisodeEvaluator(cfg.eval_context()).evaluate(gf.genome, gf.prev_best, record=False, pushes=gf.pushes)
    ep = Episode(body, cfg.physics)
    ctl = make_controller(body, cfg.variant, cfg.physics, cfg.controller, gf.genome)
    calm = run(ep, ctl).measurements
    times = np.random.default_rng(seed).uniform(*PUSH_WINDOW, trials)
    pushes = {}
    for name, dv, directions in KINDS:
        survived = []
        for k, t in enumerate(times):
            direction = directions[k % len(directions)]
            r = run(ep, ctl, pushes=[(float(t), dv, PUSH_DIRECTIONS[direction])])
            survived.append(r.fell_at is None and not r.blown_up)
        pushes[name] = {"dv": dv, "directions": list(directions), "survived": int(sum(survived)), "trials": trials,
                        "fell_at_times": [round(float(t), 3) for t, ok in zip(times, survived) if not ok]}
    ground = [_walk(body, cfg.physics, ctl, t) for t in SLOPES]
    ground += [_walk(body, cfg.physics, ctl, f"steps:0.03:{k}") for k in range(step_seeds)]
    long = Episode(body, replace(cfg.physics, episode_steps=round(ENDURANCE_S / cfg.physics.control_dt)))
    endurance = run(long, ctl).measurements
    s = calm.style
    return {
        "genome": genome_file, "run_id": gf.run_id, "generation": gf.generation, "preset": cfg.preset,
        "fitness_recorded": gf.fitness, "fitness_replayed": replayed.fitness,
        "upright_s": calm.upright_s, "forward_m": calm.forward_m,
        "lateral_m": s.lateral_m, "heading_deg": s.heading_deg,
        "drift_per_5m": abs(s.lateral_m) * 5.0 / calm.forward_m if calm.forward_m > 0 else None,
        "pushes": pushes,
        "terrain": ground,
        "endurance": {"seconds": ENDURANCE_S, "upright_s": endurance.upright_s, "forward_m": endurance.forward_m},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("genomes", nargs="*", default=["walker"])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--step-seeds", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    out = [measure(g, a.trials, a.seed, a.step_seeds) for g in a.genomes]
    if a.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{'genome':<32} {'fitness (rec/replay)':>22} {'up s':>5} {'fwd m':>6} {'lat m':>6} {'head °':>7}"
          f" {'drift/5m':>8} {'back 1.0':>8} {'fwd 0.8':>8} {'side 0.5':>8} {'up 5°':>9} {'down 5°':>9}"
          f" {'steps 3cm':>9} {'60 s up':>8} {'60 s m':>7}")
    for r in out:
        p = r["pushes"]
        drift = "—" if r["drift_per_5m"] is None else f"{r['drift_per_5m']:.2f}"
        print(f"{r['genome'][-32:]:<32} {r['fitness_recorded']:>10.4f}/{r['fitness_replayed']:<11.4f}"
              f" {r['upright_s']:>5.2f} {r['forward_m']:>6.2f} {r['lateral_m']:>6.2f} {r['heading_deg']:>7.1f}"
              f" {drift:>8} "
              + " ".join(f"{p[k]['survived']:>3}/{p[k]['trials']:<4}" for k in ("back", "forward", "sideways"))
              + "".join(f" {g['upright_s']:>4.1f}/{g['forward_m']:<4.2f}" for g in r["terrain"][:2])
              + f" {sum(g['walked'] for g in r['terrain'][2:]):>5}/{len(r['terrain'][2:]):<3}"
              + f" {r['endurance']['upright_s']:>8.1f} {r['endurance']['forward_m']:>7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
