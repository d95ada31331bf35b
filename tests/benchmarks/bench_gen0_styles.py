"""Generation 0 of the walk preset: how many heads stand, and how varied their postures are.

    python tests/benchmarks/bench_gen0_styles.py [--seeds 0 1 2] [--n 16] [--seconds 3]

Samples each seed's first population exactly as the walk preset does (CMA-ES from the all-zero
genome with the cpg layout's per-group spread, :meth:`evolution.controllers.cpg.CpgLayout.gene_scale`),
simulates every head for ``--seconds`` and prints the fraction upright the whole time and the
spread of the arm posture (the right upper arm's angle below the horizontal at the end) and of
the knees, measured from DART's state.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from app.runs.bodies import load_body  # noqa: E402
from evolution.controllers.factory import make_controller  # noqa: E402
from evolution.genome import GenomeSpace  # noqa: E402
from evolution.settings import PRESETS  # noqa: E402
from evolution.strategies.factory import make_strategy  # noqa: E402
from evolution.strategies.marks import Marks  # noqa: E402
from sim.episode import Episode  # noqa: E402
from sim.measure import DROP_HEIGHT  # noqa: E402
from sim.settings import PhysicsSettings  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    preset = PRESETS["walk"]
    body = load_body("humanoid")
    physics = PhysicsSettings()
    ctl = make_controller(body, preset.variant, physics)
    space = GenomeSpace.of(ctl, preset.evolution)
    ep = Episode(body, physics)
    steps = round(args.seconds / physics.control_dt)
    for seed in args.seeds:
        strategy = make_strategy(preset.evolution, space)
        gen, _ = strategy.generation(strategy.init(seed), None, Marks(), "fitness")
        genomes = [i.genome for i in gen.ask()]
        upright, arm_deg, knee_deg = 0, [], []
        for g in genomes:
            ctl.set_genome(g)
            ep.reset()
            ctl.reset(ep)
            fell = False
            kmax = 0.0
            for _ in range(steps):
                ep.step(ctl.act(ep))
                q = ep.joint_angles()
                kmax = max(kmax, float(q[24]), float(q[25]))
                if ep.height < DROP_HEIGHT:
                    fell = True
                    break
            upright += not fell
            knee_deg.append(math.degrees(kmax))
            arm_deg.append(math.degrees(float(ep.joint_angles()[19])))
        print(f"seed {seed}: {upright}/{len(genomes)} upright {args.seconds:g} s; right shoulder up/down angle"
              f" {np.min(arm_deg):+.0f}..{np.max(arm_deg):+.0f} deg (sd {np.std(arm_deg):.0f});"
              f" peak knee {np.min(knee_deg):.0f}..{np.max(knee_deg):.0f} deg")


if __name__ == "__main__":
    main()
