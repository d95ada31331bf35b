"""What the store gives back: frozen records, one declaration per shape.

The lab returns these unchanged (or composes them into its views) and the HTTP API's
response schemas are derived from them, so each shape is written down once, here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import NamedTuple

import numpy as np

from .config import RunConfig

UNFINISHED = ("running", "paused", "stopped", "created")


@dataclass(frozen=True)
class RunSummary:
    """One line of the run list."""

    id: int
    status: str
    generations_done: int
    generations_target: int
    body: str
    variant: str
    preset: str
    seed: int
    created: float
    updated: float
    parent_run: int | None
    null_fitness: float | None
    parent_generation: int | None = None  # a fork: the parent's generation it started from

    @property
    def unfinished(self) -> bool:
        return self.status in UNFINISHED and self.generations_done < self.generations_target


@dataclass(frozen=True)
class RunRecord:
    """A stored run: its configuration and its bookkeeping."""

    id: int
    created: float
    updated: float
    status: str
    config: RunConfig
    code_version: str
    generations_target: int
    generations_done: int
    null_fitness: float | None
    parent_run: int | None
    owner_pid: int | None
    parent_generation: int | None = None  # a fork: the parent's generation it started from
    fork: dict | None = None  # a fork: what it kept (app.runs.fork.Forked.summary)
    platform: dict | None = None  # what it was created on (app.runs.version.platform_fingerprint)


@dataclass(frozen=True)
class GenerationStats:
    """The statistics of one completed generation (docs/design.md §8; Fig. 14a–d).

    The walking fields (``best_upright_s`` …, ``elite_gait``) and the style (``elite_style``,
    ``upright_style``: per key the mean over the heads that did not fall, ``sim.measure``)
    are optional: None for runs that did not measure them."""

    generation: int
    best: float
    mean: float
    median: float
    dropped: float
    rejected: float
    learned_by_mimicking: float
    evaluations: int
    seconds: float
    elite_index: int
    failed: float = 0.0
    null_fitness: float | None = None
    prev_best: float | None = None
    mode: str = "fitness"
    head_changes: int | None = None
    best_upright_s: float | None = None
    best_forward_m: float | None = None
    elite_upright_s: float | None = None
    elite_forward_m: float | None = None
    elite_gait: dict | None = None
    elite_style: dict | None = None
    upright_style: dict | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "GenerationStats":
        """From a stored record: keys this version does not know (a newer store) are left out."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


@dataclass(frozen=True)
class HeadRecord:
    """A family head of a stored generation and its evaluation (§7.1.4)."""

    index: int
    origin: str
    genome_key: str
    fitness: float
    outcome: str
    steps: int
    wall_seconds: float
    prev_best: float | None
    genome: np.ndarray | None = None  # float64, when asked for
    metrics: dict | None = None  # upright_s, forward_m, gait (None: stored before they were measured)
    lineage: dict | None = None  # evolution.lineage.Origin as a dict (None: not recorded)
    style: dict | None = None  # sim.measure.Style as a dict (None: stored before it was measured, or failed)


@dataclass(frozen=True)
class ActionRecord:
    """A human action on an individual (docs/design.md §7), as stored with the run."""

    id: int
    generation: int
    index: int
    action: str
    created: float
    applied_generation: int | None


@dataclass(frozen=True)
class PreferenceRecord:
    """A pairwise answer on two individuals of one generation (docs/design.md §10), as stored."""

    id: int
    generation: int
    better: int
    worse: int
    same: bool
    created: float
    applied_generation: int | None


@dataclass(frozen=True)
class Trajectory:
    """A recorded replay: poses (F, S, 7) every ``frame_dt`` seconds of individual ``index``;
    ``hash``: of the generalised coordinates they were drawn from (drift checks), with the
    ``platform`` that stored them (None: stored before either was kept)."""

    index: int
    frame_dt: float
    frames: np.ndarray
    hash: str | None = None
    platform: dict | None = None


class Marked(NamedTuple):
    """What a human action did (``Runner.mark``, ``Runner.prefer``): its stored id (the earlier
    one when it repeated a pending action, then ``recorded`` is False) and the generation
    whose breeding applies it."""

    action_id: int | None
    recorded: bool
    applies_at: int
