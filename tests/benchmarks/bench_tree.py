"""Costs of the run-tree pieces: remapping a population onto an edited body,
re-simulating an elite for a drift check, exporting a shareable replay.

    python tests/benchmarks/bench_tree.py [--families 100] [--json]

* remap: plan + apply for ``--families`` humanoid genomes, per variant, humanoid → humanoid
  without its right hand (the plan once, then one gather per genome);
* verify: one full 5 s humanoid episode re-simulated and compared (the ``hold``-standing
  all-zero genome, so the episode runs all 500 steps), i.e. what ``evolab verify`` costs per
  generation;
* export: a replay of 12 different humanoid episodes (up to 251 frames, a generation's loop)
  → .viser bytes and the directory with viser's client.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from app.runs.verify import Verifier, eval_context, trajectory_hash  # noqa: E402
from app.viewer.replay_export import ReplayTrack, export_replay  # noqa: E402
from evolution.controllers.neural import NeuralController  # noqa: E402
from evolution.remap.network import REMAPPABLE_VARIANTS, plan_remap  # noqa: E402
from sim.parser import parse_body  # noqa: E402
from sim.world import segment_geometry  # noqa: E402


def handless(text: str) -> str:
    a = text.index("# right hand\n")
    b = text.index("\n# ", a + 1) + 1
    text = text[:a] + text[b:]
    return re.sub(r"segmentChildren\n  child\n    childID      14\n(    .*\n)+", "", text)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--families", type=int, default=100)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    text = (REPO / "bodies" / "humanoid.body").read_text()
    old, new = parse_body(text, "humanoid.body"), parse_body(handless(text), "handless.body")
    out: dict = {"remap": {}}
    rng = np.random.default_rng(0)
    for v in REMAPPABLE_VARIANTS:  # cpg/hybrid are refused
        genomes = [NeuralController(old, v).random_genome(rng) for _ in range(args.families)]
        t0 = time.perf_counter()
        plan = plan_remap(old, new, v)
        t1 = time.perf_counter()
        for g in genomes:
            plan.apply(g)
        t2 = time.perf_counter()
        out["remap"][v] = {"genome": plan.old_shape.genome_length, "carried": plan.carried, "dropped": plan.dropped,
                           "plan_ms": (t1 - t0) * 1e3, "apply_ms_per_genome": (t2 - t1) * 1e3 / len(genomes)}

    ctx = eval_context(text, "quant-joint", body_name="humanoid")
    verifier = Verifier(ctx)
    g = np.zeros(verifier.evaluator.genome_length)
    ev = verifier.replay(g, None)
    t0 = time.perf_counter()
    r = verifier.check(g, None, recorded_hash=trajectory_hash(ev.positions), recorded_positions=ev.positions,
                       recorded_fitness=ev.fitness)
    out["verify"] = {"steps": r.steps_now, "identical": r.identical, "seconds": time.perf_counter() - t0}

    geometry = segment_geometry(old)
    tracks = []
    for k in range(12):  # 12 different real episodes (small random genomes: they sway, some fall)
        gk = 0.2 * rng.standard_normal(verifier.evaluator.genome_length)
        fk = verifier.evaluator.attach_frames(verifier.replay(gk, None)).frames
        tracks.append(ReplayTrack(fk, (0.0, 0.6 * (k - 5.5), 0.0)))
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        e = export_replay(d, geometry, tracks, ev.frame_dt, standalone=False)
        out["export"] = {"tracks": 12, "frames": e.frames, "recording_bytes": e.recording_bytes,
                         "seconds": time.perf_counter() - t0}
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    for v, m in out["remap"].items():
        print(f"remap {v:<13} genome {m['genome']:>6}  carried {m['carried']:>6}  plan {m['plan_ms']:6.1f} ms"
              f"  apply {m['apply_ms_per_genome']:.3f} ms/genome")
    vr = out["verify"]
    print(f"verify: {vr['steps']} steps re-simulated and compared in {vr['seconds']:.3f} s (identical {vr['identical']})")
    ex = out["export"]
    print(f"export: {ex['tracks']} humanoid tracks, {ex['frames']} frames -> {ex['recording_bytes'] / 1e6:.2f} MB"
          f" recording in {ex['seconds']:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
