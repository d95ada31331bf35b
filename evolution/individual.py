"""Individuals and their evaluations: the plain data the strategies and evaluators exchange."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from evolution.evaluation.fitness import Outcome
from sim.measure import Gait, Style


@dataclass
class Evaluation:
    """The record of one simulated episode (§7.1.4): what every evaluation stores."""

    fitness: float
    outcome: Outcome
    steps: int
    wall_seconds: float
    prev_best: float | None = None  # the comparative early-out's reference, for exact replays
    frames: np.ndarray | None = field(default=None, repr=False)  # (F, S, 7) float32 poses, for the scene
    frame_dt: float = 0.0
    positions: np.ndarray | None = field(default=None, repr=False)  # (F, n) recorded generalised coordinates
    upright_s: float = 0.0  # s before the head first dropped below 75 % (sim.measure)
    forward_m: float = 0.0  # m the centre of mass moved forward while upright
    gait: Gait | None = None  # touchdowns, cadence, stride, airborne fraction; None without feet
    trajectory_hash: str | None = None  # of ``positions`` (sim.trajectory), kept when they are dropped
    style: Style | None = None  # how it moved (sim.measure); None: not measured (failed, stored before)
    pushes: tuple[tuple[float, float, float], ...] = ()  # the training pushes it ran with (time s, dv m/s, degrees)

    def to_dict(self) -> dict:
        return {
            "fitness": self.fitness,
            "outcome": self.outcome.value,
            "steps": self.steps,
            "wall_seconds": self.wall_seconds,
            "prev_best": self.prev_best,
            **self.metrics(),
            "style": None if self.style is None else self.style.to_dict(),
        }

    def metrics(self) -> dict:
        """The measurements as plain JSON data: ``upright_s``, ``forward_m``, ``gait``, and
        ``pushes`` when the episode had training pushes (what a replay must apply again)."""
        out = {"upright_s": self.upright_s, "forward_m": self.forward_m,
               "gait": None if self.gait is None else self.gait.to_dict()}
        return out | ({"pushes": [list(p) for p in self.pushes]} if self.pushes else {})


@dataclass(eq=False)
class Individual:
    """A genome (the flat vector of network weights, the thesis' "opinions", §6.2) and,
    once simulated, its evaluation. ``origin`` says how it came to be: initial, elite,
    human-elite, carried, random, child, member, picked."""

    genome: np.ndarray
    evaluation: Evaluation | None = None
    origin: str = "initial"
    parents: tuple[str, ...] = ()  # genome keys of the parents breeding used, dominant first (lineage)

    @property
    def fitness(self) -> float:
        return self.evaluation.fitness if self.evaluation is not None else float("-inf")

    @property
    def key(self) -> str:
        """Content hash of the genome: equal genomes are the same individual."""
        k = self.__dict__.get("_key")
        if k is None:
            k = hashlib.blake2b(np.ascontiguousarray(self.genome).tobytes(), digest_size=12).hexdigest()
            self.__dict__["_key"] = k
        return k

    def copy_as(self, origin: str) -> "Individual":
        """The same genome and evaluation under a new origin (carried over unchanged)."""
        return Individual(self.genome, self.evaluation, origin, (self.key,))
