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

Two options of the walking fitness, both off by default (README "Walking: robustness"):

* the *heading term* (``heading_weight`` w_h) subtracts, while upright, the change of
  w_h · (|y_COM − y_COM at rest| / 1 m + |heading| / 1 rad) every step: over an episode it
  costs w_h per metre the centre of mass ends up sideways and per radian the facing ends up
  turned — the style's ``lateral_m`` and ``heading_deg`` (:mod:`sim.measure`), the same
  facts read the same way, at the last upright step;
* *training pushes* (``pushes`` > 0): every episode of a generation is shoved the same way
  (:func:`training_pushes`), so the comparison within a generation stays fair and the
  pushes differ from generation to generation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from evolution.settings import FITNESSES
from sim.episode import PUSH_DIRECTIONS
from sim.rollout import DROP_HEIGHT

PUSH_ANGLES = ("any", "axes")  # a push's direction: any angle from the facing, or back/forward/left/right
_PUSH_STREAM = 0x50555348  # "PUSH": the push generator's own stream, apart from the strategy's draws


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
    heading_weight: float = 0.0  # walking: per metre sideways and per radian turned at the end (0: off)
    pushes: int = 0  # walking: training pushes per episode, the same for a whole generation (0: none)
    push_min: float = 0.0  # m/s, the smallest training push
    push_max: float = 1.0  # m/s, the largest training push (forward or back)
    push_side_max: float | None = None  # m/s, the largest sideways one (None: push_max); an ellipse between
    push_after: float = 1.0  # s: no training push before this time
    push_before: float = 2.0  # s before the episode's end: none after it (time to recover)
    push_angles: str = "any"  # one of PUSH_ANGLES

    def __post_init__(self):
        if self.kind not in FITNESSES:
            raise ValueError(f"fitness kind must be one of {', '.join(FITNESSES)}, found {self.kind!r}")
        if not isinstance(self.pushes, int) or isinstance(self.pushes, bool) or self.pushes < 0:
            raise ValueError(f"pushes must be an integer >= 0, found {self.pushes!r}")
        if (self.pushes or self.heading_weight) and self.kind != "walking":
            raise ValueError("training pushes and the heading term are options of the walking fitness")
        for name in ("heading_weight", "push_min", "push_max", "push_side_max", "push_after", "push_before"):
            v = getattr(self, name)
            if v is None and name == "push_side_max":
                continue
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a non-negative number, found {v!r}")
        if self.push_min > self.push_max:
            raise ValueError(f"push_min {self.push_min} is above push_max {self.push_max}")
        if self.push_angles not in PUSH_ANGLES:
            raise ValueError(f"push_angles must be one of {', '.join(PUSH_ANGLES)}, found {self.push_angles!r}")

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
        self._off = 0.0  # the heading term's |lateral| + |heading| at the last upright step
        self._yaw = self._turn = 0.0  # the facing's last yaw and its unwrapped turn (rad)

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
        if r.heading_weight:
            off = abs(float(episode.com()[1]) - float(episode.rest_com[1])) + abs(self._heading(episode))
            gain -= r.heading_weight * (off - self._off)
            self._off = off
        v = episode.last_command
        if v is not None and r.control_weight:
            vmax = episode.settings.max_joint_speed
            gain -= r.control_weight * dt * float(np.dot(v, v)) / (v.shape[0] * vmax * vmax)
        self.fitness += gain
        return self._stops(steps)

    def _heading(self, episode) -> float:
        """The facing's turn since rest (rad, + counter-clockwise), unwrapped step by step as
        the style's ``heading_deg`` (:mod:`sim.measure`): a base with no facing (pointing
        straight up or down) keeps its last yaw."""
        f = episode.base_rotation()[:, 0]
        if math.hypot(f[0], f[1]) > 1e-9:
            yaw = math.atan2(f[1], f[0])
            d = yaw - self._yaw
            dm = (d + math.pi) % (2.0 * math.pi) - math.pi  # np.unwrap's rule
            if dm == -math.pi and d > 0:
                dm = math.pi
            self._turn += dm if abs(d) >= math.pi else d
            self._yaw = yaw
        return self._turn


def training_pushes(rule: FitnessRule, rng_state: dict, episode_seconds: float) -> tuple[tuple[float, float, float], ...]:
    """The training pushes of one generation (``rule.pushes`` of them; ``()`` without):
    (time s, dv m/s, degrees from the facing) for :func:`sim.rollout.run`, sorted by time.

    Drawn from a generator of their own, seeded from the strategy's generator state
    ``rng_state`` before the generation is bred (``state["rng"]`` of the run's checkpoint: a
    function of the run's seed and of the generations so far), never from that generator
    itself, so the strategy's draws, and every run without pushes, are unchanged; a resumed
    run and a fork that continues the checkpoint draw the same pushes. The window
    [push_after, episode − push_before] is cut into ``pushes`` equal parts and each push's
    time is uniform in its own part (any gait phase; pushes never pile up), directions any
    angle or one of back, forward, left, right (``push_angles``), sizes uniform in
    [push_min, push_max] scaled by the direction along an ellipse, 1 forward and back,
    push_side_max / push_max sideways (a body is weaker across its stance)."""
    if not rule.pushes:
        return ()
    st = rng_state["state"]
    rng = np.random.default_rng([int(st["state"]), int(st["inc"]), _PUSH_STREAM])
    lo, hi = rule.push_after, max(rule.push_after, episode_seconds - rule.push_before)
    part = (hi - lo) / rule.pushes
    axes = tuple(PUSH_DIRECTIONS.values())
    out = []
    for k in range(rule.pushes):
        t = float(lo + part * (k + rng.uniform()))
        dv = float(rng.uniform(rule.push_min, rule.push_max))
        angle = float(rng.uniform(-180.0, 180.0)) if rule.push_angles == "any" else axes[int(rng.integers(4))]
        side = rule.push_side_max
        if side is not None and side != rule.push_max:
            a = math.radians(angle)
            dv /= math.hypot(math.cos(a), rule.push_max / side * math.sin(a)) if side > 0 else (
                1.0 if abs(math.sin(a)) < 1e-12 else math.inf)
        out.append((t, dv, angle))
    return tuple(sorted(out))


def make_monitor(total_steps: int, prev_best: float | None, rule: FitnessRule) -> FitnessMonitor:
    """The monitor of the rule's kind: §7.1.4's or the walking fitness."""
    cls = WalkingMonitor if rule.kind == "walking" else FitnessMonitor
    return cls(total_steps, prev_best, rule)
