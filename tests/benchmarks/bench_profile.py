"""Where an evaluation's time goes: one walk-preset episode profiled, by part.

    python tests/benchmarks/bench_profile.py [--genome walker] [--episodes 3] [--run DATA_DIR]

Profiles ``--episodes`` evaluations of a genome file under its run's settings (the bundled
walker: 10 s, 1,000 control steps of 5 DART steps) with cProfile and prints each part's share
of the time: DART's ``World.step`` (physics), the controller (``evolution/controllers``), the
measurements (``sim/measure.py``: upright time, gait, style), the fitness monitor
(``evolution/evaluation/fitness.py``), the episode's own reading and writing of DART state
(``sim/episode.py``, ``sim/rollout.py``) and the rest. With ``--run DATA_DIR`` it also
compares, over a stored run's generations, the wall time of each generation with the ideal
of its evaluations' own times spread over the workers (the process hand-offs, the runner
and the store, and the wait for the slowest worker).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sqlite3
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from app.runs.bodies import resolve_genome  # noqa: E402
from app.runs.genome_file import genome_on, read_genome_file  # noqa: E402
from evolution.evaluation.episode import EpisodeEvaluator, EvalContext  # noqa: E402
from sim.parser import parse_body  # noqa: E402

PARTS = (  # (name, a fragment of the function's file or built-in name), first match wins
    ("DART physics step", "dartpy.simulation.step"),
    ("DART state reads/writes", "dartpy."),
    ("controller", "evolution/controllers/"),
    ("measurements (sim/measure.py)", "sim/measure.py"),
    ("fitness monitor", "evolution/evaluation/fitness.py"),
    ("episode and rollout", "sim/episode.py"),
    ("episode and rollout", "sim/rollout.py"),
)


def part_of(key) -> str:
    path, _line, name = key
    where = name if path == "~" else path
    for part, frag in PARTS:
        if frag in where:
            return part
    return "the rest (numpy, Python)"


def profile(genome_name: str, episodes: int) -> tuple[dict[str, float], float, int]:
    gf = read_genome_file(str(resolve_genome(genome_name)))
    cfg = gf.config
    body = parse_body(cfg.body_text, cfg.body_name)
    ev = EpisodeEvaluator(EvalContext(cfg.body_text, cfg.body_name, cfg.variant, cfg.physics, cfg.controller,
                                      cfg.fitness))
    genome, _ = genome_on(gf, body)
    ev.evaluate(genome)  # warm up
    pr = cProfile.Profile()
    pr.enable()
    steps = sum(ev.evaluate(genome).steps for _ in range(episodes))
    pr.disable()
    st = pstats.Stats(pr)
    shares: dict[str, float] = {}
    for key, (_cc, _nc, tt, _ct, _callers) in st.stats.items():
        p = part_of(key)
        shares[p] = shares.get(p, 0.0) + tt
    return shares, st.total_tt, steps * cfg.physics.substeps


def hand_offs(data: Path, workers: int) -> tuple[float, float]:
    db = sqlite3.connect(f"file:{data / 'evolab.sqlite'}?mode=ro", uri=True)
    rows = db.execute("select json_extract(g.stats, '$.seconds'), sum(h.wall_seconds) from generations g join heads h"
                      " on h.run_id = g.run_id and h.generation = g.generation group by g.run_id, g.generation").fetchall()
    return sum(r[0] for r in rows), sum(r[1] for r in rows) / workers


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--genome", default="walker")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--run", type=Path, default=None, help="a data directory of a run to judge the hand-offs on")
    ap.add_argument("--workers", type=int, default=2, help="the workers that run used")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    shares, total, physics_steps = profile(a.genome, a.episodes)
    out = {"seconds": total, "physics_steps": physics_steps, "physics_steps_per_s": physics_steps / total,
           "shares": {k: v / total for k, v in sorted(shares.items(), key=lambda kv: -kv[1])}}
    if a.run is not None:
        wall, ideal = hand_offs(a.run, a.workers)
        out["run"] = {"generation_seconds": wall, "ideal_seconds": ideal, "overhead": wall / ideal - 1.0}
    if a.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{a.episodes} episodes of {a.genome}: {total:.2f} s profiled, {physics_steps} DART steps"
          f" ({physics_steps / total:.0f} per second of the whole evaluation)")
    for k, v in out["shares"].items():
        print(f"  {k:32s} {100 * v:5.1f} %")
    if a.run is not None:
        r = out["run"]
        print(f"run {a.run}: generations took {r['generation_seconds']:.1f} s, their evaluations"
              f" {r['ideal_seconds']:.1f} s over {a.workers} workers: {100 * r['overhead']:+.1f} %")


if __name__ == "__main__":
    main()
