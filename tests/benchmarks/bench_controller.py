"""Controller cost per control step, per variant, next to the physics of that control step.

For each variant on the body (default: the humanoid), random genomes drive full 5 s
episodes, and every control step is timed part by part, in the episode (cold caches after
the physics, as in evolution, not a warm micro-benchmark): the observation read (the
episode API reading DART state), the encoding, the fused forward pass + 27-node decode
(:mod:`evolution.controllers.policy`), and the physics (``Episode.step``: SERVO commands and
``substeps`` DART steps). The figure of merit is (encoding + forward + decode) / physics;
the fraction with the read included is printed too.

The force-animation variants (``cpg``, ``hybrid``: :mod:`evolution.controllers.cpg`) have no separate
encoding; their whole ``act`` (reading the state the reflexes need, the targets, the servo
law, and the hybrid's network) is timed as the controller, its reads included.

    python tests/benchmarks/bench_controller.py [--body bodies/humanoid.body] [--genomes 4] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from evolution.controllers.neural import NeuralController
from evolution.controllers.factory import make_controller
from evolution.settings import THESIS_VARIANTS, VARIANTS
from sim.episode import Episode
from sim.parser import load_body

REPO = Path(__file__).resolve().parents[2]


def control_steps(ep: Episode, c, genomes: int):
    """Yields before every control step of full episodes of ``genomes`` random genomes
    (seeds 0, 1, …); the loop's body steps the episode."""
    for seed in range(genomes):
        c.set_genome(c.random_genome(np.random.default_rng(seed)))
        ep.reset()
        c.reset(ep)
        while ep.steps < ep.settings.episode_steps and not ep.blown_up:
            yield


def bench_variant(body, variant_id: str, genomes: int) -> dict:
    """Time every part of every control step of full episodes (cold caches, as in evolution)."""
    ep = Episode(body)
    c = NeuralController(body, variant_id)
    v, pol = c.variant, c.policy
    t_read, t_enc, t_pol, t_phys = [], [], [], []
    pc = time.perf_counter
    for _ in control_steps(ep, c, genomes):
        t0 = pc()
        v.read(ep, c._prev)  # exactly what NeuralController.act does, timed part by part
        t1 = pc()
        v.encode(c._x)
        t2 = pc()
        vel = pol()
        c._prev[:] = vel
        t3 = pc()
        ep.step(vel)
        t4 = pc()
        t_read.append(t1 - t0)
        t_enc.append(t2 - t1)
        t_pol.append(t3 - t2)
        t_phys.append(t4 - t3)
    med = lambda xs: statistics.median(xs) * 1e6  # noqa: E731
    read, enc, policy, physics = med(t_read), med(t_enc), med(t_pol), med(t_phys)
    controller = enc + policy
    return {
        "variant": variant_id,
        "input_size": c.input_size,
        "genome_length": c.genome_length,
        "observation_read_us": read,
        "encode_us": enc,
        "forward_and_decode_us": policy,
        "controller_us": controller,
        "physics_us": physics,
        "controller_fraction": controller / physics,
        "with_read_fraction": (controller + read) / physics,
        "control_steps": len(t_phys),
    }


def bench_animation(body, variant_id: str, genomes: int) -> dict:
    """cpg / hybrid: the whole act() per control step (state reads included), and the physics."""
    ep = Episode(body)
    c = make_controller(body, variant_id)
    t_act, t_phys = [], []
    pc = time.perf_counter
    for _ in control_steps(ep, c, genomes):
        t0 = pc()
        vel = c.act(ep)
        t1 = pc()
        ep.step(vel)
        t_act.append(t1 - t0)
        t_phys.append(pc() - t1)
    med = lambda xs: statistics.median(xs) * 1e6  # noqa: E731
    act, physics = med(t_act), med(t_phys)
    return {
        "variant": variant_id,
        "input_size": getattr(getattr(c, "net", None), "input_size", 0),
        "genome_length": c.genome_length,
        "observation_read_us": None,
        "encode_us": None,
        "forward_and_decode_us": None,
        "controller_us": act,
        "physics_us": physics,
        "controller_fraction": act / physics,
        "with_read_fraction": act / physics,
        "control_steps": len(t_phys),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", default=str(REPO / "bodies" / "humanoid.body"))
    ap.add_argument("--genomes", type=int, default=4, help="random genomes (full episodes) per variant")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    body = load_body(args.body)
    rows = [bench_variant(body, v, args.genomes) if v in THESIS_VARIANTS else bench_animation(body, v, args.genomes)
            for v in VARIANTS]
    if args.json:
        print(json.dumps({"body": body.name, "variants": rows}, indent=1))
        return
    print(f"controller cost per control step on {body.name}: medians in µs over "
          f"{rows[0]['control_steps']} control steps of full episodes per variant; physics = Episode.step")
    print("| variant | inputs | read | encode | forward+decode | controller | physics | controller/physics"
          " | with read |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["encode_us"] is None:  # cpg / hybrid: act() timed whole
            print(f"| `{r['variant']}` | {r['input_size'] or '—'} | (in act) | — | — | {r['controller_us']:.1f} |"
                  f" {r['physics_us']:.0f} | {r['controller_fraction']:.1%} | {r['with_read_fraction']:.1%} |")
            continue
        print(f"| `{r['variant']}` | {r['input_size']} | {r['observation_read_us']:.1f} | {r['encode_us']:.1f} |"
              f" {r['forward_and_decode_us']:.1f} | {r['controller_us']:.1f} | {r['physics_us']:.0f} |"
              f" {r['controller_fraction']:.1%} | {r['with_read_fraction']:.1%} |")
    print("controller = encode + forward pass + 27-node decode; read = the episode API's reading of the"
          " observation (DART state) the variant needs")


if __name__ == "__main__":
    main()
