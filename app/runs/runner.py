"""Run orchestration: the generation loop between the strategy, an evaluator and the store.

A run is created from a :class:`RunConfig` and then driven by a :class:`Runner`, which
can start from scratch or resume from the store's last complete generation (RNG state
included, so the resumed run produces exactly the statistics of an uninterrupted one).
Per generation::

    the strategy breeds or asks the generation (evolution.strategy: family model, GA or
    CMA-ES; human marks applied) → its ask/tell rounds on the evaluator → statistics →
    one atomic commit (stats, heads, elite trajectory, checkpoint = the strategy's state)

The runner is thread-safe for the lab: controls (pause, resume, step, stop, marks, mode)
may be called from other threads while :meth:`Runner.run` loops in its own.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from evolution.breeding import Marks
from evolution.evaluate import EpisodeEvaluator, EvalContext
from evolution.evaluation.protocol import Cancelled, Evaluator
from evolution.family import Generation
from evolution.fitness import FitnessRule
from evolution.individual import Individual
from evolution.settings import FITNESSES, VARIANTS, ControllerSettings, EvolutionSettings, default_fitness, preset
from evolution.genome import GenomeSpace
from evolution.strategy import make_strategy
from sim.parser import parse_body
from sim.settings import PhysicsSettings

from .store import Store
from .version import code_version

ACTIONS = ("favour", "elite", "veto", "clear")
MODES = ("fitness", "aesthetic")


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines a run (and is stored with it)."""

    body_name: str
    body_text: str
    variant: str = "sin"
    preset: str = "interactive"
    seed: int = 0
    evolution: EvolutionSettings = field(default_factory=EvolutionSettings)
    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    fitness: FitnessRule = field(default_factory=FitnessRule)
    record_every: int = 2

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; choose one of {', '.join(VARIANTS)}")
        parse_body(self.body_text, self.body_name)  # raises BodyFileError with line:column

    @classmethod
    def from_preset(cls, body_name: str, body_text: str, preset_name: str = "interactive", variant: str | None = None,
                    seed: int = 0, generations: int | None = None, model: str | None = None,
                    fitness: str | None = None, init_sigma: float | None = None) -> "RunConfig":
        """A run of a preset; ``None`` takes the preset's own choice (variant: else "sin";
        model: the preset's; fitness: else the variant's default: §7.1.4 for the thesis'
        variants, walking for cpg and hybrid)."""
        p = preset(preset_name)
        variant = variant or p.variant or "sin"
        evo = p.evolution if model is None else p.evolution.with_model(model)
        if generations is not None:
            evo = replace(evo, generations=generations)
        if init_sigma is not None:
            evo = replace(evo, init_sigma=init_sigma)
        kind = fitness or p.fitness or default_fitness(variant)
        if kind not in FITNESSES:
            raise ValueError(f"unknown fitness {kind!r}; choose one of {', '.join(FITNESSES)}")
        physics = PhysicsSettings(**p.physics_overrides())
        return cls(body_name, body_text, variant, preset_name, seed, evo, physics, fitness=FitnessRule(kind=kind))

    def eval_context(self) -> EvalContext:
        return EvalContext(self.body_text, self.body_name, self.variant, self.physics, self.controller,
                           self.fitness, self.record_every)

    def settings_dict(self) -> dict:
        return {
            "evolution": self.evolution.to_dict(),
            "physics": self.physics.to_dict(),
            "controller": asdict(self.controller),
            "fitness": asdict(self.fitness),
            "record_every": self.record_every,
        }

    @classmethod
    def from_record(cls, rec) -> "RunConfig":
        s = rec.settings
        return cls(
            body_name=rec.body_name,
            body_text=rec.body_text,
            variant=rec.variant,
            preset=rec.preset,
            seed=rec.seed,
            evolution=EvolutionSettings.from_dict(s["evolution"]),
            physics=PhysicsSettings.from_dict(s["physics"]),
            controller=ControllerSettings(**s["controller"]),
            fitness=FitnessRule(**s["fitness"]),
            record_every=s.get("record_every", 2),
        )


def create_run(store: Store, config: RunConfig, parent_run: int | None = None) -> int:
    return store.create_run(
        body_name=config.body_name,
        body_text=config.body_text,
        variant=config.variant,
        preset=config.preset,
        seed=config.seed,
        settings=config.settings_dict(),
        code_version=code_version(),
        generations_target=config.evolution.generations,
        parent_run=parent_run,
    )


class RunListener:
    """Callbacks of a running run (all optional; called from the runner's thread)."""

    def on_progress(self, generation: int, done: int, total: int, elapsed: float) -> None: ...

    def on_generation(self, generation: int, stats: dict, heads: list[Individual]) -> None: ...

    def on_status(self, status: str) -> None: ...


