"""The lab: one process holding the current run, its evaluator and its background thread.

The HTTP API (:mod:`app.web.routes`) and the Viser GUI (:mod:`app.viewer.gui`) both talk to a
:class:`Lab`; neither ever blocks evaluation: the generation loop runs in its own thread
and the workers in their own processes, and every query here returns a snapshot taken
under a short lock. Listeners (the scene) are told when a generation completes, when
progress moves, when marks change and when the run is replaced.

An invalid body never stops or corrupts the running run: it is parsed (and rejected with
``FILE:LINE:COLUMN``) before anything is touched.
"""

from __future__ import annotations

import threading
import time
import traceback
from dataclasses import dataclass, field

from evolution.evaluation.factory import make_evaluator
from evolution.individual import Individual
from evolution.settings import PRESETS, VARIANTS
from sim.body import Body
from sim.parser import parse_body

from ..runs.runner import ACTIONS, MODES, RunConfig, Runner, RunListener, create_run
from ..runs.store import Store

MAX_BODY_BYTES = 64 * 1024
MAX_SEGMENTS = 64


class LabError(Exception):
    """A request the lab cannot honour; ``status`` is the HTTP status it maps to."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


@dataclass
class LabOptions:
    body_name: str = "humanoid"
    body_text: str = ""
    preset: str = "interactive"
    variant: str = "sin"
    seed: int = 0
    workers: int | None = None
    backend: str = "process"
    ray_address: str | None = None
    new_run: bool = False


@dataclass
class LiveGeneration:
    """A completed generation as the scene shows it."""

    run_id: int
    generation: int
    heads: list[Individual]
    stats: dict
    body: Body
    marks: list[str | None] = field(default_factory=list)


class _Relay(RunListener):
    def __init__(self, lab: "Lab"):
        self.lab = lab

    def on_progress(self, generation, done, total, elapsed):
        self.lab._emit("progress", generation, done, total, elapsed)

    def on_generation(self, generation, stats, heads):
        self.lab._on_generation(generation, stats, heads)

    def on_status(self, status):
        self.lab._emit("status", status)


def parse_body_text(text: str, name: str = "body") -> Body:
    """Parse a body given over the API/GUI with the lab's size limits (BodyFileError on error)."""
    if len(text.encode("utf-8")) > MAX_BODY_BYTES:
        raise LabError(f"body file too large: {len(text.encode('utf-8'))} bytes (at most {MAX_BODY_BYTES})", 413)
    return parse_body(text, f"{name}.body", name=name, max_segments=MAX_SEGMENTS)


