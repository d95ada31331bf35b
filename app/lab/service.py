"""The lab: one process holding the current run, its evaluator and its generation loop.

The HTTP API (:mod:`app.web`) and the Viser viewer (:mod:`app.viewer`) both talk to a
:class:`Lab` and to nothing below it. Queries return frozen records
(:mod:`app.lab.views`) read from the store's read-only connection or taken under a short
lock, so they never wait for evaluation. Events (:mod:`app.lab.events`) reach the
listeners on the event bus's thread, never on the evolution thread.

Lifecycle: one lock serialises everything that starts, stops or replaces a loop — start,
restart (stop → create → start), resume and step (which may start a loop on a finished
run) — and the controls that act on the current runner. The runner, its evaluator and
its thread are published together (:class:`_Current`); a replaced run's loop is stopped
and joined, its evaluator closed (always), and the run marked ``stopped`` in the store,
so the next ``evolab serve`` resumes the run the user was last on.

Validation is what runs: a restart or a body edit is parsed (``FILE:LINE:COLUMN``), then
*probed* (:func:`app.runs.probe.probe`: world, controller and null-AI episode built and
simulated in a separate process with a time limit) before the current run is touched and
before the new run is stored; if anything fails the current run goes on and the caller
gets an :class:`InvalidRequest` with one line. The runner then takes the probe's null-AI
evaluation instead of simulating it again on a lab thread. A stored run that cannot be
resumed (its body no longer builds, its probe fails) is marked ``failed`` and skipped by
:meth:`Lab.start`, which says why in :attr:`Lab.skipped` and goes on to another.
"""

from __future__ import annotations

import sys
import threading
import traceback
from dataclasses import dataclass, replace
from typing import Callable

from evolution.evaluation.factory import make_evaluator
from evolution.evaluation.protocol import Evaluator
from evolution.evaluation.fitness import Outcome
from evolution.individual import Evaluation, Individual
from evolution.lineage import Origin, ancestor_tree
from evolution.settings import preset as evolution_preset
from sim.body import Body
from sim.parser import parse_body
from sim.settings import PhysicsSettings

from ..runs.bodies import BUNDLED_WALKER
from ..runs.config import RunConfig
from ..runs.errors import RunBusy, UserError
from ..runs.export import export_genome
from ..runs.fork import describe_fork, fork_config, fork_run
from ..runs.genome_file import GenomeFile, read_genome_file
from ..runs import probe as probes
from ..runs.probe import DEFAULT_TIMEOUT, ProbeFailed, ProbeResult, probe
from ..runs.records import GenerationStats
from ..runs.runner import Runner, RunListener
from ..runs.store import Store
from ..runs.version import code_version
from .body_input import parse_body_input
from .errors import Conflict, InvalidRequest, NotFound, Starting
from .events import EventBus, GenerationCompleted, Listener, MarksChanged, ProgressMoved, RunChanged, StatusChanged
from .views import (ActionRecord, BodyView, IndividualView, Replay, LiveGeneration, PairView, PreferenceRecord,
                    PreferenceResult, Progress, RunRow, RunSnapshot, RunSummary, SelectionResult, Trajectory)
from .views import AncestorReplay, Ancestors, ForkView, ReplaySource

REPLAY_TIMEOUT = 120.0  # s for a genome's replay and the null-AI's fall (a 10 s humanoid episode takes ~4 s)

STOP_TIMEOUT = 120.0  # s to wait for a replaced run's loop (the generation in flight is abandoned)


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


@dataclass(frozen=True)
class _Current:
    """The current run: published as one, under the lab's lock."""

    run_id: int
    runner: Runner
    evaluator: Evaluator
    body: Body
    parent_run: int | None
    thread: threading.Thread


class _Relay(RunListener):
    """The runner's callbacks (on its thread): publish, never wait."""

    def __init__(self, lab: "Lab", run_id: int):
        self.lab, self.run_id = lab, run_id

    def on_progress(self, generation, done, total, elapsed):
        self.lab._events.publish(ProgressMoved(self.run_id, generation, done, total, elapsed))

    def on_generation(self, generation, stats, heads):
        self.lab._on_generation(self.run_id, generation, stats, heads)

    def on_status(self, status):
        self.lab._push_status()


