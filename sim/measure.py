"""What an episode achieved, measured while it runs: upright time, forward distance, gait.

* ``upright_s`` — the time before the reference segment (the head) first drops below
  75 % of its rest height (:data:`DROP_HEIGHT`, the §7.1.4 line): the time of the last
  control step it was still above, the whole simulated time if it never dropped;
* ``forward_m`` — the forward displacement (+x, the body's initial facing) of the whole
  body's centre of mass, in metres, up to the last step it was upright;
* ``gait`` — for bodies with feet (:attr:`sim.body.Body.feet`: the segments touching the
  ground at rest), while upright: touchdowns per foot (a foot that was off the ground for
  at least :data:`MIN_SWING_S` touches it again, from DART's contacts: shorter gaps are
  contact chatter of a rocking foot, not steps), cadence (all touchdowns per upright second),
  mean stride (horizontal distance a foot travels between its consecutive touchdowns, the
  first measured from where it stood) and the fraction of upright steps with no foot on
  the ground (hopping, running, falling). ``None`` for a body without feet.

:class:`Tracker` is fed one :class:`~sim.episode.Episode` step at a time (a few µs per
step: one COM read, one contact lookup per foot); :meth:`Tracker.result` gives the
plain-data :class:`Measurements`.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

from .episode import Episode

DROP_HEIGHT = 0.75  # §7.1.4: below 75 % of standing height the body has fallen
MIN_SWING_S = 0.04  # s off the ground before a contact counts as a touchdown (a quick step swings ~0.25 s)


@dataclass(frozen=True)
class Gait:
    touchdowns: dict[str, int]  # foot segment id (as text, a JSON key) -> touchdowns
    cadence_hz: float  # touchdowns of all feet per upright second
    mean_stride_m: float
    airborne_fraction: float  # of upright control steps with no foot on the ground

    def to_dict(self) -> dict:
        return {
            "touchdowns": dict(self.touchdowns),
            "cadence_hz": self.cadence_hz,
            "mean_stride_m": self.mean_stride_m,
            "airborne_fraction": self.airborne_fraction,
        }

    @classmethod
    def from_dict(cls, d: dict | None) -> "Gait | None":
        if d is None:
            return None
        return cls({str(k): int(v) for k, v in d["touchdowns"].items()}, float(d["cadence_hz"]),
                   float(d["mean_stride_m"]), float(d["airborne_fraction"]))


@dataclass(frozen=True)
class Measurements:
    upright_s: float
    forward_m: float
    gait: Gait | None

    def to_dict(self) -> dict:
        return {"upright_s": self.upright_s, "forward_m": self.forward_m,
                "gait": None if self.gait is None else self.gait.to_dict()}


class Tracker:
    """Accumulates :class:`Measurements` over one episode; :meth:`reset` after the
    episode's own reset, :meth:`observe` after every control step."""

    def __init__(self, episode: Episode):
        self.ep = episode
        self.n_feet = len(episode.feet)
        self._min_air = max(1, round(MIN_SWING_S / episode.settings.control_dt))
        self.reset()

    def reset(self) -> None:
        ep = self.ep
        self._x0 = float(ep.com()[0])
        self.upright = True
        self.forward = 0.0
        self.upright_steps = 0
        self.airborne_steps = 0
        self.touchdowns = [0] * self.n_feet
        self.stride_sum = 0.0
        self._air = [0] * self.n_feet  # consecutive steps off the ground, per foot
        self._last_xy = [tuple(ep.foot_com(k)[:2]) for k in range(self.n_feet)]

    def observe(self) -> None:
        if not self.upright:
            return
        ep = self.ep
        if ep.height < DROP_HEIGHT:
            self.upright = False
            return
        self.upright_steps += 1
        self.forward = float(ep.com()[0]) - self._x0
        if not self.n_feet:
            return
        down = ep.feet_down()
        if not any(down):
            self.airborne_steps += 1
        air = self._air
        for k, d in enumerate(down):
            if not d:
                air[k] += 1
                continue
            if air[k] >= self._min_air:  # back on the ground after a swing: a touchdown
                p = ep.foot_com(k)
                x0, y0 = self._last_xy[k]
                self.stride_sum += math.hypot(p[0] - x0, p[1] - y0)
                self._last_xy[k] = (p[0], p[1])
                self.touchdowns[k] += 1
            air[k] = 0

    def result(self) -> Measurements:
        ep = self.ep
        upright_s = self.upright_steps * ep.settings.control_dt
        gait = None
        if self.n_feet:
            total = sum(self.touchdowns)
            gait = Gait(
                touchdowns={str(f): int(n) for f, n in zip(ep.feet, self.touchdowns)},
                cadence_hz=total / upright_s if upright_s > 0 else 0.0,
                mean_stride_m=self.stride_sum / total if total else 0.0,
                airborne_fraction=self.airborne_steps / self.upright_steps if self.upright_steps else 0.0,
            )
        return Measurements(float(upright_s), self.forward, gait)
