"""Starting, stopping and replacing the current run's loop (docs/design.md §12).

Everything here runs under the lifecycle lock. The runner, its evaluator and its thread are
published together (:class:`~app.lab.state.Current`); a replaced run's loop is stopped and
joined, its evaluator closed (always), and the run marked ``stopped`` in the store, so the
next ``evolab serve`` resumes the run the user was last on.

A new or stored run is checked (:mod:`app.lab.checks`) before the current run is touched;
the runner then takes the probe's null-AI evaluation instead of simulating it again on a lab
thread. Every switch to another run goes through :meth:`Lifecycle.switch`: stop the current
run, start the other, and if that fails start the old one again. A stored run that cannot be
resumed at start-up is marked ``failed`` and skipped, one line in :attr:`Lifecycle.skipped`.
"""

from __future__ import annotations

import sys
import threading
import traceback
from dataclasses import replace
from typing import Callable

from evolution.evaluation.protocol import Evaluator
from sim.parser import parse_body

from ..runs.config import RunConfig
from ..runs.errors import RunBusy, UserError
from ..runs.probe import ProbeResult
from ..runs.runner import Runner
from .body_input import edited_name, parse_body_input
from .checks import probe_run, run_config
from .errors import Conflict, InvalidRequest
from .events import GenerationCompleted, RunChanged
from .queries import stored_run
from .state import Current, LabState
from .status import Relay, live_of, push_status

STOP_TIMEOUT = 120.0  # s to wait for a replaced run's loop (the generation in flight is abandoned)