class Lab:
    def __init__(self, store: Store, options: LabOptions,
                 evaluator_factory: Callable[..., Evaluator] = make_evaluator):
        self._store = store
        self.options = options
        self._make_evaluator = evaluator_factory
        self._lifecycle = threading.RLock()
        self._forking = threading.Lock()  # one fork at a time (its first population is made unlocked)
        self._shut = False
        self._lock = threading.Lock()  # _current, _live, _error
        self._status_lock = threading.Lock()
        self._current: _Current | None = None
        self._live: LiveGeneration | None = None
        self._error: str | None = None
        self._last_status: RunSnapshot | None = None
        self._events = EventBus()
        self.version = code_version()
        self.skipped: list[str] = []  # one line per stored run start() could not resume
        self.resumed = False  # whether start() resumed a stored run (else it created one)

    # ---- listeners ------------------------------------------------------------------
    def subscribe(self, fn: Listener) -> None:
        """``fn(event)`` for every event (:mod:`app.lab.events`), on the event thread."""
        self._events.subscribe(fn)

    def flush_events(self, timeout: float = 30.0) -> bool:
        """Wait until every event so far has been delivered to the listeners."""
        return self._events.flush(timeout)

    # ---- lifecycle --------------------------------------------------------------------
    def start(self) -> int:
        """Resume the newest unfinished run, or start a new one on the options. A stored run
        that cannot be resumed is marked ``failed`` (one line in :attr:`skipped`) and the next
        one is tried; a new run on the options must pass its probe like any other."""
        with self._lifecycle:
            while not self.options.new_run:
                rec = self._store.newest_unfinished()
                if rec is None:
                    break
                try:
                    self._start_run(rec.id, paused=self.options.start_paused)
                    self.resumed = True
                    return rec.id
                except Conflict:  # another live process runs it
                    raise
                except Exception as e:
                    why = str(e).splitlines()[0] if str(e) else type(e).__name__
                    self.skipped.append(f"cannot resume run {rec.id}: {why}; marked failed")
                    self._store.set_status(rec.id, "failed", None)
            o = self.options
            body = parse_body_input(o.body_text, o.body_name)
            config = self._config(body, o.preset, o.variant, o.seed)
            checked = self._probe(config)
            run_id = self._store.create_run(config)
            self._start_run(run_id, paused=self.options.start_paused, checked=checked)
            return run_id

    def shutdown(self) -> None:
        """Stop cleanly: the generation in flight is abandoned (resume recomputes it exactly),
        everything completed is already committed."""
        with self._lifecycle:
            self._shut = True  # a fork making its first population meanwhile does not start it
            self._stop_current()
        self._events.close()

    def restart(self, body_text: str | None = None, body_name: str | None = None, preset: str | None = None,
                variant: str | None = None, seed: int | None = None, keep_population: bool = False) -> int:
        """A new run (the old one stays in the store, reachable, marked stopped); checked
        before anything stops, so a bad request leaves the current run running.
        ``keep_population``: the new run starts from the current run's latest generation,
        its genomes mapped onto the new body / variant (:meth:`fork`; :meth:`fork_message`
        says how many weights were carried), for a preset's worth of generations."""
        if keep_population:
            with self._lifecycle:
                cur = self._require()
                g = cur.runner.next_generation - 1
                if g < 0:
                    raise InvalidRequest(f"run {cur.run_id} has no complete generation to keep yet: start fresh")
                old = cur.runner.config
                try:
                    more = evolution_preset(preset or old.preset).evolution.generations
                except ValueError as e:
                    raise InvalidRequest(str(e)) from None
            return self.fork(cur.run_id, g, seed=seed, variant=variant, body_text=body_text,
                             body_name=body_name, preset=preset, generations=more).run_id
        with self._lifecycle:
            cur = self._current
            old = cur.runner.config if cur is not None else None
            name = body_name or (cur.body.name if cur else self.options.body_name)
            text = body_text if body_text is not None else (cur.body.source if cur else self.options.body_text)
            body = parse_body_input(text, name)
            config = self._config(body, preset or (old.preset if old else self.options.preset),
                                  variant or (old.variant if old else self.options.variant),
                                  seed if seed is not None else (old.seed if old else self.options.seed))
            checked = self._probe(config)  # before anything stops: a refusal leaves the run going
            self._stop_current()
            run_id = self._store.create_run(config, parent_run=cur.run_id if cur else None)
            try:
                self._start_run(run_id, checked=checked)
            except Exception as e:  # it probed fine but cannot start: give the user the old run back
                self._store.set_status(run_id, "failed", None)
                if cur is not None:
                    self._start_run(cur.run_id)
                raise InvalidRequest(f"the new run cannot start: {type(e).__name__}: {e}") from None
            return run_id

    def resume_run(self, run_id: int) -> int:
        """Make stored run ``run_id`` the current one (the run browser's *resume*): it goes on
        from its last completed generation (checkpoint and RNG state, like a restart of
        ``serve``), a finished run for another preset's worth of generations (as
        :meth:`resume`). Checked (parsed, probed) before the current run stops, which then
        stays in the store marked stopped; if the stored run cannot start after all, the
        previous one comes back. The current run itself: :meth:`resume`."""
        with self._lifecycle:
            rec = self._store.get_run(run_id)
            if rec is None:
                raise NotFound(f"no run {run_id}")
            cur = self._current
            if cur is not None and cur.run_id == run_id:
                self.resume()
                return run_id
            cfg = rec.config
            try:
                parse_body(cfg.body_text, cfg.body_name)
            except Exception as e:
                raise InvalidRequest(f"run {run_id} cannot resume: its body does not build: {e}") from None
            checked = self._probe(cfg)  # before anything stops: a refusal leaves the current run going
            self._stop_current()
            try:
                self._start_run(run_id, checked=checked, extend=True)
            except Exception as e:
                if cur is not None:
                    self._start_run(cur.run_id)
                if isinstance(e, Conflict):
                    raise
                raise InvalidRequest(f"run {run_id} cannot resume: {type(e).__name__}: {e}") from None
            return run_id

    def _probe(self, config: RunConfig) -> ProbeResult:
        """Simulate the run's null-AI in a separate process (time limit): InvalidRequest if it fails."""
        try:
            checked = probe(config.eval_context(), self.options.probe_timeout)
        except ProbeFailed as e:
            raise InvalidRequest(f"body {config.body_name}: {e}") from None
        if checked.null_evaluation.outcome == Outcome.FAILED:  # the physics blows up with the motors off
            raise InvalidRequest(f"body {config.body_name}: its null-AI episode blows up (the simulation diverges"
                                 " with every motor off); check its dimensions, joints and limits")
        return checked

    @staticmethod
    def _config(body: Body, preset: str, variant: str, seed: int) -> RunConfig:
        try:
            return RunConfig.from_preset(body.name, body.source, preset, variant, seed)
        except ValueError as e:  # an unknown preset or variant, a negative seed
            raise InvalidRequest(str(e)) from None

    def _start_run(self, run_id: int, paused: bool = False, checked: ProbeResult | None = None,
                   extend: bool = False, evaluator: Evaluator | None = None) -> None:
        """Build and start the run's loop (the caller holds the lifecycle lock); a stored run
        without ``checked`` is probed first (its null-AI then never runs on a lab thread);
        ``extend``: a finished run goes on for another preset's worth of generations;
        ``evaluator``: one already made for the run's settings, with ``checked`` (it is the run's now)."""
        rec = self._store.get_run(run_id)
        cfg = rec.config
        body = parse_body(cfg.body_text, cfg.body_name)
        if checked is None:
            checked = self._probe(cfg)
        if evaluator is None:
            evaluator = self._new_evaluator(cfg)
        try:
            runner = Runner(self._store, run_id, evaluator, _Relay(self, run_id))
            runner.ensure_null_fitness(checked.null_evaluation)
        except BaseException as e:
            evaluator.close()
            if isinstance(e, RunBusy):  # another live process runs it
                raise Conflict(str(e)) from None
            raise
        if paused:
            runner.pause()
        live = None
        if runner.heads is not None:
            live = self._live_of(runner, runner.next_generation - 1, runner.last_stats, runner.heads, body)
        more = runner.settings.generations if extend and runner.finished else None
        cur = _Current(run_id, runner, evaluator, body, rec.parent_run, self._thread(runner, more))
        with self._lock:
            self._current, self._live, self._error = cur, live, None
        self._events.publish(RunChanged(run_id))
        if live is not None:
            self._events.publish(GenerationCompleted(live))
        cur.thread.start()
        self._push_status()

    def _new_evaluator(self, cfg: RunConfig) -> Evaluator:
        return self._make_evaluator(self.options.backend, cfg.eval_context(), self.options.workers,
                                    self.options.ray_address)

    def _thread(self, runner: Runner, generations: int | None) -> threading.Thread:
        return threading.Thread(target=self._loop, args=(runner, generations), daemon=True,
                                name=f"evolab-run-{runner.run_id}")

    def _loop(self, runner: Runner, generations: int | None) -> None:
        try:
            runner.run(generations)
        except Exception as e:  # keep the lab up and say what happened
            if isinstance(e, UserError):  # e.g. the disk is full: one line, committed generations are safe
                print(f"evolab: {e}", file=sys.stderr, flush=True)
            else:
                traceback.print_exc()
            with self._lock:
                if self._current is not None and self._current.runner is runner:
                    self._error = str(e) if isinstance(e, UserError) else f"{type(e).__name__}: {e}"
        self._push_status()

    def _start_loop(self, cur: _Current, generations: int | None) -> None:
        """A new loop on the current runner, whose previous loop has decided to end (the
        caller holds the lifecycle lock)."""
        cur.thread.join()  # it has decided to end: only its last status write is left
        nxt = replace(cur, thread=self._thread(cur.runner, generations))
        with self._lock:
            self._current, self._error = nxt, None
        nxt.thread.start()

    def _stop_current(self) -> None:
        cur = self._current
        if cur is None:
            return
        cur.runner.stop()
        try:
            cur.thread.join(STOP_TIMEOUT)
        finally:
            cur.evaluator.close()  # always; a loop still running then fails at once and ends
        cur.thread.join(10.0)
        if cur.thread.is_alive():
            raise Conflict(f"run {cur.run_id} has not stopped yet; try again in a moment")
        if not cur.runner.finished:
            self._store.set_status(cur.run_id, "stopped", None)

    def _require(self) -> _Current:
        cur = self._current
        if cur is None:
            raise Starting("the lab is starting; try again in a moment")
        return cur

    # ---- controls ---------------------------------------------------------------------
    def pause(self) -> None:
        """Pause after the generation in flight."""
        with self._lifecycle:
            self._require().runner.pause()
        self._push_status()

    def resume(self) -> None:
        """Resume a paused run; a finished run goes on for another preset's worth of generations."""
        with self._lifecycle:
            cur = self._require()
            if not cur.runner.resume():
                r = cur.runner
                self._start_loop(cur, r.settings.generations if r.finished else None)
        self._push_status()

    def step(self) -> None:
        """One generation (also while paused or finished; in aesthetic mode: breed from the
        picks, refused without any: InvalidRequest, nothing changes)."""
        with self._lifecycle:
            cur = self._require()
            if cur.runner.needs_picks():
                raise InvalidRequest("pick at least one individual first: favour or make elite one, then breed")
            if not cur.runner.step():
                self._start_loop(cur, 1)
        self._push_status()

    def set_mode(self, mode: str) -> None:
        with self._lifecycle:
            try:
                self._require().runner.set_mode(mode)
            except ValueError as e:
                raise InvalidRequest(str(e)) from None
        self._push_status()

    def mark(self, run_id: int | None, generation: int, index: int, action: str) -> SelectionResult:
        """A human action on an individual of the current run (docs/design.md §7); the same action
        again on the same individual and generation is recorded once (``recorded`` False)."""
        with self._lifecycle:
            cur = self._require()
            if run_id is not None and run_id != cur.run_id:
                raise Conflict(f"run {run_id} is not the current run ({cur.run_id}); marks act on the current run")
            try:
                key = cur.runner.key_of(generation, index)
                done = cur.runner.mark(generation, index, action)
            except IndexError as e:
                raise NotFound(str(e)) from None
            except ValueError as e:
                raise InvalidRequest(str(e)) from None
            pending = cur.runner.pending_marks()
            with self._lock:
                live = self._live
                if live is not None and live.run_id == cur.run_id:
                    live = self._live = replace(live, marks=tuple(pending.get(h.key) for h in live.heads))
                else:
                    live = None
        if done.recorded:
            self._events.publish(MarksChanged(live, generation, index, action))
            self._push_status()  # more / less / clear change the standing preferences in the status line
        return SelectionResult(done.action_id, cur.run_id, generation, index, action, pending.get(key), done.recorded,
                               done.applies_at)

    # ---- the taste model (docs/design.md §10) ------------------------------------------------
    def prefer(self, run_id: int | None, better: tuple[int, int], worse: tuple[int, int],
               same: bool = False) -> PreferenceResult:
        """A pairwise answer on two individuals of one completed generation of the current run;
        the same answer on the same pair again is recorded once (``recorded`` False)."""
        if better[0] != worse[0]:
            raise InvalidRequest(f"compare two individuals of one generation (found generations {better[0]} and"
                                 f" {worse[0]})")
        with self._lifecycle:
            cur = self._require()
            if run_id is not None and run_id != cur.run_id:
                raise Conflict(f"run {run_id} is not the current run ({cur.run_id}); answers act on the current run")
            try:
                done = cur.runner.prefer(better[0], better[1], worse[1], same)
            except IndexError as e:
                raise NotFound(str(e)) from None
            except ValueError as e:
                raise InvalidRequest(str(e)) from None
        return PreferenceResult(done.action_id, cur.run_id, f"{better[0]}-{better[1]}", f"{worse[0]}-{worse[1]}",
                                same, done.recorded, done.applies_at)

    def next_pair(self) -> PairView:
        """The next informative "A or B" question on the current run's last completed generation."""
        cur = self._require()
        pair = cur.runner.next_pair()
        if pair is None:
            raise NotFound("no pair to compare yet: the first generation is not complete, or it has fewer than two"
                           " individuals")
        g, a, b = pair
        return PairView(cur.run_id, g, f"{g}-{a}", f"{g}-{b}")

    def set_steer_weight(self, weight: float) -> None:
        with self._lifecycle:
            try:
                self._require().runner.set_steer_weight(weight)
            except ValueError as e:
                raise InvalidRequest(str(e)) from None
        self._push_status()

    def preferences(self, run_id: int) -> list[PreferenceRecord]:
        self.run_summary(run_id)
        return self._store.preferences(run_id)

    def validate_body(self, text: str, name: str = "body") -> Body:
        """Check a body as the lab would take it; changes nothing."""
        return parse_body_input(text, name)

    # ---- events from the runner (its thread) ---------------------------------------------
    def _live_of(self, runner: Runner, generation: int, stats: GenerationStats | None, heads, body: Body):
        pending = runner.pending_marks()
        return LiveGeneration(runner.run_id, generation, tuple(heads), stats, body,
                              tuple(pending.get(h.key) for h in heads))

    def _on_generation(self, run_id: int, generation: int, stats: GenerationStats, heads: list[Individual]) -> None:
        with self._lock:
            cur = self._current
            if cur is None or cur.run_id != run_id:
                return
        live = self._live_of(cur.runner, generation, stats, heads, cur.body)
        with self._lock:
            self._live = live
        self._events.publish(GenerationCompleted(live))
        self._push_status()

    def _push_status(self) -> None:
        with self._status_lock:
            snap = self.snapshot()
            line = snap.status_line()
            if line == self._last_status:
                return
            self._last_status = line
            self._events.publish(StatusChanged(snap))

    # ---- queries ------------------------------------------------------------------------
    def snapshot(self) -> RunSnapshot:
        with self._lock:
            cur, error = self._current, self._error
        if cur is None:
            return RunSnapshot(error=error)
        r, cfg = cur.runner, cur.runner.config
        stats = r.last_stats
        in_flight = r.in_flight
        return RunSnapshot(
            id=cur.run_id, status=r.status, paused=r.paused, mode=r.mode, generation=r.next_generation,
            in_flight=in_flight, pausing_after=in_flight if r.paused else None, progress=Progress(*r.progress),
            best=stats.best if stats else None, null_fitness=r.null_fitness, body=cfg.body_name,
            variant=cfg.variant, preset=cfg.preset, seed=cfg.seed, generations_target=r.target,
            settings=cfg.settings(), parent_run=cur.parent_run, error=error, steer_weight=r.steer_weight,
            standing=tuple(r.standing()))

    @property
    def current_run_id(self) -> int | None:
        cur = self._current
        return cur.run_id if cur else None

    def live(self) -> LiveGeneration | None:
        """The latest completed generation of the current run (heads with their replays)."""
        with self._lock:
            return self._live

    def body(self) -> BodyView:
        """The current run's body file (before the first run: the one it will start with)."""
        cur = self._current
        if cur is None:
            return BodyView(self.options.body_name, self.options.body_text)
        return BodyView.of(cur.body)

    def current_body(self) -> Body | None:
        cur = self._current
        return cur.body if cur else None

    def physics(self) -> PhysicsSettings:
        cur = self._current
        return cur.runner.config.physics if cur else PhysicsSettings()

    def workers(self) -> int | None:
        """How many workers evaluate the current run (None before the first run)."""
        cur = self._current
        return cur.evaluator.workers if cur else None

    def null_evaluation(self) -> Evaluation | None:
        """The null-AI's evaluation of the current run (motors off, §8 Fig. 12), with poses."""
        cur = self._current
        return cur.runner.null_evaluation if cur else None

    def null_fall(self, frame_dt: float):
        """The current run's null-AI over its whole episode as poses every ``frame_dt`` s (the
        showcase's fall), simulated in a child process with the probe's time limit; None
        before the first run. A failure is an InvalidRequest (one line)."""
        cur = self._current
        if cur is None:
            return None
        cfg = cur.runner.config
        try:
            return probes.null_fall(cfg.body_text, cfg.body_name, cfg.physics, frame_dt, self.options.probe_timeout)
        except ProbeFailed as e:
            raise InvalidRequest(str(e)) from None

    def bundled_walker(self, frame_dt: float = 0.02) -> Replay:
        """The bundled walker (``bodies/walker.genome.json``) re-simulated over its whole
        episode next to the null-AI's fall, in a child process with a time limit."""
        if not BUNDLED_WALKER.exists():
            raise NotFound(f"no bundled walker at {BUNDLED_WALKER}")
        try:
            gf = read_genome_file(str(BUNDLED_WALKER))
        except UserError as e:
            raise InvalidRequest(str(e)) from None
        cfg = gf.config
        try:
            frames, fall, summary = probes.genome_replay(cfg, gf.genome, frame_dt, None, REPLAY_TIMEOUT)
        except ProbeFailed as e:
            raise InvalidRequest(str(e)) from None
        return Replay(f"the bundled walker ({cfg.variant}, {cfg.evolution.model}, run {gf.run_id}"
                      f" generation {gf.generation})", parse_body(cfg.body_text, cfg.body_name), cfg.physics,
                      frames, fall, frame_dt, gf.fitness, summary["upright_s"], summary["forward_m"],
                      summary["seconds"])

    def elite_full(self, run_id: int, generation: int, seconds: float | None = None,
                   frame_dt: float = 0.02) -> Replay:
        """The elite of a stored generation re-simulated over its whole episode (``seconds``
        long if given) — past the point where its fitness evaluation stopped (§7.1.4: a drop
        below 75 % ends it) — next to the null-AI's fall, in a child process with a time
        limit (the showcase's filmstrip). ``stopped_at`` is where the evaluation stopped;
        the same genome, config and DART give the same poses up to there."""
        gf = self.export(run_id, generation)  # NotFound: no such run or generation
        cfg = gf.config
        try:
            frames, fall, summary = probes.genome_replay(cfg, gf.genome, frame_dt, seconds, REPLAY_TIMEOUT)
        except ProbeFailed as e:
            raise InvalidRequest(str(e)) from None
        stopped = None if gf.steps is None else gf.steps * cfg.physics.control_dt
        return Replay(f"elite #{gf.index} of generation {generation}", parse_body(cfg.body_text, cfg.body_name),
                      cfg.physics, frames, fall, frame_dt, gf.fitness, summary["upright_s"], summary["forward_m"],
                      summary["seconds"], stopped)

    def runs(self) -> list[RunSummary]:
        """Every run in the store, newest first."""
        return self._store.list_runs()

    def run_rows(self) -> list[RunRow]:
        """Every run in the store, newest first, with its model and best fitness (the run browser)."""
        return [RunRow(s, model, best) for s, model, best in self._store.run_overview()]

    def run_summary(self, run_id: int) -> RunSummary:
        s = self._store.run_summary(run_id)
        if s is None:
            raise NotFound(f"no run {run_id}")
        return s

    def generations(self, run_id: int) -> list[GenerationStats]:
        self.run_summary(run_id)
        return self._store.generations(run_id)

    def actions(self, run_id: int) -> list[ActionRecord]:
        self.run_summary(run_id)
        return self._store.actions(run_id)

    def individuals(self, run_id: int, generation: int) -> list[IndividualView]:
        """The heads of a completed generation with their marks and every action on them."""
        gens = self.generations(run_id)
        if not 0 <= generation < len(gens):
            raise NotFound(f"run {run_id} has no complete generation {generation} (complete: 0..{len(gens) - 1})"
                           if gens else f"run {run_id} has no complete generation yet")
        elite = gens[generation].elite_index
        acts: dict[int, list[str]] = {}
        for a in self._store.actions(run_id):
            if a.generation == generation:
                acts.setdefault(a.index, []).append(a.action)
        cur = self._current
        pending = cur.runner.pending_marks() if cur is not None and cur.run_id == run_id else {}
        out = []
        for h in self._store.heads(run_id, generation, with_genomes=False):
            m = h.metrics or {}
            out.append(IndividualView(
                id=f"{generation}-{h.index}", index=h.index, origin=h.origin, fitness=h.fitness, outcome=h.outcome,
                steps=h.steps, wall_seconds=h.wall_seconds, elite=h.index == elite, mark=pending.get(h.genome_key),
                actions=tuple(acts.get(h.index, ())), upright_s=m.get("upright_s"), forward_m=m.get("forward_m"),
                gait=m.get("gait"), style=h.style))
        return out

    def lineage(self, run_id: int, generation: int, index: int, depth: int = 2) -> dict:
        """The ancestor tree of head ``generation-index``: its origin and
        its parents', ``depth`` generations deep (:func:`evolution.lineage.ancestor_tree`)."""
        self.individuals(run_id, generation)  # NotFound for an unknown run or generation
        cache: dict[int, list] = {}

        def lookup(g: int, i: int):
            if g not in cache:
                cache[g] = self._store.heads(run_id, g, with_genomes=False)
            heads = cache[g]
            if not 0 <= i < len(heads) or heads[i].lineage is None:
                return None
            h = heads[i]
            return Origin.from_dict(h.lineage), {"id": f"{g}-{i}", "fitness": h.fitness, "outcome": h.outcome}

        lookup(generation, index)  # reads the generation into the cache
        if not 0 <= index < len(cache[generation]):
            raise NotFound(f"generation {generation} of run {run_id} has no individual {index}")
        return ancestor_tree(lookup, generation, index, depth, run_id)

    def elite_trajectory(self, run_id: int, generation: int) -> Trajectory | None:
        """The recorded replay of a generation's elite (kept for every generation)."""
        return self._store.elite_trajectory(run_id, generation)

    def export(self, run_id: int, generation: int | None = None) -> GenomeFile:
        """The genome file of a generation's elite (default: the last complete generation)."""
        try:
            return export_genome(self._store, run_id, generation)
        except LookupError as e:  # KeyError too: no such run
            raise NotFound(str(e).strip("'\"")) from None


    # ---- runs as a tree -------------------------------------------------------
    def fork(self, run_id: int, generation: int, seed: int | None = None, variant: str | None = None,
             body_text: str | None = None, body_name: str | None = None, preset: str | None = None,
             model: str | None = None, generations: int | None = None) -> ForkView:
        """*Fork from here*: a new run whose generation 0 is ``generation`` of ``run_id``
        (:func:`app.runs.fork.fork_run`: with nothing changed and no seed it reproduces the
        parent's later generations; another body or variant remaps every genome), which
        becomes the current run. Checked (parsed, probed) before the current run stops; a
        refusal is one line and changes nothing. The fork's first population is made (its
        generation 0 simulated, when it must be) outside the lifecycle lock: meanwhile the
        current run's controls (pause, step, mode, marks) answer at once; only the switch to
        the fork holds it."""
        with self._forking:
            rec = self._store.get_run(run_id)
            if rec is None:
                raise NotFound(f"no run {run_id}")
            body = parse_body_input(body_text, body_name or rec.config.body_name) if body_text is not None else None
            try:
                cfg = fork_config(rec.config, seed=seed, variant=variant,
                                  body_text=None if body is None else body.source,
                                  body_name=None if body is None else body.name, preset=preset, model=model)
            except ValueError as e:
                raise InvalidRequest(str(e)) from None
            if not 0 <= generation < rec.generations_done:
                raise NotFound(f"run {run_id} has no complete generation {generation}"
                               + (f" (complete: 0..{rec.generations_done - 1})" if rec.generations_done else ""))
            checked = self._probe(cfg)  # before anything is stored or stops
            evaluator = self._new_evaluator(cfg)  # the fork's: its generation 0 if simulated, then its loop
            try:
                f = fork_run(self._store, run_id, generation, seed=seed, variant=variant,
                             body_text=None if body is None else body.source,
                             body_name=None if body is None else body.name, preset=preset, model=model,
                             generations=generations, evaluator=evaluator)
            except BaseException as e:
                evaluator.close()
                if isinstance(e, LookupError):
                    raise NotFound(str(e).strip("'\"")) from None
                if isinstance(e, ValueError):  # cannot remap cpg/hybrid, CMA-ES with too few individuals ...
                    raise InvalidRequest(str(e)) from None
                raise
            with self._lifecycle:
                if self._shut:  # the lab stopped while the fork was made: it stays in the store
                    evaluator.close()
                    self._store.set_status(f.run_id, "stopped", None)
                    raise Conflict("the lab is stopping; the fork is stored, not started")
                cur = self._current
                try:
                    self._stop_current()
                except BaseException:
                    evaluator.close()
                    raise
                try:
                    self._start_run(f.run_id, checked=checked, evaluator=evaluator)
                except Exception as e:  # it probed fine but cannot start: give the user the old run back
                    self._store.set_status(f.run_id, "failed", None)
                    if cur is not None:
                        self._start_run(cur.run_id)
                    raise InvalidRequest(f"the fork cannot start: {type(e).__name__}: {e}") from None
            return ForkView(f.run_id, f.parent_run, f.parent_generation, f.continues_checkpoint,
                            f.reused_evaluations, f.remap, f.describe())

    def fork_message(self, run_id: int) -> str | None:
        """What a stored fork kept, in one line (None for a run that is not a fork)."""
        rec = self._store.get_run(run_id)
        if rec is None:
            raise NotFound(f"no run {run_id}")
        if rec.fork is None or rec.parent_run is None:
            return None
        return describe_fork(run_id, rec.parent_run, rec.parent_generation, rec.fork)

    def replay_source(self, run_id: int, generation: int | None = None, elite: bool = False) -> ReplaySource:
        """What *download replay* exports: generation ``generation``'s heads with their
        replays (kept for a run's latest generation only) or, with ``elite``, its elite's
        trajectory (kept for every generation) next to the null-AI's fall (simulated in a
        child process with a time limit)."""
        return replay_source(self._store, run_id, generation, elite, self.options.probe_timeout)

    def ancestors(self, run_id: int, generation: int, index: int, depth: int = 2) -> Ancestors:
        """The ancestors view's material: head ``generation-index`` and its recorded parents
        and grandparents (:meth:`lineage`), each with its replay — the stored one where kept,
        else its evaluation simulated again (in one child process, with a time limit). An
        ancestor in another run on another body has no replay here (``why`` says so)."""
        tree = self.lineage(run_id, generation, index, depth)
        rec = self._store.get_run(run_id)
        cfg = rec.config
        nodes: list[tuple[str, dict, int]] = []

        def walk(node: dict, level: int, run: int) -> None:
            r = node.get("run", run)
            if not node.get("seen"):
                nodes.append((("selected", "parent", "grandparent")[level] if level < 3 else
                              f"ancestor (-{level})", node, r))
            for p in node.get("parents", ()):
                walk(p, level + 1, r)

        walk(tree, 0, run_id)
        members: list[AncestorReplay | None] = [None] * len(nodes)
        todo: list[tuple[int, object, float | None]] = []
        runs: dict[int, object] = {}
        cache: dict[tuple[int, int], list] = {}
        for k, (relation, node, r) in enumerate(nodes):
            g, i = node["generation"], node["index"]
            text = node.get("text") or ("not recorded" if node.get("missing") else f"run {r}")
            if r not in runs:
                runs[r] = self._store.get_run(r)
            other = runs[r]
            if (r, g) not in cache:  # each stored generation read once, however many ancestors it holds
                cache[r, g] = self._store.heads(r, g) if other is not None else []
            heads = cache[r, g]
            if not 0 <= i < len(heads):
                members[k] = AncestorReplay(relation, r, g, i, None, text, None, 0.0, why="not stored")
                continue
            h = heads[i]
            if other.config.body_text != cfg.body_text or other.config.variant != cfg.variant:
                members[k] = AncestorReplay(relation, r, g, i, h.fitness, text, None, 0.0,
                                            why=f"run {r} has another body or variant")
                continue
            traj = self._store.elite_trajectory(r, g)
            if traj is not None and traj.index == i:
                members[k] = AncestorReplay(relation, r, g, i, h.fitness, text, traj.frames, traj.frame_dt)
            else:
                todo.append((k, h, other.config))
        by_config: dict[int, list] = {}  # each run's own episodes (a fork may have changed the preset)
        for k, h, c in todo:
            by_config.setdefault(nodes[k][2], []).append((k, h, c))
        for group in by_config.values():
            c = group[0][2]
            try:
                frames = probes.replay_evaluations(c.eval_context(), [h.genome for _, h, _ in group],
                                                   [h.prev_best for _, h, _ in group], REPLAY_TIMEOUT)
            except ProbeFailed as e:
                raise InvalidRequest(str(e)) from None
            dt = c.record_every * c.physics.control_dt
            for (k, h, _), fr in zip(group, frames):
                relation, node, r = nodes[k]
                members[k] = AncestorReplay(relation, r, node["generation"], node["index"], h.fitness,
                                            node.get("text", ""), fr, dt if fr is not None else 0.0, True,
                                            None if fr is not None else "its episode recorded nothing")
        return Ancestors(run_id, generation, index, parse_body(cfg.body_text, cfg.body_name), cfg.physics,
                         tuple(members))


