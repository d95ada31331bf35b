"""The thesis' fitness function and its early-outs (§7.1.4, docs/design.md §5).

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

The *walking* fitness (``FitnessRule.kind == "walking"``, :class:`WalkingMonitor`) keeps
the drop rule, the early-outs and the outcomes, and changes what a step is worth::

    fitness += [w_up·dt + w_fwd·Δx_COM]  − w_ctl·dt·mean((v / v_max)²)

per control step while upright, the bracket only while a foot is on the ground (a step
in flight — hopping, running, a leap — earns nothing: the lab's target is walking):
w_up per second upright (1: standing the whole 10 s is
worth 10), w_fwd per metre the whole body's centre of mass moves forward (5: walking
2 m doubles a stander's score), w_ctl per second of every motor commanded at full speed
(0.1: a small price on thrashing). Why not §7.1.4: its height term squares the
*running minimum* of the head's height, so any crouch is paid for the rest of the
episode while distance is worth a tenth of standing per body unit; its distance is the
base's, which a lunge moves as well as a step; and a 5 s episode pays for falling
forward at its end. Here the trunk may bob, distance is the whole body's and counts
only while upright, and the episodes are 10 s (the ``walk`` preset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from evolution.settings import FITNESSES
from sim.rollout import DROP_HEIGHT


class Outcome(str, Enum):
    COMPLETED = "completed"
    DROPPED = "dropped"
    REJECTED = "rejected"
    STOPPED_LATE = "stopped-late"
    FAILED = "failed"


@dataclass(frozen=True)
class FitnessRule:
    """The constants of §7.1.4, and of the walking fitness (``kind`` "walking")."""

    kind: str = "thesis"
    drop_height: float = DROP_HEIGHT  # the same fact as sim.rollout's "fell" line
    early_out_from: float = 0.4  # fraction of the episode
    early_out_ratio: float = 0.4  # of the previous generation's best
    reject_before: float = 0.7  # fraction of the episode
    height_weight: float = 0.01
    distance_weight: float = 0.001
    upright_weight: float = 1.0  # walking: per second upright
    forward_weight: float = 5.0  # walking: per metre of centre-of-mass travel forward
    control_weight: float = 0.1  # walking: per second of every motor at full speed

    def __post_init__(self):
        if self.kind not in FITNESSES:
            raise ValueError(f"fitness kind must be one of {', '.join(FITNESSES)}, found {self.kind!r}")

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
        return self._stops(steps)

    def __call__(self, episode) -> bool:
        return self.observe(episode.steps, episode.height, episode.distance, episode.blown_up)

    def _stops(self, steps: int) -> bool:
        """After a step's fitness is added (both fitnesses): the comparative early-out, or the
        episode's end; True = stopped."""
        if self._early_out(steps):
            return True
        if steps >= self.total:
            self.outcome = Outcome.COMPLETED
            return True
        return False

    def _early_out(self, steps: int) -> bool:
        """The comparative early-out; True = stopped."""
        r = self.rule
        if self.prev_best is not None and steps >= self.early_from_step and steps < self.total:
            limit = r.early_out_ratio * self.prev_best * (steps / self.total)
            if self.fitness < limit:
                self.fitness *= self.total / steps
                self.outcome = Outcome.REJECTED if steps < self.reject_before_step else Outcome.STOPPED_LATE
                return True
        return False

    def finish(self, steps: int, blown_up: bool) -> tuple[float, Outcome]:
        """Final (fitness, outcome) after the episode loop ended."""
        if blown_up:
            return 0.0, Outcome.FAILED
        if self.outcome is None:  # the loop ended without the monitor deciding
            self.outcome = Outcome.COMPLETED
        return self.fitness, self.outcome


class WalkingMonitor(FitnessMonitor):
    """The walking fitness (module docstring): upright seconds, centre-of-mass metres
    forward while upright, a small control cost; the drop rule and early-outs of §7.1.4."""

    def __init__(self, total_steps: int, prev_best: float | None = None, rule: FitnessRule | None = None):
        super().__init__(total_steps, prev_best, rule or FitnessRule(kind="walking"))
        self._x = None

    def __call__(self, episode) -> bool:
        r = self.rule
        self.steps = steps = episode.steps
        if episode.blown_up:
            self.fitness = 0.0
            self.outcome = Outcome.FAILED
            return True
        if episode.height < r.drop_height:
            self.outcome = Outcome.DROPPED
            return True
        if self._x is None:
            self._x = float(episode.rest_com[0])
            self._footless = not episode.feet
        x = float(episode.com()[0])
        dt = episode.settings.control_dt
        gain = 0.0
        if self._footless or any(episode.feet_down()):  # supported: walking, not flying
            gain = r.upright_weight * dt + r.forward_weight * (x - self._x)
        self._x = x
        v = episode.last_command
        if v is not None and r.control_weight:
            vmax = episode.settings.max_joint_speed
            gain -= r.control_weight * dt * float(np.dot(v, v)) / (v.shape[0] * vmax * vmax)
        self.fitness += gain
        return self._stops(steps)


def make_monitor(total_steps: int, prev_best: float | None, rule: FitnessRule) -> FitnessMonitor:
    """The monitor of the rule's kind: §7.1.4's or the walking fitness."""
    cls = WalkingMonitor if rule.kind == "walking" else FitnessMonitor
    return cls(total_steps, prev_best, rule)
