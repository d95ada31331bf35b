"""Run one episode of a controller and summarise it; optionally record poses for replay."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .episode import Episode

DROP_HEIGHT = 0.75  # §7.1.4: below 75 % of standing height the body has fallen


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
    frames: np.ndarray | None = field(default=None, repr=False)  # (F, S, 7) float32: xyz + wxyz
    frame_dt: float = 0.0

    @property
    def real_time_factor(self) -> float:
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else float("inf")


def pose_frame(episode: Episode, out: np.ndarray) -> None:
    """Write the current pose into ``out`` (S, 7): position, then quaternion wxyz."""
    pos, quat = episode.pose()
    out[:, :3] = pos
    out[:, 3:] = quat


def run(
    episode: Episode,
    controller,
    steps: int | None = None,
    monitor: Callable[[Episode], bool] | None = None,
    record_every: int = 0,
) -> Rollout:
    """Reset and run ``controller`` for at most ``steps`` control steps (default: the
    settings' episode length). ``monitor(episode)`` is called after every step and may
    return True to stop early. ``record_every`` k > 0 records the pose at t = 0 and every
    k control steps."""
    n = episode.settings.episode_steps if steps is None else steps
    episode.reset()
    controller.reset(episode)
    frames = None
    if record_every > 0:
        frames = np.empty((n // record_every + 1, episode.n_segments, 7), dtype=np.float32)
        buf = np.empty((episode.n_segments, 7))
        pose_frame(episode, buf)
        frames[0] = buf
    n_frames = 1
    fell_at = None
    min_h = 1.0
    t0 = time.perf_counter()
    while episode.steps < n and not episode.blown_up:
        episode.step(controller.act(episode))
        h = episode.height
        if h < min_h:
            min_h = h
        if fell_at is None and h < DROP_HEIGHT:
            fell_at = episode.time
        if frames is not None and episode.steps % record_every == 0:
            pose_frame(episode, buf)
            frames[n_frames] = buf
            n_frames += 1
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
        frames=None if frames is None else frames[:n_frames],
        frame_dt=record_every * episode.settings.control_dt,
    )