def replay_source(store: Store, run_id: int, generation: int | None, elite: bool,
                  timeout: float = DEFAULT_TIMEOUT) -> ReplaySource:
    """:meth:`Lab.replay_source` on a store (``evolab export-replay`` uses it too)."""
    rec = store.get_run(run_id)
    if rec is None:
        raise NotFound(f"no run {run_id}")
    if rec.generations_done == 0:
        raise NotFound(f"run {run_id} has no complete generation yet")
    g = rec.generations_done - 1 if generation is None else generation
    if not 0 <= g < rec.generations_done:
        raise NotFound(f"run {run_id} has complete generations 0..{rec.generations_done - 1}, not {g}")
    cfg = rec.config
    body = parse_body(cfg.body_text, cfg.body_name)
    stats = store.generations(run_id)[g]
    if elite:
        traj = store.elite_trajectory(run_id, g)
        if traj is None:
            raise NotFound(f"run {run_id} generation {g} has no stored elite replay")
        try:
            fall = probes.null_fall(cfg.body_text, cfg.body_name, cfg.physics, traj.frame_dt, timeout)
        except ProbeFailed as e:
            raise InvalidRequest(f"the null-AI's fall: {e}") from None
        return ReplaySource("showcase", run_id, g, body, cfg.physics, stats, elite=traj, null_frames=fall)
    heads = store.head_individuals(run_id, g)
    if not any(h.evaluation.frames is not None for h in heads):
        raise InvalidRequest(f"run {run_id} keeps the replays of every head for its latest generation"
                             f" ({rec.generations_done - 1}) only: take its elite's replay (--elite) for generation {g}")
    return ReplaySource("population", run_id, g, body, cfg.physics, stats,
                        live=LiveGeneration(run_id, g, tuple(heads), stats, body))