class Lifecycle:
    """The current run's loop: start, stop, switch to another run."""

    def __init__(self, state: LabState):
        self.s = state
        self.skipped: list[str] = []  # one line per stored run start() could not resume
        self.resumed = False  # whether start() resumed a stored run (else it created one)

    def probe(self, config: RunConfig) -> ProbeResult:
        """:func:`app.lab.checks.probe_run` with the options' time limit."""
        return probe_run(config, self.s.options.probe_timeout)

    # ---- the lab's lifecycle ----------------------------------------------------------
    def start(self) -> int:
        """:meth:`app.lab.Lab.start`."""
        s = self.s
        with s.lifecycle:
            while not s.options.new_run:
                rec = s.store.newest_unfinished()
                if rec is None:
                    break
                try:
                    self.start_run(rec.id, paused=s.options.start_paused, resumed=True)
                    self.resumed = True
                    return rec.id
                except Conflict:  # another live process runs it
                    raise
                except Exception as e:
                    why = str(e).splitlines()[0] if str(e) else type(e).__name__
                    self.skipped.append(f"cannot resume run {rec.id}: {why}; marked failed")
                    s.store.set_status(rec.id, "failed", None)
            o = s.options
            body = parse_body_input(o.body_text, o.body_name)
            config = run_config(body, o.preset, o.variant, o.seed, o.terrain)
            checked = self.probe(config)
            run_id = s.store.create_run(config)
            self.start_run(run_id, paused=o.start_paused, checked=checked)
            return run_id

    def shutdown(self) -> None:
        """:meth:`app.lab.Lab.shutdown`."""
        with self.s.lifecycle:
            self.s.shut = True  # a fork making its first population meanwhile does not start it
            self.stop_current()
        self.s.events.close()

    def restart(self, body_text: str | None, body_name: str | None, preset: str | None, variant: str | None,
                seed: int | None, terrain: str | None = None) -> int:
        """A fresh run on the current run's settings, changed where given (:meth:`app.lab.Lab.restart`)."""
        s = self.s
        with s.lifecycle:
            cur = s.current
            old = cur.runner.config if cur is not None else None
            cur_name, cur_text = (cur.body.name, cur.body.source) if cur else (s.options.body_name, s.options.body_text)
            text = body_text if body_text is not None else cur_text
            name = edited_name(body_name or cur_name, text, cur_name, cur_text, s.store.body_names())
            body = parse_body_input(text, name)
            if terrain is None and preset is None:  # the run's ground goes on; a preset brings its own
                terrain = old.physics.terrain if old else s.options.terrain
            config = run_config(body, preset or (old.preset if old else s.options.preset),
                                variant or (old.variant if old else s.options.variant),
                                seed if seed is not None else (old.seed if old else s.options.seed), terrain)
            checked = self.probe(config)  # before anything stops: a refusal leaves the run going
            return self.switch(lambda: s.store.create_run(config, parent_run=cur.run_id if cur else None),
                               "the new run cannot start", new=True, checked=checked)

    def resume_run(self, run_id: int) -> int:
        """Make stored run ``run_id`` (not the current one) current (:meth:`app.lab.Lab.resume_run`)."""
        with self.s.lifecycle:
            cfg = stored_run(self.s.store, run_id).config
            try:
                parse_body(cfg.body_text, cfg.body_name)
            except Exception as e:
                raise InvalidRequest(f"run {run_id} cannot resume: its body does not build: {e}") from None
            checked = self.probe(cfg)  # before anything stops: a refusal leaves the current run going
            return self.switch(lambda: run_id, f"run {run_id} cannot resume", new=False, checked=checked,
                               extend=True, resumed=True)

    # ---- one run for another ------------------------------------------------------------
    def switch(self, target: Callable[[], int], why: str, new: bool, evaluator: Evaluator | None = None,
               **start) -> int:
        """Stop the current run, then start run ``target()`` (called once the current run has
        stopped: a new run is stored only then) with ``start`` (:meth:`start_run`'s options);
        the caller holds the lifecycle lock and has probed the run. If it cannot start, a
        ``new`` run is marked ``failed``, the previous run starts again and the caller gets
        ``why`` with the reason as an InvalidRequest (a stored run's :class:`Conflict` as it
        is: another process runs it). ``evaluator``: one made for the run, the run's now (closed if the
        current run cannot be stopped)."""
        cur = self.s.current
        try:
            self.stop_current()
        except BaseException:
            if evaluator is not None:
                evaluator.close()
            raise
        run_id = target()
        try:
            self.start_run(run_id, evaluator=evaluator, **start)
        except Exception as e:  # it probed fine but cannot start: give the user the old run back
            if new:
                self.s.store.set_status(run_id, "failed", None)
            if cur is not None:
                self.start_run(cur.run_id, resumed=True)
            if isinstance(e, Conflict) and not new:  # another live process runs the stored run
                raise
            raise InvalidRequest(f"{why}: {type(e).__name__}: {e}") from None
        return run_id

    def start_run(self, run_id: int, paused: bool = False, checked: ProbeResult | None = None,
                  extend: bool = False, evaluator: Evaluator | None = None, resumed: bool = False) -> None:
        """Build and start the run's loop (the caller holds the lifecycle lock); a stored run
        without ``checked`` is probed first (its null-AI then never runs on a lab thread);
        ``extend``: a finished run goes on for another preset's worth of generations;
        ``evaluator``: one already made for the run's settings, with ``checked`` (it is the run's now)."""
        s = self.s
        rec = s.store.get_run(run_id)
        cfg = rec.config
        body = parse_body(cfg.body_text, cfg.body_name)
        if checked is None:
            checked = self.probe(cfg)
        if evaluator is None:
            evaluator = s.new_evaluator(cfg)
        try:
            runner = Runner(s.store, run_id, evaluator, Relay(s, run_id))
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
            live = live_of(runner, runner.next_generation - 1, runner.last_stats, runner.heads, body)
        more = runner.settings.generations if extend and runner.finished else None
        cur = Current(run_id, runner, evaluator, body, rec.parent_run, self._thread(runner, more))
        with s.lock:
            s.current, s.live, s.error = cur, live, None
        s.events.publish(RunChanged(run_id, resumed))
        if live is not None:
            s.events.publish(GenerationCompleted(live, restored=True))
        cur.thread.start()
        push_status(s)

    def stop_current(self) -> None:
        """Stop and join the current run's loop, close its evaluator (always), and mark an
        unfinished run ``stopped``; :class:`Conflict` if its loop does not end in time."""
        cur = self.s.current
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
            self.s.store.set_status(cur.run_id, "stopped", None)

    def start_loop(self, cur: Current, generations: int | None) -> None:
        """A new loop on the current runner, whose previous loop has decided to end (the
        caller holds the lifecycle lock)."""
        cur.thread.join()  # it has decided to end: only its last status write is left
        nxt = replace(cur, thread=self._thread(cur.runner, generations))
        with self.s.lock:
            self.s.current, self.s.error = nxt, None
        nxt.thread.start()

    # ---- the loop's thread ----------------------------------------------------------------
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
            with self.s.lock:
                if self.s.current is not None and self.s.current.runner is runner:
                    self.s.error = str(e) if isinstance(e, UserError) else f"{type(e).__name__}: {e}"
        push_status(self.s)
