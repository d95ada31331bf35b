"""Runs as a tree: *fork from here* (:func:`app.runs.fork.fork_run`) made the current run,
and a restart that keeps the current population (a fork of its latest generation).

One fork at a time (the ``forking`` lock). The fork is checked (parsed, probed) before
anything is stored or stops; its first population is made outside the lifecycle lock, so the
current run's controls answer meanwhile; only the switch to it
(:meth:`app.lab.lifecycle.Lifecycle.switch`) holds that lock.
"""

from __future__ import annotations

from evolution.settings import preset as evolution_preset

from ..runs.fork import describe_fork, fork_config, fork_run
from .body_input import edited_name, parse_body_input
from .errors import Conflict, InvalidRequest, NotFound
from .lifecycle import Lifecycle
from .queries import stored_run
from .state import LabState
from .views import ForkView


class Forks:
    """Forks of stored runs, each becoming the current run."""

    def __init__(self, state: LabState, lifecycle: Lifecycle):
        self.s, self.lifecycle = state, lifecycle

    def keep_population(self, body_text: str | None, body_name: str | None, preset: str | None,
                        variant: str | None, seed: int | None, terrain: str | None = None) -> int:
        """A restart from the current run's latest generation (:meth:`app.lab.Lab.restart`
        with ``keep_population``): a fork of it for a preset's worth of generations."""
        with self.s.lifecycle:
            cur = self.s.require()
            g = cur.runner.next_generation - 1
            if g < 0:
                raise InvalidRequest(f"run {cur.run_id} has no complete generation to keep yet: start fresh")
            old = cur.runner.config
            try:
                more = evolution_preset(preset or old.preset).evolution.generations
            except ValueError as e:
                raise InvalidRequest(str(e)) from None
        return self.fork(cur.run_id, g, seed=seed, variant=variant, body_text=body_text,
                         body_name=body_name, preset=preset, generations=more, terrain=terrain).run_id

    def fork(self, run_id: int, generation: int, seed: int | None = None, variant: str | None = None,
             body_text: str | None = None, body_name: str | None = None, preset: str | None = None,
             model: str | None = None, generations: int | None = None, terrain: str | None = None) -> ForkView:
        """:meth:`app.lab.Lab.fork`."""
        s = self.s
        with s.forking:
            rec = stored_run(s.store, run_id)
            body = None
            if body_text is not None:
                base = rec.config
                body = parse_body_input(body_text, edited_name(body_name or base.body_name, body_text, base.body_name,
                                                               base.body_text, s.store.body_names()))
            changed = dict(seed=seed, variant=variant, body_text=None if body is None else body.source,
                           body_name=None if body is None else body.name, preset=preset, model=model,
                           terrain=terrain)
            try:
                cfg = fork_config(rec.config, **changed)
            except ValueError as e:
                raise InvalidRequest(str(e)) from None
            if not 0 <= generation < rec.generations_done:
                raise NotFound(f"run {run_id} has no complete generation {generation}"
                               + (f" (complete: 0..{rec.generations_done - 1})" if rec.generations_done else ""))
            checked = self.lifecycle.probe(cfg)  # before anything is stored or stops
            evaluator = s.new_evaluator(cfg)  # the fork's: its generation 0 if simulated, then its loop
            try:
                f = fork_run(s.store, run_id, generation, **changed, generations=generations, evaluator=evaluator)
            except BaseException as e:
                evaluator.close()
                if isinstance(e, LookupError):
                    raise NotFound(str(e).strip("'\"")) from None
                if isinstance(e, ValueError):  # cpg onto a network variant, CMA-ES with too few individuals ...
                    raise InvalidRequest(str(e)) from None
                raise
            with s.lifecycle:
                if s.shut:  # the lab stopped while the fork was made: it stays in the store
                    evaluator.close()
                    s.store.set_status(f.run_id, "stopped", None)
                    raise Conflict("the lab is stopping; the fork is stored, not started")
                self.lifecycle.switch(lambda: f.run_id, "the fork cannot start", new=True, evaluator=evaluator,
                                      checked=checked)
            return ForkView(f.run_id, f.parent_run, f.parent_generation, f.continues_checkpoint,
                            f.reused_evaluations, f.remap, f.describe())

    def fork_message(self, run_id: int) -> str | None:
        rec = stored_run(self.s.store, run_id)
        if rec.fork is None or rec.parent_run is None:
            return None
        return describe_fork(run_id, rec.parent_run, rec.parent_generation, rec.fork)