class RunBusy(RuntimeError):
    """Another live process owns this run."""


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
        self.config = RunConfig.from_record(rec)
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
        self.status = "idle"
        self.progress = (0, 0)  # evaluations done / expected in the generation in flight
        self.last_stats: dict | None = None
        self.null_fitness = rec.null_fitness
        self.null_evaluation = None
        self._load()

    # ---- state ----------------------------------------------------------------------
    def _load(self) -> None:
        cp = self.store.checkpoint(self.run_id)
        self.mode = "fitness"
        if cp is None:
            self.next_generation = 0
            self.heads: list[Individual] | None = None
            self.prev_best: float | None = None
            self.state = self.strategy.init(self.config.seed)
        else:
            g, state = cp
            self.next_generation = g + 1
            self.heads = self.store.head_individuals(self.run_id, g)
            self.state = {k: v for k, v in state.items() if k not in ("prev_best", "mode")}
            self.prev_best = state["prev_best"]
            self.mode = state.get("mode", "fitness")
            gens = self.store.generations(self.run_id)
            self.last_stats = gens[-1] if gens else None
        self.marks = Marks()
        self._pending_actions: list[int] = []
        for a in self.store.actions(self.run_id):
            if a["applied_generation"] is None:
                self._apply_action(a["generation"], a["index"], a["action"], a["id"])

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

    def mark(self, generation: int, index: int, action: str) -> int:
        """A human action on an individual of a completed generation; stored, and applied
        when the next generation is bred (SPEC §7). Returns the action's id."""
        if action not in ACTIONS:
            raise ValueError(f"unknown action {action!r}; choose one of {', '.join(ACTIONS)}")
        with self._lock:
            ind = self._individual(generation, index)
            aid = self.store.add_action(self.run_id, generation, index, action)
            self.marks.apply(action, ind)
            self._pending_actions.append(aid)
            return aid

    def mark_of(self, generation: int, index: int) -> str | None:
        with self._lock:
            try:
                return self.marks.mark_of(self._individual(generation, index))
            except IndexError:
                return None

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; choose fitness or aesthetic")
        with self._lock:
            self.mode = mode

    # ---- controls -----------------------------------------------------------------
    def pause(self) -> None:
        self._paused.set()

    def resume(self) -> None:
        self._paused.clear()
        self._wake.set()

    def step(self) -> None:
        """Run one generation (also while paused; in aesthetic mode: breed from the picks)."""
        with self._lock:
            self._step_budget += 1
        self._wake.set()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()

    @property
    def paused(self) -> bool:
        return self._paused.is_set()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    # ---- the loop -------------------------------------------------------------------
    def _set_status(self, status: str) -> None:
        self.status = status
        self.listener.on_status(status)

    def ensure_null_fitness(self) -> float:
        if self.null_fitness is None or self.null_evaluation is None:
            ev = self._local.null_fitness()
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
        :meth:`stop`. Returns the final status."""
        if generations is not None:
            self.target = self.next_generation + generations
            self.store.set_target(self.run_id, self.target)
        self.store.set_status(self.run_id, "running", os.getpid())
        self._set_status("running")
        self.ensure_null_fitness()
        try:
            while self.next_generation < self.target and not self._stop.is_set():
                if not self._may_proceed():
                    break
                self._set_status("running")
                try:
                    self.run_generation()
                except Cancelled:
                    break
        finally:
            final = "finished" if self.next_generation >= self.target else ("paused" if self.paused else "stopped")
            self.store.set_status(self.run_id, final, None)
            self._set_status(final)
        return final

    def _breed(self) -> tuple[Generation, dict, list[int]]:
        """The next generation from the strategy (marks applied), and its state after it."""
        with self._lock:
            applied = list(self._pending_actions) if self.heads is not None else []
            gen, state = self.strategy.generation(self.state, self.heads, self.marks, self.mode)
            if self.heads is not None:
                self.marks = Marks()
                self._pending_actions = []
            return gen, state, applied

    def run_generation(self) -> dict:
        g = self.next_generation
        t0 = time.perf_counter()
        try:
            gen, state, applied = self._breed()
        except ValueError as e:  # aesthetic mode without picks: wait for them
            self._set_status(f"waiting: {e}")
            self._paused.set()
            return {}
        prev = self.prev_best if g > 0 else None
        families, members = len(gen.families), gen.members
        done_before = 0
        while not gen.done:
            batch = gen.ask()
            remaining = (gen.rounds - gen.round) * families * (members - 1)
            expected = done_before + len(batch) + remaining

            def progress(done, total, _base=done_before, _exp=expected):
                self.progress = (_base + done, _exp)
                self.listener.on_progress(g, _base + done, _exp, time.perf_counter() - t0)

            self.progress = (done_before, expected)
            evs = self.evaluator.evaluate([i.genome for i in batch], prev, True, progress, self._stop.is_set)
            gen.tell(evs)
            done_before += len(batch)
        heads = gen.heads
        for h in heads:  # drawable poses for the heads only (the scene, the elite's replay)
            self._local.attach_frames(h.evaluation)
            h.evaluation.positions = None
        stats = gen.stats()
        elite = int(np.argmax([h.fitness for h in heads]))
        stats.update(
            seconds=time.perf_counter() - t0,
            null_fitness=self.null_fitness,
            prev_best=prev,
            elite_index=elite,
            mode=self.mode,
            head_changes=sum(gen.head_changes),
        )
        checkpoint = {**state, "prev_best": stats["best"], "mode": self.mode}
        self.store.commit_generation(self.run_id, g, stats, heads, elite, checkpoint, applied)
        with self._lock:
            self.state = state
            self.heads = heads
            self.prev_best = stats["best"]
            self.next_generation = g + 1
            self.last_stats = {"generation": g, **stats}
        self.listener.on_generation(g, self.last_stats, heads)
        return self.last_stats
