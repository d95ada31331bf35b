"""Run orchestration: the generation loop between the strategy, an evaluator and the store.

A run is created from a :class:`~app.runs.config.RunConfig` (``Store.create_run``) and then
driven by a :class:`Runner`, which can start from scratch or resume from the store's last
complete generation (RNG state included, so the resumed run produces exactly the
statistics of an uninterrupted one).
Per generation::

    the strategy breeds or asks the generation (evolution.strategies.factory: family model, GA or
    CMA-ES; human marks applied) → its ask/tell rounds on the evaluator → statistics
    (app.runs.generation, shared with a fork's first population) → one atomic commit (stats, heads, elite trajectory, checkpoint = the strategy's state)

The runner is thread-safe for the lab: controls (pause, resume, step, stop, marks, mode)
may be called from other threads while :meth:`Runner.run` loops in its own. One runner runs
at most one loop: a second :meth:`Runner.run` while one is going raises
:class:`~app.runs.errors.AlreadyRunning`. The loop's decision to end and the controls that
ask for more generations (:meth:`Runner.step`, :meth:`Runner.resume`) take the same lock,
so a control either reaches the running loop (its return value says so) or finds it ended.
Status changes are reported once each (``RunListener.on_status``), not on every poll.
"""

from __future__ import annotations

import os
import sqlite3
import threading
import time

import numpy as np

from evolution.strategies.marks import ACTIONS, MARKS, STANDING, Marks
from evolution.strategies.preference import (PULL_GENERATIONS, Said, Taste, apply_said, features, informative_pair,
                                             steer, taste_pull)
from evolution.evaluation.episode import EpisodeEvaluator
from evolution.evaluation.protocol import Cancelled, Evaluator
from evolution.strategies.family import Generation
from evolution.genome import GenomeSpace
from evolution.individual import Evaluation, Individual
from evolution.strategies.factory import make_strategy

from .config import MODES
from .errors import AlreadyRunning, NoPicks, RunBusy, StoreWriteError
from .generation import evaluate_generation, generation_pushes, stored_lineage
from .records import GenerationStats, Marked  # Marked: re-exported, the runner's answer to a mark
from .store import Store


DEFAULT_STEER_WEIGHT = 0.5
"""How much the taste model weighs against fitness when a person has said something (0 =
fitness alone, 1 = the model alone; docs/design.md §10); a run's own weight is in its checkpoint."""
_RUNNER_KEYS = ("prev_best", "mode", "taste", "steer_weight")  # the checkpoint's keys beside the strategy's


class RunListener:
    """Callbacks of a running run (all optional; called from the runner's thread)."""

    def on_progress(self, generation: int, done: int, total: int, elapsed: float) -> None: ...

    def on_generation(self, generation: int, stats: GenerationStats, heads: list[Individual]) -> None: ...

    def on_status(self, status: str) -> None: ...