class Lab:
    def __init__(self, store: Store, options: LabOptions):
        self.store = store
        self.options = options
        self._lock = threading.RLock()
        self._listeners: list = []
        self.runner: Runner | None = None
        self._thread: threading.Thread | None = None
        self._evaluator = None
        self.live: LiveGeneration | None = None
        self.body: Body | None = None
        self.error: str | None = None
        self.started = time.time()

    # ---- listeners ------------------------------------------------------------------
    def subscribe(self, fn) -> None:
        """fn(event, *args): events progress, status, generation, marks, run."""
        self._listeners.append(fn)

    def _emit(self, event: str, *args) -> None:
        for fn in list(self._listeners):
            try:
                fn(event, *args)
            except Exception:  # a broken listener must not stop evolution
                traceback.print_exc()

    # ---- lifecycle --------------------------------------------------------------------
    def start(self) -> int:
        """Resume the newest unfinished run, or start a new one on the options."""
        rec = None if self.options.new_run else self.store.newest_unfinished()
        if rec is not None:
            run_id = rec.id
        else:
            body = parse_body_text(self.options.body_text, self.options.body_name)
            cfg = RunConfig.from_preset(body.name, body.source, self.options.preset, self.options.variant,
                                        self.options.seed)
            run_id = create_run(self.store, cfg)
        self._start_run(run_id)
        return run_id

    def _start_run(self, run_id: int) -> None:
        rec = self.store.get_run(run_id)
        cfg = RunConfig.from_record(rec)
        evaluator = make_evaluator(self.options.backend, cfg.eval_context(), self.options.workers,
                                   self.options.ray_address)
        runner = Runner(self.store, run_id, evaluator, _Relay(self))
        body = parse_body(cfg.body_text, cfg.body_name)
        with self._lock:
            self.runner = runner
            self._evaluator = evaluator
            self.body = body
            self.error = None
            self.live = None
            if runner.heads is not None:
                g = runner.next_generation - 1
                self.live = LiveGeneration(run_id, g, runner.heads, runner.last_stats or {}, body)
                self.live.marks = self._marks_for(runner, g, len(runner.heads))
        runner.ensure_null_fitness()
        self._emit("run", run_id)
        if self.live is not None:
            self._emit("generation", self.live)
        t = threading.Thread(target=self._loop, args=(runner,), name=f"evolab-run-{run_id}", daemon=True)
        self._thread = t
        t.start()

    def _loop(self, runner: Runner, generations: int | None = None) -> None:
        try:
            runner.run(generations)
        except Exception as e:  # keep the lab up and say what happened
            self.error = f"{type(e).__name__}: {e}"
            traceback.print_exc()
            self._emit("status", f"error: {self.error}")

    def _ensure_running(self, generations: int) -> None:
        """Start the loop again on a run that finished or stopped (the lab keeps evolving
        when asked: a finished run is extended by ``generations``)."""
        with self._lock:
            runner, thread = self.runner, self._thread
            if runner is None or (thread is not None and thread.is_alive()):
                return
            t = threading.Thread(target=self._loop, args=(runner, generations), daemon=True,
                                 name=f"evolab-run-{runner.run_id}")
            self._thread = t
            t.start()

    def _stop_current(self, timeout: float = 60.0) -> None:
        with self._lock:
            runner, thread, evaluator = self.runner, self._thread, self._evaluator
        if runner is not None:
            runner.stop()
        if thread is not None:
            thread.join(timeout)
        if evaluator is not None:
            try:
                evaluator.close()
            except Exception:
                pass

    def shutdown(self) -> None:
        """Stop cleanly: the generation in flight is abandoned (resume recomputes it exactly),
        everything completed is already committed."""
        self._stop_current()

    # ---- events from the runner ------------------------------------------------------
    def _marks_for(self, runner: Runner, g: int, n: int) -> list[str | None]:
        return [runner.mark_of(g, i) for i in range(n)]

    def _on_generation(self, generation: int, stats: dict, heads: list[Individual]) -> None:
        with self._lock:
            runner = self.runner
            live = LiveGeneration(runner.run_id, generation, heads, stats, self.body)
            live.marks = self._marks_for(runner, generation, len(heads))
            self.live = live
        self._emit("generation", live)

    # ---- queries ----------------------------------------------------------------------
    def run_info(self) -> dict:
        with self._lock:
            r = self.runner
            if r is None:
                return {"id": None, "status": "starting"}
            rec = self.store.get_run(r.run_id)
            stats = r.last_stats
            return {
                "id": r.run_id,
                "status": r.status,
                "paused": r.paused,
                "mode": r.mode,
                "generation": r.next_generation,  # completed generations
                "in_flight": r.next_generation if r.status == "running" else None,
                "progress": {"done": r.progress[0], "total": r.progress[1]},
                "best": stats["best"] if stats else None,
                "null_fitness": r.null_fitness,
                "body": rec.body_name,
                "variant": rec.variant,
                "preset": rec.preset,
                "seed": rec.seed,
                "generations_target": r.target,
                "settings": rec.settings,
                "parent_run": rec.parent_run,
                "error": self.error,
            }

    def body_text(self) -> tuple[str, str]:
        with self._lock:
            return (self.body.name, self.body.source) if self.body else (self.options.body_name, self.options.body_text)

    # ---- controls ---------------------------------------------------------------------
    def _runner(self) -> Runner:
        r = self.runner
        if r is None:
            raise LabError("the lab is starting; try again in a moment", 503)
        return r

    def pause(self) -> None:
        self._runner().pause()
        self._emit("status", "paused")

    def resume(self) -> None:
        """Resume a paused run; a finished run goes on for another preset's worth of generations."""
        r = self._runner()
        r.resume()
        self._ensure_running(r.settings.generations)

    def step(self) -> None:
        """One generation (also while paused; in aesthetic mode: breed from the picks)."""
        r = self._runner()
        r.step()
        self._ensure_running(1)

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise LabError(f"unknown mode {mode!r}; choose {' or '.join(MODES)}", 422)
        self._runner().set_mode(mode)
        self._emit("status", f"mode {mode}")

    def select(self, run_id: int | None, generation: int, index: int, action: str) -> dict:
        """A human action on an individual of the current run (SPEC §7)."""
        r = self._runner()
        if action not in ACTIONS:
            raise LabError(f"unknown action {action!r}; choose one of {', '.join(ACTIONS)}", 422)
        if run_id is not None and run_id != r.run_id:
            raise LabError(f"run {run_id} is not the current run ({r.run_id}); marks act on the current run", 409)
        try:
            aid = r.mark(generation, index, action)
        except IndexError as e:
            raise LabError(str(e), 404) from None
        with self._lock:
            if self.live is not None and self.live.generation == generation:
                self.live.marks = self._marks_for(r, generation, len(self.live.heads))
        self._emit("marks", generation, index, action)
        return {"action_id": aid, "run_id": r.run_id, "generation": generation, "index": index,
                "action": action, "mark": r.mark_of(generation, index)}

    def validate_body(self, text: str, name: str = "body") -> Body:
        return parse_body_text(text, name)

    def restart(self, body_text: str | None = None, body_name: str | None = None, preset: str | None = None,
                variant: str | None = None, seed: int | None = None) -> int:
        """A new run (the old one stays in the store, reachable); validated before anything
        stops, so a bad request leaves the current run running."""
        with self._lock:
            cur = self.store.get_run(self.runner.run_id) if self.runner else None
        name = body_name or (self.body.name if self.body else self.options.body_name)
        text = body_text if body_text is not None else (self.body.source if self.body else self.options.body_text)
        body = parse_body_text(text, name)
        preset = preset or (cur.preset if cur else self.options.preset)
        variant = variant or (cur.variant if cur else self.options.variant)
        seed = self.options.seed if seed is None and cur is None else (cur.seed if seed is None else seed)
        if preset not in PRESETS:
            raise LabError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}", 422)
        if variant not in VARIANTS:
            raise LabError(f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}", 422)
        cfg = RunConfig.from_preset(body.name, body.source, preset, variant, int(seed))
        self._stop_current()
        run_id = create_run(self.store, cfg, parent_run=cur.id if cur else None)
        self._start_run(run_id)
        return run_id
