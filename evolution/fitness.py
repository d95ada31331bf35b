"""The thesis' fitness function and its early-outs (§7.1.4, SPEC §5).

Every control step, with h the reference segment's normalised height and h_prior the
minimum so far::

    fitness += min(h_prior, h)² × (0.001·d + 0.01),    d = max(0, forward distance in body units)

* *dropped*: the height falls below 75 % → stop; the step that dropped adds nothing
  ("no additional fitness evaluations"), the fitness so far is kept;
* comparative early-out: from 40 % of the episode on, at every step, if
  fitness < 0.4 × (best fitness of the previous generation) × (elapsed fraction), stop and
  scale the fitness to the full episode (× total / elapsed); before 70 % that is
  *rejected*, from 70 % on *stopped-late*. Not applied without a previous generation;
* *failed*: the physics blew up → fitness 0 (never stops a run);
* *completed*: ran the whole episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from sim.rollout import DROP_HEIGHT


class Outcome(str, Enum):
    COMPLETED = "completed"
    DROPPED = "dropped"
    REJECTED = "rejected"
    STOPPED_LATE = "stopped-late"
    FAILED = "failed"


@dataclass(frozen=True)
class FitnessRule:
    """The constants of §7.1.4."""

    drop_height: float = DROP_HEIGHT  # the same fact as sim.rollout's "fell" line
    early_out_from: float = 0.4  # fraction of the episode
    early_out_ratio: float = 0.4  # of the previous generation's best
    reject_before: float = 0.7  # fraction of the episode
    height_weight: float = 0.01
    distance_weight: float = 0.001

    def increment(self, h: float, d: float) -> float:
        """One step's fitness increment for the running-minimum height h and distance d."""
        return h * h * (self.distance_weight * (d if d > 0.0 else 0.0) + self.height_weight)


class FitnessMonitor:
    """Accumulates fitness during an episode and decides the early-outs.

    Use as the ``monitor`` of :func:`sim.rollout.run`: called after every control step
    with the episode, returns True to stop. ``prev_best`` None disables the comparative
    early-out (first generation, replays of the null-AI).
    """

    def __init__(self, total_steps: int, prev_best: float | None = None, rule: FitnessRule | None = None):
        self.rule = rule or FitnessRule()
        self.total = total_steps
        self.prev_best = prev_best
        r = self.rule
        # integer step thresholds (avoid float drift at the 40 % / 70 % marks)
        self.early_from_step = math.ceil(r.early_out_from * total_steps - 1e-9)
        self.reject_before_step = math.ceil(r.reject_before * total_steps - 1e-9)
        self.fitness = 0.0
        self.h_min = 1.0
        self.outcome: Outcome | None = None
        self.steps = 0

    def observe(self, steps: int, height: float, distance: float, blown_up: bool = False) -> bool:
        """Account one control step (``steps`` = steps done so far); True = stop now."""
        self.steps = steps
        r = self.rule
        if blown_up:
            self.fitness = 0.0
            self.outcome = Outcome.FAILED
            return True
        if height < r.drop_height:
            self.outcome = Outcome.DROPPED
            return True
        if height < self.h_min:
            self.h_min = height
        self.fitness += r.increment(self.h_min, distance)
        if self.prev_best is not None and steps >= self.early_from_step and steps < self.total:
            limit = r.early_out_ratio * self.prev_best * (steps / self.total)
            if self.fitness < limit:
                self.fitness *= self.total / steps
                self.outcome = Outcome.REJECTED if steps < self.reject_before_step else Outcome.STOPPED_LATE
                return True
        if steps >= self.total:
            self.outcome = Outcome.COMPLETED
            return True
        return False

    def __call__(self, episode) -> bool:
        return self.observe(episode.steps, episode.height, episode.distance, episode.blown_up)

    def finish(self, steps: int, blown_up: bool) -> tuple[float, Outcome]:
        """Final (fitness, outcome) after the episode loop ended."""
        if blown_up:
            return 0.0, Outcome.FAILED
        if self.outcome is None:  # the loop ended without the monitor deciding
            self.outcome = Outcome.COMPLETED
        return self.fitness, self.outcome