def _pid_alive(pid: int | None) -> bool:
    if not pid or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Runner:
    def __init__(self, store: Store, run_id: int, evaluator: Evaluator, listener: RunListener | None = None):
        rec = store.get_run(run_id)
        if rec is None:
            raise KeyError(f"no run {run_id}")
        if rec.status == "running" and _pid_alive(rec.owner_pid):
            raise RunBusy(f"run {run_id} is being run by process {rec.owner_pid}")
        self.store = store
        self.run_id = run_id
        self.config = rec.config
        self.settings = self.config.evolution
        self.evaluator = evaluator
        self.listener = listener or RunListener()
        self._local = EpisodeEvaluator(self.config.eval_context())
        self.genome_length = self._local.genome_length
        self.strategy = make_strategy(self.settings, GenomeSpace.of(self._local.controller, self.settings))
        self.target = rec.generations_target
        self._lock = threading.RLock()
        self._paused = threading.Event()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._step_budget = 0
        self._running = False
        self.status = "idle"
        self.progress = (0, 0)  # evaluations done / expected in the generation in flight
        self.in_flight: int | None = None  # the generation bred and being evaluated, if any
        self.last_stats: GenerationStats | None = None
        self.null_fitness = rec.null_fitness
        self.null_evaluation = None
        self.pushes: tuple = ()  # the training pushes of the generation bred last (README "Walking")
        self._load()

    # ---- state ----------------------------------------------------------------------
    def _load(self) -> None:
        cp = self.store.checkpoint(self.run_id)
        self.mode = "fitness"
        self.taste = Taste()
        self.steer_weight = DEFAULT_STEER_WEIGHT
        if cp is None:
            self.state = self.strategy.init(self.config.seed)
            self.next_generation = 0
            self.heads: list[Individual] | None = None
            self.prev_best: float | None = None
        else:
            g, state = cp
            self.next_generation = g + 1
            self.heads = self.store.head_individuals(self.run_id, g)
            self.state = {k: v for k, v in state.items() if k not in _RUNNER_KEYS}
            self.prev_best = state["prev_best"]
            self.mode = state.get("mode", "fitness")
            self.taste = Taste.from_dict(state.get("taste"))
            self.steer_weight = float(state.get("steer_weight", DEFAULT_STEER_WEIGHT))
            gens = self.store.generations(self.run_id)
            self.last_stats = gens[-1] if gens else None
        self.marks = Marks()
        self._pending_actions: list[int] = []
        self._last_action: dict[tuple[int, int], tuple[str, int]] = {}  # pending: (gen, index) → (action, id)
        self._said: list[Said] = []  # pending statements for the taste model, in order
        self._pending_prefs: list[int] = []
        self._applied_prefs: list[int] = []  # taken by the generation in flight
        self._last_pref: dict[tuple[int, int, int], tuple[str, int]] = {}  # pending: (gen, lo, hi) → (answer, id)
        events = [(a.id, 0, a) for a in self.store.actions(self.run_id) if a.applied_generation is None]
        events += [(p.id, 1, p) for p in self.store.preferences(self.run_id) if p.applied_generation is None]
        for _, kind, e in sorted(events, key=lambda t: (t[2].created, t[1], t[0])):
            if kind == 0:
                self._apply_action(e.generation, e.index, e.action, e.id)
            else:
                self._apply_preference(e.generation, e.better, e.worse, e.same, e.id)

    def _individual(self, generation: int, index: int) -> Individual:
        if self.heads is not None and generation == self.next_generation - 1:
            if not 0 <= index < len(self.heads):
                raise IndexError(f"generation {generation} has no individual {index}")
            return self.heads[index]
        inds = self.store.head_individuals(self.run_id, generation)
        if not inds:
            raise IndexError(f"generation {generation} is not complete")
        if not 0 <= index < len(inds):
            raise IndexError(f"generation {generation} has no individual {index}")
        return inds[index]

    def _apply_action(self, generation: int, index: int, action: str, action_id: int) -> None:
        self.marks.apply(action, self._individual(generation, index))
        self._pending_actions.append(action_id)
        self._last_action[(generation, index)] = (action, action_id)
        if action in ("favour", "clear") + STANDING:
            self._said.append(Said(action, generation, index))

    def _apply_preference(self, generation: int, better: int, worse: int, same: bool, pref_id: int) -> None:
        self._individual(generation, better), self._individual(generation, worse)  # IndexError if not there
        self._pending_prefs.append(pref_id)
        self._said.append(Said("same" if same else "better", generation, better, worse))
        answer = "same" if same else f"{better}>{worse}"
        self._last_pref[(generation, min(better, worse), max(better, worse))] = (answer, pref_id)

    def _heads_of(self, generation: int) -> list[Individual]:
        if self.heads is not None and generation == self.next_generation - 1:
            return self.heads
        return self.store.head_individuals(self.run_id, generation, frames=False)

    def _taste_now(self) -> Taste:
        """The run's taste with the statements still pending (the next breeding's)."""
        taste = self.taste.copy()
        apply_said(taste, self._said, self._heads_of)
        return taste

    @property
    def applies_at(self) -> int:
        """The generation whose breeding takes a mark made now: the next one, unless it has
        already been bred (it is in flight), then the one after."""
        with self._lock:
            return self.next_generation + (1 if self.in_flight is not None else 0)

    def mark(self, generation: int, index: int, action: str) -> Marked:
        """A human action on an individual of a completed generation; stored, and applied
        when the next generation is bred (docs/design.md §7). Idempotent: the action that is already
        the pending one of that individual and generation is not stored again."""
        if action not in ACTIONS:
            raise ValueError(f"unknown action {action!r}; choose one of {', '.join(ACTIONS)}")
        with self._lock:
            ind = self._individual(generation, index)
            last = self._last_action.get((generation, index))
            if last is not None and last[0] == action:
                return Marked(last[1], False, self.applies_at)
            if (last is None and action == "clear" and self.marks.mark_of(ind) is None
                    and f"{generation}-{index}" not in self.taste.directions):
                return Marked(None, False, self.applies_at)  # nothing to clear
            aid = self.store.add_action(self.run_id, generation, index, action)
            self._apply_action(generation, index, action, aid)
            return Marked(aid, True, self.applies_at)

    def prefer(self, generation: int, better: int, worse: int, same: bool = False) -> Marked:
        """A pairwise answer ("A or B") on two individuals of a completed generation: stored, and
        taken by the taste model at the next breeding. The answer already pending for that pair
        is not stored again."""
        if better == worse:
            raise ValueError("a pairwise answer compares two different individuals")
        with self._lock:
            self._individual(generation, better), self._individual(generation, worse)
            answer = "same" if same else f"{better}>{worse}"
            last = self._last_pref.get((generation, min(better, worse), max(better, worse)))
            if last is not None and last[0] == answer:
                return Marked(last[1], False, self.applies_at)
            pid = self.store.add_preference(self.run_id, generation, better, worse, same)
            self._apply_preference(generation, better, worse, same, pid)
            return Marked(pid, True, self.applies_at)

    def next_pair(self) -> tuple[int, int, int] | None:
        """An informative "A or B" question on the last completed generation: (generation, a, b)."""
        with self._lock:
            if self.heads is None:
                return None
            z, eligible = features(self.heads)
            pair = informative_pair(z, np.array([h.fitness for h in self.heads]), eligible, self._taste_now().beta())
            return None if pair is None else (self.next_generation - 1, *pair)

    def standing(self) -> list[str]:
        """The standing preferences ("G-I" of *more/less like this*) the next breeding keeps."""
        with self._lock:
            return sorted(self._taste_now().directions)

    def set_steer_weight(self, weight: float) -> None:
        """The taste model's weight against fitness (0 … 1), from the next breeding on."""
        if not (isinstance(weight, (int, float)) and 0.0 <= float(weight) <= 1.0):
            raise ValueError(f"the steering weight is a number from 0 (fitness only) to 1 (preferences only),"
                             f" found {weight!r}")
        with self._lock:
            self.steer_weight = float(weight)

    def needs_picks(self) -> bool:
        """In aesthetic mode, breeding the next generation needs a favoured or elite pick."""
        with self._lock:
            return self.mode == "aesthetic" and self.heads is not None and not (self.marks.favour or self.marks.elite)

    def key_of(self, generation: int, index: int) -> str:
        """The genome key of individual ``index`` of a completed generation (IndexError if none)."""
        with self._lock:
            return self._individual(generation, index).key

    def pending_marks(self) -> dict[str, str]:
        """The marks waiting for the next breeding, by genome key (marks name individuals)."""
        with self._lock:
            return {i.key: name for name in MARKS for i in getattr(self.marks, name)}

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
        with self._lock:
            self.mode = mode

    # ---- controls -----------------------------------------------------------------
    def pause(self) -> None:
        self._paused.set()

    def resume(self) -> bool:
        """Unpause. True if the running loop goes on; False if no loop runs (start one)."""
        with self._lock:
            self._paused.clear()
            self._wake.set()
            return self._running

    def step(self) -> bool:
        """One more generation (also while paused or at the target; in aesthetic mode: breed
        from the picks). True if the running loop will run it; False if no loop runs."""
        with self._lock:
            self._step_budget += 1
            self._wake.set()
            return self._running

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()

    @property
    def paused(self) -> bool:
        return self._paused.is_set()

    @property
    def running(self) -> bool:
        """A generation loop is running (it has not decided to end)."""
        with self._lock:
            return self._running

    @property
    def finished(self) -> bool:
        return self.next_generation >= self.target

    # ---- the loop -------------------------------------------------------------------
    def _set_status(self, status: str) -> None:
        if status != self.status:
            self.status = status
            self.listener.on_status(status)

    def _go_on(self) -> bool:
        """The loop's decision to run another generation, taken under the controls' lock;
        a step asked for at the target extends the target by one (a step always runs one)."""
        with self._lock:
            if not self._stop.is_set() and self.next_generation >= self.target and self._step_budget > 0:
                self.target = self.next_generation + 1
                self.store.set_target(self.run_id, self.target)
            if self._stop.is_set() or self.next_generation >= self.target:
                self._running = False
                return False
            return True

    def ensure_null_fitness(self, given: Evaluation | None = None) -> float:
        """The null-AI's fitness (§8); ``given``: its evaluation already simulated (a probe's)."""
        if self.null_fitness is None or self.null_evaluation is None:
            ev = given if given is not None else self._local.null_fitness()
            self.null_evaluation = ev
            if self.null_fitness is None:
                self.null_fitness = ev.fitness
                self.store.set_null_fitness(self.run_id, ev.fitness)
        return self.null_fitness

    def _may_proceed(self) -> bool:
        """Block while paused (or waiting for picks in aesthetic mode) unless a step was asked."""
        while not self._stop.is_set():
            with self._lock:
                waiting = self._paused.is_set() or (self.mode == "aesthetic" and self.heads is not None)
                if not waiting:
                    self._step_budget = max(0, self._step_budget - 1)
                    return True
                if self._step_budget > 0:
                    self._step_budget -= 1
                    return True
            self._set_status("paused" if self._paused.is_set() else "waiting for picks")
            self._wake.wait(0.5)
            self._wake.clear()
        return False

    def run(self, generations: int | None = None) -> str:
        """Loop until the target number of generations (``generations`` more if given) or
        :meth:`stop`. Returns the final status. Refuses to start a second loop."""
        with self._lock:
            if self._running:
                raise AlreadyRunning(f"run {self.run_id}: its generation loop is already running")
            self._running = True
            if generations is not None:
                self.target = self.next_generation + generations
                self.store.set_target(self.run_id, self.target)
        try:
            self.store.set_status(self.run_id, "running", os.getpid())
            self._set_status("running")
            self.ensure_null_fitness()
            while self._go_on():
                if not self._may_proceed():
                    break
                self._set_status("running")
                try:
                    self.run_generation()
                except Cancelled:
                    break
        finally:
            with self._lock:
                self._running = False
            final = "finished" if self.next_generation >= self.target else ("paused" if self.paused else "stopped")
            try:
                self.store.set_status(self.run_id, final, None)
            except sqlite3.OperationalError:  # the disk is full: a resume finds the run "running", dead owner
                pass
            self._set_status(final)
        return final

    def _breed(self) -> tuple[Generation, dict, list[int], str]:
        """The next generation from the strategy (marks and the taste model applied), its state
        after it (the taste's included) and the mode it was bred with; from here on it is in
        flight (marks and answers given now wait for the next)."""
        with self._lock:
            applied = list(self._pending_actions) if self.heads is not None else []
            mode = self.mode
            taste = self.taste
            if self.heads is not None:
                taste = self._taste_now()
                keyed = {h.key for h in self.heads}
                outsiders = [[i] for i in self.marks.favour + self.marks.elite if i.key not in keyed]
                self.marks.steer = steer([self.heads] + outsiders, taste, self.steer_weight)
                if taste and self.strategy.takes_pull:
                    recent = [self.heads] + [self._heads_of(g) for g in range(self.next_generation - 2,
                                                                               max(self.next_generation - PULL_GENERATIONS - 1, -1), -1)]
                    best = max((s.best for s in self.store.generations(self.run_id)), default=None)
                    self.marks.pull = taste_pull(recent, taste, self.steer_weight, best=best)
            self.pushes = generation_pushes(self.config, self.state)  # before breeding: marks do not change them
            gen, state = self.strategy.generation(self.state, self.heads, self.marks, mode)
            state = {**state, "taste": taste.to_dict(), "steer_weight": self.steer_weight}
            if self.heads is not None:
                self.marks = Marks()
                self._pending_actions = []
                self._last_action = {}
                self._said = []
                self._applied_prefs = self._pending_prefs
                self._pending_prefs = []
                self._last_pref = {}
            self.in_flight = self.next_generation
            return gen, state, applied, mode

    def run_generation(self) -> GenerationStats | None:
        g = self.next_generation
        t0 = time.perf_counter()
        try:
            gen, state, applied, mode = self._breed()
        except NoPicks:  # aesthetic mode, the picks cleared since the step: wait for picks (no pause)
            self._set_status("waiting for picks")
            return None
        try:
            return self._evaluate(g, t0, gen, state, applied, mode)
        finally:
            with self._lock:
                self.in_flight = None

    def _evaluate(self, g: int, t0: float, gen: Generation, state: dict, applied: list[int],
                  mode: str) -> GenerationStats:
        starts = list(gen.heads)  # the families' start individuals, as bred (lineage)

        def progress(done: int, expected: int, tell: bool = True) -> None:
            self.progress = (done, expected)
            if tell:  # not at a round's start
                self.listener.on_progress(g, done, expected, time.perf_counter() - t0)

        heads, record, elite = evaluate_generation(
            gen, self.evaluator, self._local, g, t0=t0, prev_best=self.prev_best if g > 0 else None,
            null_fitness=self.null_fitness, mode=mode, on_round=lambda d, e: progress(d, e, False),
            on_progress=progress, cancel=self._stop.is_set, pushes=self.pushes)
        checkpoint = {**state, "prev_best": record.best, "mode": self.mode}
        try:
            self.store.commit_generation(self.run_id, record, heads, elite, checkpoint, applied,
                                         stored_lineage(self.store, self.run_id, g, self.heads, starts, gen),
                                         self._applied_prefs)
        except sqlite3.OperationalError as e:  # disk full, read-only: rolled back, nothing half-stored
            raise StoreWriteError(f"run {self.run_id} stopped: cannot store generation {g} ({e}); the"
                                  f" {g} completed generations are safe: free some space, then resume") from None
        with self._lock:
            self.state = {k: v for k, v in state.items() if k not in _RUNNER_KEYS}
            self.taste = Taste.from_dict(state["taste"])
            self._applied_prefs = []
            self.heads = heads
            self.prev_best = record.best
            self.next_generation = g + 1
            self.in_flight = None
            self.last_stats = record
        self.listener.on_generation(g, record, heads)
        return record
