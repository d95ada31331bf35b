"""Stored checkpoint size per generation on the humanoid (every generation's
strategy state is kept, zlib-compressed, migration 6).

    python tests/benchmarks/bench_checkpoint.py

For each strategy the humanoid is evolved with, the state after two generations (the
second told the first's ranking) is encoded as the store encodes it (JSON, zlib level 9).
The first generation's fitnesses are drawn at random: a state's size depends on the genome
length and the strategy, not on the fitness values, and this takes a second instead of a
generation's simulations. A real run's figures: ``fork_tree.py`` prints them per generation.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from app.runs.config import RunConfig  # noqa: E402
from app.runs.migrations import compress_state  # noqa: E402
from evolution.strategies.marks import Marks  # noqa: E402
from evolution.evaluation.episode import EpisodeEvaluator  # noqa: E402
from evolution.evaluation.fitness import Outcome  # noqa: E402
from evolution.genome import GenomeSpace  # noqa: E402
from evolution.individual import Evaluation, Individual  # noqa: E402
from evolution.strategies.factory import make_strategy  # noqa: E402

CASES = (("interactive", "quant-joint", None), ("interactive", "sin", "cmaes"), ("interactive", "hybrid", "cmaes"),
         ("walk", "cpg", None))


def main() -> int:
    text = (REPO / "bodies" / "humanoid.body").read_text()
    print(f"{'preset':12} {'variant':12} {'model':7} {'genome':>7} {'JSON bytes':>11} {'stored bytes':>13}")
    for preset, variant, model in CASES:
        cfg = RunConfig.from_preset("humanoid", text, preset, variant, 0, model=model)
        ev = EpisodeEvaluator(cfg.eval_context())
        strategy = make_strategy(cfg.evolution, GenomeSpace.of(ev.controller, cfg.evolution))
        gen, state = strategy.generation(strategy.init(0), None, Marks(), "fitness")
        rng = np.random.default_rng(0)
        heads = [Individual(i.genome, Evaluation(float(rng.random()), Outcome.COMPLETED, 1, 0.0)) for i in gen.heads]
        _, state = strategy.generation(state, heads, Marks(), "fitness")
        raw = json.dumps({**state, "prev_best": 1.0, "mode": "fitness"})
        print(f"{preset:12} {variant:12} {cfg.evolution.model:7} {ev.genome_length:>7} {len(raw):>11}"
              f" {len(compress_state(raw)):>13}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
