"""What the style measures cost in the hot loop (a script, not a test).

    python tests/benchmarks/bench_style.py [--seconds S] [--repeats N]

Replays the bundled walker on the humanoid (its own controller, settings and episode)
and, after every control step, feeds the same state to two trackers (:mod:`sim.measure`):
one without the style, one with it, timing each ``observe`` call (alternately first, so
neither always meets the colder caches) and, once, each ``result``. Prints µs per control
step of both (``result`` spread over the steps), their difference (the style's overhead),
and the control step (controller + physics) for scale.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from app.runs.bodies import load_body, resolve_genome  # noqa: E402
from app.runs.genome_file import read_genome_file  # noqa: E402
from evolution.controllers.factory import make_controller  # noqa: E402
from sim.episode import Episode  # noqa: E402
from sim.measure import Tracker  # noqa: E402


def one(seconds: float) -> tuple[float, float, float]:
    gf = read_genome_file(str(resolve_genome("walker")))
    body = load_body("humanoid")
    ep = Episode(body, gf.physics)
    ctl = make_controller(body, gf.variant, gf.physics, gf.controller)
    ctl.set_genome(gf.genome)
    plain, styled = Tracker(ep, style=False), Tracker(ep)
    ep.reset()
    ctl.reset(ep)
    plain.reset()
    styled.reset()
    n = round(seconds / gf.physics.control_dt)
    t_plain = t_style = t_step = 0.0
    clock = time.perf_counter
    for k in range(n):
        t0 = clock()
        ep.step(ctl.act(ep))
        ep.feet_down()  # the step's contacts, read once per step whoever asks first: not a tracker's cost
        t1 = clock()
        first, second = (plain, styled) if k % 2 else (styled, plain)  # neither always runs on a cold cache
        first.observe()
        t2 = clock()
        second.observe()
        t3 = clock()
        t_step += t1 - t0
        t_plain += (t2 - t1) if k % 2 else (t3 - t2)
        t_style += (t3 - t2) if k % 2 else (t2 - t1)
    assert styled.upright, "the walker fell: the timing would cover a fallen body"
    t0 = clock()
    plain.result()
    t1 = clock()
    styled.result()  # the style's arithmetic, on every step at once
    t2 = clock()
    t_plain += t1 - t0
    t_style += t2 - t1
    return t_plain / n * 1e6, t_style / n * 1e6, t_step / n * 1e6


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args()
    runs = [one(a.seconds) for _ in range(a.repeats)]
    plain, styled, step = (statistics.median(r[i] for r in runs) for i in range(3))
    print(f"Tracker without style {plain:6.2f} µs/step, with style {styled:6.2f} µs/step:"
          f" style overhead {styled - plain:5.2f} µs/step ({(styled - plain) / step:.2%} of the"
          f" {step:.0f} µs control step; medians of {a.repeats} × {a.seconds:g} s of the walker)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
