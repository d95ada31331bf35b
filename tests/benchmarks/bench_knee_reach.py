"""How far can the cpg walker bend its knees and still walk? Taste as fitness, no person.

    python tests/benchmarks/bench_knee_reach.py [--bonus 4] [--generations 30] [--seed 1] [--workers 2]

An upper bound for steering towards bent knees (README "Steering"): instead of a person's
picks mixed into the ranks, the knee taste is put straight into the fitness. CMA-ES (the
``cma`` package, λ = 16, σ = 0.3 gene units scaled per gene by the cpg's initial spreads,
as the walk preset) starts at the bundled walker and maximises

    walking fitness + BONUS × min(knee_flexion_deg, 40)   if upright the whole 10 s and ≥ 1.5 m forward
    walking fitness                                        otherwise

so a knee bend pays only while the body still walks. Every episode is the walker's own run
settings (10 s, the walking fitness of ``evolution/evaluation/fitness.py``); per generation it
prints the best head's (score, fitness, upright s, forward m, knee °), the number of heads that
walk and the largest knee flexion among them.
"""

from __future__ import annotations

import argparse
import sys
from multiprocessing import get_context
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from app.runs.bodies import resolve_genome  # noqa: E402
from app.runs.genome_file import genome_on, read_genome_file  # noqa: E402
from evolution.controllers.cpg import CpgController  # noqa: E402
from evolution.evaluation.episode import EpisodeEvaluator, EvalContext  # noqa: E402
from sim.parser import parse_body  # noqa: E402

KNEE_CAP = 40.0  # degrees: no reward beyond
WALK_S, WALK_M = 10.0, 1.5
_worker: dict = {}


def _init(bonus: float) -> None:
    cfg = read_genome_file(str(resolve_genome("walker"))).config
    _worker["ev"] = EpisodeEvaluator(EvalContext(cfg.body_text, cfg.body_name, cfg.variant, cfg.physics,
                                                 cfg.controller, cfg.fitness, 0))
    _worker["bonus"] = bonus


def score(genome) -> tuple[float, float, float, float, float]:
    e = _worker["ev"].evaluate(np.asarray(genome, dtype=np.float64), record=False)
    knee = (e.style.knee_flexion_deg if e.style is not None else None) or 0.0
    walks = e.upright_s >= WALK_S - 1e-9 and e.forward_m >= WALK_M
    return (e.fitness + (_worker["bonus"] * min(knee, KNEE_CAP) if walks else 0.0), e.fitness, e.upright_s,
            e.forward_m, knee)


def main() -> None:
    import cma

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bonus", type=float, default=4.0, help="score per degree of knee flexion while walking")
    ap.add_argument("--generations", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    gf = read_genome_file(str(resolve_genome("walker")))
    body = parse_body(gf.config.body_text, gf.config.body_name)
    x0, _ = genome_on(gf, body)
    es = cma.CMAEvolutionStrategy(x0, 0.3, {"popsize": 16, "CMA_stds": CpgController(body).gene_scale,
                                            "seed": a.seed, "verbose": -9})
    with get_context("spawn").Pool(a.workers, initializer=_init, initargs=(a.bonus,)) as pool:
        for gen in range(a.generations):
            xs = es.ask()
            rows = pool.map(score, xs)
            es.tell(xs, [-r[0] for r in rows])
            walking = [r for r in rows if r[2] >= WALK_S - 1e-9 and r[3] >= WALK_M]
            best = max(rows, key=lambda r: r[0])
            top = max((r[4] for r in walking), default=None)
            print(f"generation {gen:2d}: best score {best[0]:6.2f} (fitness {best[1]:5.2f}, {best[2]:4.1f} s,"
                  f" {best[3]:4.2f} m, knee {best[4]:4.1f}°); {len(walking):2d} of 16 walk,"
                  f" their largest knee flexion {'—' if top is None else f'{top:.1f}°'}", flush=True)


if __name__ == "__main__":
    main()
