"""Run one episode of a controller and summarise it; optionally record poses for replay,
optionally shove the body (:meth:`Episode.push`) at given times, each shove recorded as it
was applied (:class:`Shove`)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .episode import PUSH_BACK, Episode
from .measure import DROP_HEIGHT, Measurements, Tracker

__all__ = ["DROP_HEIGHT", "Rollout", "Shove", "run"]


@dataclass(frozen=True)
class Shove:
    """A push as :func:`run` applied it: at ``time`` s (the control step it fell on), ``dv``
    m/s towards ``angle_deg`` from the facing ``heading`` (3,) then; the base's world
    velocity (3,) m/s just before and just after it (:meth:`Episode.base_velocity`)."""

    time: float
    dv: float
    angle_deg: float
    heading: tuple[float, float, float]
    base_velocity_before: tuple[float, float, float]
    base_velocity_after: tuple[float, float, float]


@dataclass
class Rollout:
    """What happened in one episode. Heights are normalised (reference segment COM height
    over its rest value, clamped to [0, 1]); distance is in body-file units along +x."""

    steps: int
    sim_seconds: float
    wall_seconds: float
    fell_at: float | None  # first time the height was below DROP_HEIGHT, s
    min_height: float
    final_height: float
    distance: float
    blown_up: bool
    positions: np.ndarray | None = field(default=None, repr=False)  # (F, n) generalised coordinates
    frame_dt: float = 0.0
    measurements: Measurements | None = None  # upright time, forward metres, gait (sim.measure)
    shoves: tuple[Shove, ...] = ()  # the pushes applied, in time order

    @property
    def real_time_factor(self) -> float:
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else float("inf")


def run(
    episode: Episode,
    controller,
    steps: int | None = None,
    monitor: Callable[[Episode], bool] | None = None,
    record_every: int = 0,
    pushes: Sequence[tuple[float, ...]] = (),
    tracker: Tracker | None = None,
) -> Rollout:
    """Reset and run ``controller`` for at most ``steps`` control steps (default: the
    settings' episode length). ``monitor(episode)`` is called after every step and may
    return True to stop early. ``record_every`` k > 0 records the pose at t = 0 and every
    k control steps: the skeleton's generalised coordinates (cheap: one read), which
    :meth:`Episode.poses_from_positions` turns into drawable poses when needed.
    ``pushes`` (time s, dv m/s[, direction degrees from the facing, ccw; default backwards])
    shove the base by dv before the first control step at or after that time
    (:meth:`Episode.push`). ``tracker`` (built once per episode object, reused) measures
    upright time, forward distance and gait (:mod:`sim.measure`)."""
    n = episode.settings.episode_steps if steps is None else steps
    episode.reset()
    controller.reset(episode)
    tracker = tracker if tracker is not None else Tracker(episode)
    tracker.reset()
    dt = episode.settings.control_dt
    shoves = sorted((max(0, round(p[0] / dt)), float(p[1]), float(p[2]) if len(p) > 2 else PUSH_BACK)
                    for p in pushes)
    recorded = None
    if record_every > 0:
        recorded = np.empty((n // record_every + 1, episode.positions().shape[0]))
        recorded[0] = episode.positions()
    n_recorded = 1
    fell_at = None
    min_h = 1.0
    applied: list[Shove] = []
    t0 = time.perf_counter()
    while episode.steps < n and not episode.blown_up:
        while shoves and shoves[0][0] <= episode.steps:
            _, dv, angle = shoves.pop(0)
            before = episode.base_velocity()
            heading = episode.heading()
            episode.push(dv, angle)
            applied.append(Shove(episode.time, dv, angle, tuple(map(float, heading)), tuple(map(float, before)),
                                 tuple(map(float, episode.base_velocity()))))
        episode.step(controller.act(episode))
        tracker.observe()
        h = episode.height
        if h < min_h:
            min_h = h
        if fell_at is None and h < DROP_HEIGHT:
            fell_at = episode.time
        if recorded is not None and episode.steps % record_every == 0:
            recorded[n_recorded] = episode.positions()
            n_recorded += 1
        if monitor is not None and monitor(episode):
            break
    wall = time.perf_counter() - t0
    return Rollout(
        steps=episode.steps,
        sim_seconds=episode.time,
        wall_seconds=wall,
        fell_at=fell_at,
        min_height=min_h,
        final_height=episode.height,
        distance=episode.distance,
        blown_up=episode.blown_up,
        positions=None if recorded is None else recorded[:n_recorded].copy(),
        frame_dt=record_every * episode.settings.control_dt,
        measurements=tracker.result(),
        shoves=tuple(applied),
    )
