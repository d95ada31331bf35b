"""Reference controllers: the baselines of the UI and the tests (docs/design.md §3).

A controller has the small protocol ``reset(episode)`` / ``act(episode) -> velocities``;
``act`` returns desired joint velocities in the file's DOF order, or ``None`` for
"all motors off". The neural controllers of :mod:`evolution` follow the same protocol.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .episode import Episode


class Controller(Protocol):
    def reset(self, episode: Episode) -> None: ...

    def act(self, episode: Episode) -> np.ndarray | None: ...


class NoneController:
    """All motors off: the passive rag-doll, the thesis' null-AI (Fig. 12), which falls."""

    name = "none"

    def reset(self, episode: Episode) -> None:
        pass

    def act(self, episode: Episode) -> None:
        return None


HOLD_GAIN = 10.0  # 1/s: the hold controller's v = -gain * angle (stands the humanoid 10 s)


class HoldController:
    """Every joint held at its rest angle (0) by a proportional law on the velocity command:
    v = -gain * angle. The SERVO motor's velocity tracking supplies the damping."""

    name = "hold"

    def __init__(self, gain: float = HOLD_GAIN):
        self.gain = gain
        self._q = None
        self._v = None

    def reset(self, episode: Episode) -> None:
        self._q = np.zeros(episode.dof)
        self._v = np.zeros(episode.dof)

    def act(self, episode: Episode) -> np.ndarray:
        q = episode.joint_angles(self._q)
        np.multiply(q, -self.gain, out=self._v)
        return self._v


REFERENCE_CONTROLLERS = {"none": NoneController, "hold": HoldController}
