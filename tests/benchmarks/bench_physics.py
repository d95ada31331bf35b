"""Physics throughput of the episode API against a bare dartpy loop (a script, not a test).

    python tests/benchmarks/bench_physics.py [--repeats N] [--body NAME ...|all] [--json]

For each body, in one process and on one world object, alternately (A B A B ...):

A  the episode API: ``Episode.reset()``, then full 5 s episodes of ``Episode.step`` with the
   hold controller's velocity command (``HoldController.act``, which reads the joint
   angles every step: the cheapest useful controller);
B  the bare physics: the same world reset the same way, the SERVO commands set to zeros
   once, then ``world.step(False)`` substeps × control-steps times (the overload
   ``Episode.step`` calls; plain ``world.step()`` additionally zeroes the commands after
   every step, which ``Episode`` must not have).

It reports control steps/s of A, physics steps/s of A and B (best and median over the
repeats), their ratio (A physics steps/s ÷ B physics steps/s, from the medians; the
target is >= 0.9), and the cost of reading the full observation once (segment positions and
velocities, joint angles and velocities, into caller buffers) and of one pose snapshot,
in µs per call, measured along a hold episode.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from sim.controllers import HoldController  # noqa: E402
from sim.episode import Episode  # noqa: E402
from sim.parser import load_body  # noqa: E402

ALL_BODIES = ("humanoid", "small", "quadruped")


def episode_api(ep: Episode, ctl: HoldController) -> float:
    """Seconds for one full episode through the episode API (reset included)."""
    n = ep.settings.episode_steps
    t0 = time.perf_counter()
    ep.reset()
    ctl.reset(ep)
    for _ in range(n):
        ep.step(ctl.act(ep))
    return time.perf_counter() - t0


def bare_physics(ep: Episode) -> float:
    """Seconds for the same number of physics steps with a bare world.step loop."""
    n = ep.settings.episode_steps * ep.settings.substeps
    world, skel = ep.bw.world, ep.bw.skeleton
    t0 = time.perf_counter()
    ep.reset()  # the same state, the same fresh collision detector
    skel.setCommands(np.zeros(skel.getNumDofs()))
    step = world.step
    for _ in range(n):
        step(False)
    return time.perf_counter() - t0


def observation_costs(ep: Episode, calls_per_step: int = 5) -> tuple[float, float]:
    """µs per full observation read and per pose snapshot, along a hold episode."""
    ctl = HoldController()
    ep.reset()
    ctl.reset(ep)
    m = ep.n_segments - 1
    pos, vel = np.empty((m, 3)), np.empty((m, 3))
    q, dq = np.empty(ep.dof), np.empty(ep.dof)
    t_obs = t_pose = 0.0
    n = 0
    perf = time.perf_counter
    while not ep.done:
        ep.step(ctl.act(ep))
        t0 = perf()
        for _ in range(calls_per_step):
            ep.segment_positions(pos)
            ep.segment_velocities(vel)
            ep.joint_angles(q)
            ep.joint_velocities(dq)
        t1 = perf()
        for _ in range(calls_per_step):
            ep.pose()
        t2 = perf()
        t_obs += t1 - t0
        t_pose += t2 - t1
        n += calls_per_step
    return 1e6 * t_obs / n, 1e6 * t_pose / n


class _TimedWorld:
    """Stands in for the episode's world during profiling: times each physics step."""

    def __init__(self, world):
        self.world = world
        self.seconds = 0.0

    def step(self, *args):
        t0 = time.perf_counter()
        self.world.step(*args)
        self.seconds += time.perf_counter() - t0

    def __getattr__(self, name):  # reset() and the rest go to the real world
        return getattr(self.world, name)


def profile_step(ep: Episode, episodes: int = 3) -> dict:
    """Where a control step of the episode API spends its time, µs per control step:
    the controller's act, Episode.step in all, the physics sub-steps inside it (timed in
    the same loop through a stand-in world), and the rest of Episode.step."""
    ctl = HoldController()
    perf = time.perf_counter
    timed = _TimedWorld(ep._world)
    t_act = t_step = 0.0
    steps = 0
    ep._world = timed
    try:
        for _ in range(episodes):
            ep.reset()
            ctl.reset(ep)
            for _ in range(ep.settings.episode_steps):
                t0 = perf()
                v = ctl.act(ep)
                t1 = perf()
                ep.step(v)
                t2 = perf()
                t_act += t1 - t0
                t_step += t2 - t1
                steps += 1
    finally:
        ep._world = timed.world
    return {
        "controller_act_us": 1e6 * t_act / steps,
        "episode_step_us": 1e6 * t_step / steps,
        "physics_in_step_us": 1e6 * timed.seconds / steps,
        "step_overhead_us": 1e6 * (t_step - timed.seconds) / steps,
    }


