"""Drift checks: does a stored elite still replay the same way?

The simulation is deterministic on one machine (docs/design.md §6; a fresh collision detector per
reset makes replays bit-identical), but a new DART, numpy or CPU may change the last bits
of a step and, through the chaotic contacts, the whole gait. So each stored elite keeps a
``trajectory_hash`` (:mod:`sim.trajectory`, re-exported here) of its recorded generalised
coordinates and the :func:`platform_fingerprint` it was simulated on; :class:`Verifier` re-simulates it with
:class:`evolution.evaluation.episode.EpisodeEvaluator` (the same code path as the run) and says
whether the replay is identical and, if not, where it first differs and what fitness it
reaches now.

Store-agnostic: it takes what a stored elite has (body text, variant, settings as
dataclasses or their stored dicts, genome, the ``prev_best`` of its evaluation, the recorded
hash and fitness, and, where kept, the recorded coordinates or pose frames) and returns a
frozen :class:`DriftReport`.

Episodes record every ``record_every``-th control step (:func:`sim.rollout.run`), so "the
first step where it differs" is the control step of the first recorded frame that differs:
the divergence happened after the previous recorded frame and at or before that step.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from evolution.evaluation.fitness import FitnessRule
from evolution.individual import Evaluation
from evolution.settings import ControllerSettings
from sim.settings import PhysicsSettings, settings_from_dict
from sim.trajectory import trajectory_hash

from .store import stored_pushes
from .version import platform_fingerprint

__all__ = ["DriftReport", "Verifier", "verify_elite", "verify_run", "eval_context", "trajectory_hash",
           "platform_fingerprint"]


def eval_context(body_text: str, variant: str, physics=None, controller=None, fitness=None,
                 record_every: int = 2, body_name: str = "body") -> EvalContext:
    """The evaluation context of a stored elite; settings given as dataclasses or as the
    dicts a run stores (unknown names are refused, never dropped)."""
    if isinstance(physics, dict):
        physics = PhysicsSettings.from_dict(physics)
    if isinstance(controller, dict):
        controller = settings_from_dict(ControllerSettings, controller, "controller")
    if isinstance(fitness, dict):
        fitness = settings_from_dict(FitnessRule, fitness, "fitness")
    return EvalContext(body_text=body_text, body_name=body_name, variant=variant,
                       physics=physics or PhysicsSettings(), controller=controller or ControllerSettings(),
                       fitness=fitness or FitnessRule(), record_every=record_every)


@dataclass(frozen=True)
class DriftReport:
    """The outcome of re-simulating one stored elite.

    ``identical``: every recorded fact given (hash, coordinates, frames, fitness) matches
    bit for bit. ``first_differing_step``: the control step of the first recorded frame that
    differs (None when identical, or when only a hash was recorded: then ``localised`` is
    False). ``fitness_now`` and ``outcome_now``: what the elite reaches today.
    """

    identical: bool
    first_differing_step: int | None
    first_differing_frame: int | None
    localised: bool
    fitness_recorded: float | None
    fitness_now: float
    outcome_now: str
    steps_now: int
    hash_recorded: str | None
    hash_now: str
    frames_compared: int
    platform: dict = field(default_factory=dict)

    @property
    def fitness_delta(self) -> float | None:
        return None if self.fitness_recorded is None else self.fitness_now - self.fitness_recorded

    def to_dict(self) -> dict:
        d = asdict(self)
        d["fitness_delta"] = self.fitness_delta
        return d


def _first_difference(recorded: np.ndarray, now: np.ndarray) -> int | None:
    """Index of the first frame that is not bit-identical (a missing frame differs)."""
    n = min(len(recorded), len(now))
    if n == 0 or recorded.shape[1:] != now.shape[1:] or recorded.dtype != now.dtype:
        return None if len(recorded) == len(now) == 0 else 0
    # bitwise, so that a NaN equals itself and -0.0 differs from 0.0
    a = np.ascontiguousarray(recorded[:n]).view(np.uint8).reshape(n, -1)
    b = np.ascontiguousarray(now[:n]).view(np.uint8).reshape(n, -1)
    bad = np.flatnonzero((a != b).any(axis=1))
    if bad.size:
        return int(bad[0])
    return None if len(recorded) == len(now) else n


class Verifier:
    """Re-simulates elites of one evaluation context with one built world (reuse it for
    every generation of a run: building the world is the expensive part)."""

    def __init__(self, ctx: EvalContext):
        if ctx.record_every < 1:
            raise ValueError("a drift check needs recorded trajectories (record_every >= 1)")
        self.ctx = ctx
        self.evaluator = EpisodeEvaluator(ctx)

    def replay(self, genome: np.ndarray, prev_best: float | None, pushes: tuple = ()) -> Evaluation:
        """The elite's episode today, recorded like the run records it (its training pushes
        ``pushes`` applied again)."""
        return self.evaluator.evaluate(np.ascontiguousarray(genome, dtype=np.float64), prev_best, record=True,
                                       pushes=pushes)

    def check(self, genome: np.ndarray, prev_best: float | None = None, *, recorded_hash: str | None = None,
              recorded_fitness: float | None = None, recorded_positions: np.ndarray | None = None,
              recorded_frames: np.ndarray | None = None, pushes: tuple = ()) -> DriftReport:
        """Compare today's replay with what was recorded: ``recorded_positions`` (F, n)
        generalised coordinates, or ``recorded_frames`` (F, S, 7) float32 poses, locate the
        first difference; ``recorded_hash`` alone only says whether it differs."""
        if recorded_hash is None and recorded_positions is None and recorded_frames is None:
            raise ValueError("nothing recorded to compare with: give a hash, the coordinates or the frames")
        ev = self.replay(genome, prev_best, pushes)
        positions = ev.positions if ev.positions is not None else np.zeros((0, 0))
        hash_now = trajectory_hash(positions)
        identical = True
        first: int | None = None
        compared = 0
        if recorded_positions is not None:
            rec = np.asarray(recorded_positions, dtype=np.float64)
            f = _first_difference(rec, positions)
            compared = min(len(rec), len(positions))
            if f is not None:
                identical, first = False, f
        if recorded_frames is not None:
            rec = np.asarray(recorded_frames, dtype=np.float32)
            frames_now = self.evaluator.episode.poses_from_positions(positions) if len(positions) else \
                np.zeros((0,) + rec.shape[1:], np.float32)
            f = _first_difference(rec, frames_now)
            compared = max(compared, min(len(rec), len(frames_now)))
            if f is not None:
                identical = False
                first = f if first is None else min(first, f)
        if recorded_hash is not None and recorded_hash != hash_now:
            identical = False
        if recorded_fitness is not None and float(recorded_fitness) != ev.fitness:
            identical = False
        localised = recorded_positions is not None or recorded_frames is not None
        return DriftReport(
            identical=identical,
            first_differing_step=None if first is None else first * self.ctx.record_every,
            first_differing_frame=first,
            localised=localised,
            fitness_recorded=None if recorded_fitness is None else float(recorded_fitness),
            fitness_now=ev.fitness,
            outcome_now=ev.outcome.value,
            steps_now=ev.steps,
            hash_recorded=recorded_hash,
            hash_now=hash_now,
            frames_compared=compared,
            platform=platform_fingerprint(),
        )


def verify_elite(ctx: EvalContext, genome: np.ndarray, prev_best: float | None = None, **recorded) -> DriftReport:
    """One-off :meth:`Verifier.check` (builds a world; use a :class:`Verifier` for many)."""
    return Verifier(ctx).check(genome, prev_best, **recorded)


def verify_run(store, run_id: int, generations=None) -> list[tuple[int, DriftReport, object]]:
    """Drift-check every stored generation's elite of a run (``evolab verify``): re-simulate
    it and compare with its stored trajectory hash (migration 7; None before), pose frames
    (which locate the first differing step) and fitness. ``generations`` limits the check to
    those generation numbers. Returns (generation, report, the stored Trajectory or None).
    Raises LookupError for an unknown run."""
    rec = store.get_run(run_id)
    if rec is None:
        raise LookupError(f"no run {run_id}")
    verifier = Verifier(rec.config.eval_context())
    out = []
    for gen in store.generations(run_id):
        g = gen.generation
        if generations is not None and g not in generations:
            continue
        traj = store.elite_trajectory(run_id, g)
        heads = store.heads(run_id, g)
        head = heads[traj.index if traj is not None else gen.elite_index]
        out.append((g, verifier.check(head.genome, head.prev_best, recorded_fitness=head.fitness,
                                      recorded_hash=None if traj is None else traj.hash,
                                      recorded_frames=None if traj is None else traj.frames,
                                      pushes=stored_pushes(head.metrics)), traj))
    return out
