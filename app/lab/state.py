"""What every part of the lab shares: its options, its locks and the current run.

One :class:`LabState` per :class:`~app.lab.Lab`, handed to each of its parts (lifecycle,
controls, queries, replays, forks). Its locks:

- ``lifecycle`` (re-entrant) serialises everything that starts, stops or replaces a loop
  and the controls that act on the current runner;
- ``forking``: one fork at a time (its first population is made outside ``lifecycle``);
- ``lock`` guards ``current``, ``live`` and ``error``, held only for a read or a write;
- ``status_lock`` orders the status events (:func:`app.lab.status.push_status`).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Callable

from evolution.evaluation.protocol import Evaluator
from sim.body import Body

from ..runs.config import RunConfig
from ..runs.probe import DEFAULT_TIMEOUT
from ..runs.runner import Runner
from ..runs.store import Store
from .errors import Starting
from .events import EventBus
from .views import LiveGeneration, RunSnapshot


@dataclass(frozen=True)
class LabOptions:
    """How ``evolab serve`` set the lab up: the default run, the evaluator."""

    body_name: str = "humanoid"
    body_text: str = ""
    preset: str = "interactive"
    variant: str = "sin"
    seed: int = 0
    workers: int | None = None
    backend: str = "process"
    ray_address: str | None = None
    new_run: bool = False
    start_paused: bool = False
    probe_timeout: float = DEFAULT_TIMEOUT  # s for a new body's null-AI episode (validation = what runs)
    terrain: str | None = None  # the ground of a new run (sim.terrain); None: the preset's


@dataclass(frozen=True)
class Current:
    """The current run: its runner, evaluator and thread, published as one under ``lock``."""

    run_id: int
    runner: Runner
    evaluator: Evaluator
    body: Body
    parent_run: int | None
    thread: threading.Thread


@dataclass(eq=False)
class LabState:
    """The lab's shared state (one per lab; its parts hold it, nothing else does)."""

    store: Store
    options: LabOptions
    make_evaluator: Callable[..., Evaluator]
    events: EventBus = field(default_factory=EventBus)
    lifecycle: threading.RLock = field(default_factory=threading.RLock)
    forking: threading.Lock = field(default_factory=threading.Lock)
    lock: threading.Lock = field(default_factory=threading.Lock)
    status_lock: threading.Lock = field(default_factory=threading.Lock)
    current: Current | None = None
    live: LiveGeneration | None = None
    error: str | None = None
    last_status: RunSnapshot | None = None  # the last status line pushed
    shut: bool = False  # shutdown() began: a fork made meanwhile is stored, not started

    def require(self) -> Current:
        """The current run, or :class:`Starting` before the first one."""
        cur = self.current
        if cur is None:
            raise Starting("the lab is starting; try again in a moment")
        return cur

    def new_evaluator(self, cfg: RunConfig) -> Evaluator:
        """An evaluator for ``cfg`` on the options' backend and workers."""
        o = self.options
        return self.make_evaluator(o.backend, cfg.eval_context(), o.workers, o.ray_address)