def bench(name: str, repeats: int) -> dict:
    body = load_body(REPO / "bodies" / f"{name}.body")
    ep = Episode(body)
    ctl = HoldController()
    s = ep.settings
    n_control = s.episode_steps
    n_physics = s.episode_steps * s.substeps
    # warm-up (first-call costs, caches)
    episode_api(ep, ctl)
    bare_physics(ep)
    a_times, b_times = [], []
    for _ in range(repeats):  # interleaved: A B A B ...
        a_times.append(episode_api(ep, ctl))
        b_times.append(bare_physics(ep))
    obs_us, pose_us = observation_costs(ep)
    a_med, b_med = statistics.median(a_times), statistics.median(b_times)
    result = {
        "body": name,
        "segments": ep.n_segments,
        "dof": ep.dof,
        "repeats": repeats,
        "control_steps_per_episode": n_control,
        "substeps": s.substeps,
        "episode_control_steps_per_s": {"best": n_control / min(a_times), "median": n_control / a_med},
        "episode_physics_steps_per_s": {"best": n_physics / min(a_times), "median": n_physics / a_med},
        "bare_physics_steps_per_s": {"best": n_physics / min(b_times), "median": n_physics / b_med},
        "ratio": b_med / a_med,  # (n/a) / (n/b)
        "real_time_factor": s.episode_seconds / a_med,
        "observation_us": obs_us,
        "pose_us": pose_us,
    }
    result["profile"] = profile_step(ep)
    return result


def table(results: list[dict]) -> str:
    rows = [
        ("body", lambda r: f"{r['body']} ({r['segments']} seg, {r['dof']} DOF)"),
        ("episode control steps/s  best", lambda r: f"{r['episode_control_steps_per_s']['best']:.0f}"),
        ("                       median", lambda r: f"{r['episode_control_steps_per_s']['median']:.0f}"),
        ("episode physics steps/s  best", lambda r: f"{r['episode_physics_steps_per_s']['best']:.0f}"),
        ("                       median", lambda r: f"{r['episode_physics_steps_per_s']['median']:.0f}"),
        ("bare physics steps/s     best", lambda r: f"{r['bare_physics_steps_per_s']['best']:.0f}"),
        ("                       median", lambda r: f"{r['bare_physics_steps_per_s']['median']:.0f}"),
        ("ratio (target >= 0.9)", lambda r: f"{r['ratio']:.3f}"),
        ("real-time factor", lambda r: f"{r['real_time_factor']:.1f}x"),
        ("full observation (us)", lambda r: f"{r['observation_us']:.1f}"),
        ("pose snapshot (us)", lambda r: f"{r['pose_us']:.1f}"),
        ("profile: controller act (us/step)", lambda r: f"{r['profile']['controller_act_us']:.1f}"),
        ("profile: Episode.step (us/step)", lambda r: f"{r['profile']['episode_step_us']:.1f}"),
        ("profile: physics in step (us/step)", lambda r: f"{r['profile']['physics_in_step_us']:.1f}"),
        ("profile: step overhead (us/step)", lambda r: f"{r['profile']['step_overhead_us']:.1f}"),
    ]
    width = max(len(label) for label, _ in rows)
    cols = [[fn(r) for r in results] for _, fn in rows]
    cw = max(len(c) for col in cols for c in col)
    lines = []
    for (label, _), col in zip(rows, cols):
        lines.append(f"{label:<{width}}  " + "  ".join(f"{c:>{cw}}" for c in col))
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7, help="interleaved A/B pairs per body (default 7)")
    p.add_argument(
        "--body",
        nargs="+",
        default=["humanoid"],
        help=f"body names in bodies/ ({', '.join(ALL_BODIES)}) or 'all' (default humanoid)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error("--repeats must be at least 1")
    names = list(ALL_BODIES) if args.body == ["all"] else args.body
    results = [bench(n, args.repeats) for n in names]
    if args.json:
        print(json.dumps({"results": results}, indent=2))
    else:
        print(table(results))
        low = [r["body"] for r in results if r["ratio"] < 0.9]
        if low:
            print(f"\nratio below 0.9 for: {', '.join(low)} (see the profile rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
