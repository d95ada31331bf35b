"""Evaluate one genome: run its episode under its fitness rule (§7.1.4, or the walking
fitness) in a reusable world, and measure it (upright time, forward metres, gait, style).

:class:`EvalContext` is everything a worker needs to build its world once (picklable:
body text, settings, variant); :class:`EpisodeEvaluator` holds one built world and one
controller and evaluates genome after genome without rebuilding. A physics blow-up, or
any exception inside the simulation, yields outcome ``failed`` with fitness 0 — it
never stops the run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from evolution.controllers.factory import make_controller
from evolution.evaluation.fitness import FitnessRule, Outcome, make_monitor
from evolution.individual import Evaluation
from evolution.settings import ControllerSettings
from sim.episode import Episode
from sim.measure import Tracker
from sim.parser import parse_body
from sim.rollout import run
from sim.settings import PhysicsSettings
from sim.trajectory import trajectory_hash


Pushes = tuple[tuple[float, float, float], ...]  # (time s, dv m/s, degrees from the facing), sim.rollout.run's


@dataclass(frozen=True)
class EvalContext:
    body_text: str
    body_name: str = "body"
    variant: str = "sin"
    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    fitness: FitnessRule = field(default_factory=FitnessRule)
    record_every: int = 2  # pose frames every k control steps (50 Hz at dt 0.01); 0 = none


class EpisodeEvaluator:
    """One world, one controller; ``evaluate(genome, prev_best)`` → :class:`Evaluation`."""

    def __init__(self, ctx: EvalContext):
        self.ctx = ctx
        self.body = parse_body(ctx.body_text, ctx.body_name)
        self.episode = Episode(self.body, ctx.physics)
        self.controller = make_controller(self.body, ctx.variant, ctx.physics, ctx.controller)
        self.tracker = Tracker(self.episode)

    @property
    def genome_length(self) -> int:
        return self.controller.genome_length

    def evaluate(self, genome: np.ndarray, prev_best: float | None = None, record: bool = True,
                 steps: int | None = None, pushes: Pushes = ()) -> Evaluation:
        """``pushes``: the generation's training pushes (time s, dv m/s, degrees from the
        facing; :func:`evolution.evaluation.fitness.training_pushes`), kept with the evaluation."""
        pushes = tuple((float(t), float(dv), float(a)) for t, dv, a in pushes)
        n = steps or self.ctx.physics.episode_steps
        t0 = time.perf_counter()
        monitor = make_monitor(n, prev_best, self.ctx.fitness)
        m = None
        try:
            self.controller.set_genome(genome)
            r = run(self.episode, self.controller, n, monitor, self.ctx.record_every if record else 0,
                    pushes=pushes, tracker=self.tracker)
            fitness, outcome = monitor.finish(r.steps, r.blown_up)
            positions, steps_done, m = r.positions, r.steps, r.measurements
            if not np.isfinite(fitness):
                fitness, outcome = 0.0, Outcome.FAILED
        except Exception:  # a simulation that breaks is one failed individual, never the run
            fitness, outcome, positions, steps_done = 0.0, Outcome.FAILED, None, self.episode.steps
        return Evaluation(
            fitness=float(fitness),
            outcome=outcome,
            steps=int(steps_done),
            wall_seconds=time.perf_counter() - t0,
            prev_best=prev_best,
            frame_dt=self.ctx.record_every * self.ctx.physics.control_dt if positions is not None else 0.0,
            positions=positions,
            pushes=pushes,
            **measured(m, outcome),
        )

    def attach_frames(self, ev: Evaluation) -> Evaluation:
        """Turn an evaluation's recorded coordinates into drawable poses (DART forward
        kinematics on this evaluator's world; call between episodes) and keep the coordinates'
        hash (drift checks, :func:`sim.trajectory.trajectory_hash`) for when they are dropped."""
        if ev.positions is not None:
            if ev.frames is None:
                ev.frames = self.episode.poses_from_positions(ev.positions)
            if ev.trajectory_hash is None:
                ev.trajectory_hash = trajectory_hash(ev.positions)
        return ev

    def null_fitness(self, steps: int | None = None) -> Evaluation:
        """The null-AI (all motors off, §8 Fig. 12) under the same fitness rule, no early-out."""
        from sim.controllers import NoneController

        n = steps or self.ctx.physics.episode_steps
        t0 = time.perf_counter()
        monitor = make_monitor(n, None, self.ctx.fitness)
        r = run(self.episode, NoneController(), n, monitor, self.ctx.record_every, tracker=self.tracker)
        fitness, outcome = monitor.finish(r.steps, r.blown_up)
        ev = Evaluation(float(fitness), outcome, r.steps, time.perf_counter() - t0, None, None,
                        self.ctx.record_every * self.ctx.physics.control_dt, r.positions,
                        **measured(r.measurements, outcome))
        return self.attach_frames(ev)


def measured(m, outcome: Outcome) -> dict:
    """The Evaluation fields of a rollout's measurements (zeros for a failed episode)."""
    if m is None or outcome == Outcome.FAILED:
        return {"upright_s": 0.0, "forward_m": 0.0, "gait": None, "style": None}
    return {"upright_s": m.upright_s, "forward_m": m.forward_m, "gait": m.gait, "style": m.style}
