"""Where the time of *show elite* / *show the bundled walker* goes (a script, not a test).

    python tests/benchmarks/bench_showcase.py [--repeats 3] [--json]

The showcase simulates a genome's whole episode and the null-AI's fall again in a child
process with a time limit (:func:`app.runs.probe.genome_replay`), then builds the tableau
with its filmstrips (:func:`app.viewer.tableaux.showcase`). For the bundled walker on the
humanoid it times, best and median over ``--repeats``:

* ``child``: a spawned child that only answers (the process start, imports and pipe);
* ``replay``: :func:`genome_replay` whole (child, the walker's 10 s episode, the fall);
* ``episode`` and ``fall``: the same two episodes in this process (the physics alone);
* ``tableau``: building the showcase tableau from the replay;
* ``whole``: what the Showcase tab's button runs before the scene is sent
  (:func:`app.viewer.showcase.walker_showcase` on a :class:`app.lab.Lab`);
* ``bare``: bare DART physics steps/s of the humanoid (``world.step(False)``), to scale
  the figures to another machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from app.lab import Lab, LabOptions, Trajectory
from app.runs.bodies import BUNDLED_WALKER
from app.runs.genome_file import read_genome_file
from app.runs.probe import _in_child, genome_replay
from app.runs.store import Store
from app.viewer import tableaux
from app.viewer.showcase import walker_showcase
from evolution.controllers.factory import make_controller
from sim.controllers import NoneController
from sim.episode import Episode
from sim.parser import parse_body
from sim.rollout import run

FRAME_DT = 0.02


def _answer(conn) -> None:  # pragma: no cover - in the child
    conn.send(("ok", None, None))
    conn.close()


def bare_rate(ep: Episode, steps: int = 2000) -> float:
    world, skel = ep.bw.world, ep.bw.skeleton
    ep.reset()
    skel.setCommands(np.zeros(skel.getNumDofs()))
    t0 = time.perf_counter()
    for _ in range(steps):
        world.step(False)
    return steps / (time.perf_counter() - t0)


def timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    gf = read_genome_file(str(BUNDLED_WALKER))
    cfg = gf.config
    body = parse_body(cfg.body_text, cfg.body_name)
    every = max(1, int(round(FRAME_DT / cfg.physics.control_dt)))
    ep = Episode(body, cfg.physics)
    ctl = make_controller(body, cfg.variant, cfg.physics, cfg.controller, gf.genome)
    rows: dict[str, list[float]] = {k: [] for k in ("child", "replay", "episode", "fall", "tableau", "whole", "bare")}
    tmp = tempfile.TemporaryDirectory()
    store = Store(Path(tmp.name))
    lab = Lab(store, LabOptions(body_name=body.name, body_text=cfg.body_text, preset="walk", variant=cfg.variant))
    for _ in range(args.repeats):
        rows["child"].append(timed(lambda: _in_child(_answer, (), 60, "a child that only answers"))[0])
        t, (frames, fall, summary) = timed(lambda: genome_replay(cfg, gf.genome, FRAME_DT, None, 120))
        rows["replay"].append(t)
        rows["episode"].append(timed(lambda: run(ep, ctl, record_every=every))[0])
        rows["fall"].append(timed(lambda: run(ep, NoneController(), record_every=every))[0])
        rows["tableau"].append(timed(lambda: tableaux.showcase(None, None, Trajectory(0, FRAME_DT, frames), None,
                                                               body, cfg.physics, fall, title="walker"))[0])
        rows["whole"].append(timed(lambda: walker_showcase(lab))[0])
        rows["bare"].append(bare_rate(ep))
    store.close()
    tmp.cleanup()
    out = {k: {"best": min(v), "median": statistics.median(v)} for k, v in rows.items()}
    out["episode_seconds"] = summary["seconds"]
    out["physics_steps"] = int(round(summary["seconds"] / cfg.physics.control_dt)) * cfg.physics.substeps
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"the bundled walker's showcase ({summary['seconds']:.0f} s episode, {out['physics_steps']} physics steps"
          f" each for it and the fall), best / median of {args.repeats}:")
    for k, what in (("child", "spawned child that only answers"), ("replay", "genome_replay (child + both episodes)"),
                    ("episode", "the walker's episode in this process"), ("fall", "the null-AI's fall in this process"),
                    ("tableau", "building the showcase tableau"), ("whole", "the button's work (walker_showcase)")):
        print(f"  {what:<42} {out[k]['best']:6.2f} s  {out[k]['median']:6.2f} s")
    print(f"  bare DART (humanoid)                       {out['bare']['median']:,.0f} physics steps/s")


if __name__ == "__main__":
    main()
