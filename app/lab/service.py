"""The lab: one process holding the current run, its evaluator and its generation loop.

The HTTP API (:mod:`app.web`) and the Viser viewer (:mod:`app.viewer`) both talk to a
:class:`Lab` and to nothing below it (docs/design.md §12). :class:`Lab` is a thin façade
over parts with one job each, sharing one :class:`~app.lab.state.LabState`:

- :mod:`.lifecycle`: start, stop, restart, resume a stored run; every switch to another
  run and its rollback;
- :mod:`.controls`: pause, resume, step, mode, marks, answers, steering weight;
- :mod:`.queries`: the stored runs, generations, individuals, lineage, genome files;
- :mod:`.replays`: replays simulated again in a child process;
- :mod:`.forking`: forks, and restarts that keep the population;
- :mod:`.status`: the snapshot and the events the runner's callbacks become;
- :mod:`.checks`: validation is what runs (parse, then probe) before anything changes.

Queries return frozen records (:mod:`.views`) read from the store's read-only connection or
taken under a short lock, so they never wait for evaluation. Events (:mod:`.events`) reach
the listeners on the event bus's thread, never on the evolution thread.
"""

from __future__ import annotations

from typing import Callable

from evolution.evaluation.factory import make_evaluator
from evolution.evaluation.protocol import Evaluator
from evolution.individual import Evaluation
from sim.body import Body
from sim.settings import PhysicsSettings

from ..runs.genome_file import GenomeFile
from ..runs.records import GenerationStats
from ..runs.store import Store
from ..runs.version import code_version
from .body_input import parse_body_input
from .controls import Controls
from .events import Listener
from .forking import Forks
from .lifecycle import Lifecycle
from .queries import Queries
from .replays import Replays
from .state import LabOptions, LabState
from .status import snapshot
from .views import (ActionRecord, BodyView, IndividualView, Replay, LiveGeneration, PairView, PreferenceRecord,
                    PreferenceResult, RunRow, RunSnapshot, RunSummary, SelectionResult, Trajectory)
from .views import Ancestors, ForkView, PushedReplay, ReplaySource

__all__ = ["Lab", "LabOptions"]


class Lab:
    def __init__(self, store: Store, options: LabOptions,
                 evaluator_factory: Callable[..., Evaluator] = make_evaluator):
        self.options = options
        self.version = code_version()
        self._state = s = LabState(store, options, evaluator_factory)
        self._runs = Lifecycle(s)
        self._controls = Controls(s, self._runs)
        self._queries = Queries(s)
        self._replays = Replays(s, self._queries)
        self._forks = Forks(s, self._runs)

    @property
    def skipped(self) -> list[str]:
        """One line per stored run :meth:`start` could not resume."""
        return self._runs.skipped

    @property
    def resumed(self) -> bool:
        """Whether :meth:`start` resumed a stored run (else it created one)."""
        return self._runs.resumed

    # ---- listeners ------------------------------------------------------------------
    def subscribe(self, fn: Listener) -> None:
        """``fn(event)`` for every event (:mod:`app.lab.events`), on the event thread."""
        self._state.events.subscribe(fn)

    def flush_events(self, timeout: float = 30.0) -> bool:
        """Wait until every event so far has been delivered to the listeners."""
        return self._state.events.flush(timeout)

    # ---- lifecycle (.lifecycle) --------------------------------------------------------
    def start(self) -> int:
        """Resume the newest unfinished run, or start a new one on the options. A stored run
        that cannot be resumed is marked ``failed`` (one line in :attr:`skipped`) and the next
        one is tried; a new run on the options must pass its probe like any other."""
        return self._runs.start()

    def shutdown(self) -> None:
        """Stop cleanly: the generation in flight is abandoned (resume recomputes it exactly),
        everything completed is already committed."""
        self._runs.shutdown()

    def restart(self, body_text: str | None = None, body_name: str | None = None, preset: str | None = None,
                variant: str | None = None, seed: int | None = None, keep_population: bool = False,
                terrain: str | None = None) -> int:
        """A new run (the old one stays in the store, reachable, marked stopped); checked
        before anything stops, so a bad request leaves the current run running.
        ``keep_population``: the new run starts from the current run's latest generation,
        its genomes mapped onto the new body / variant (:meth:`fork`; :meth:`fork_message`
        says how many weights were carried), for a preset's worth of generations.
        ``terrain`` (:mod:`sim.terrain`): the ground; None keeps the current run's unless
        ``preset`` is given (then the preset's)."""
        if keep_population:
            return self._forks.keep_population(body_text, body_name, preset, variant, seed, terrain)
        return self._runs.restart(body_text, body_name, preset, variant, seed, terrain)

    def resume_run(self, run_id: int) -> int:
        """Make stored run ``run_id`` the current one (the run browser's *resume*): it goes on
        from its last completed generation (checkpoint and RNG state, like a restart of
        ``serve``), a finished run for another preset's worth of generations (as
        :meth:`resume`). Checked (parsed, probed) before the current run stops, which then
        stays in the store marked stopped; if the stored run cannot start after all, the
        previous one comes back. The current run itself: :meth:`resume`."""
        with self._state.lifecycle:
            if self.current_run_id == run_id:
                self.resume()
                return run_id
            return self._runs.resume_run(run_id)

    # ---- controls (.controls) ------------------------------------------------------------
    def pause(self) -> None:
        """Pause after the generation in flight."""
        self._controls.pause()

    def resume(self) -> None:
        """Resume a paused run; a finished run goes on for another preset's worth of generations."""
        self._controls.resume()

    def step(self) -> None:
        """One generation (also while paused or finished; in aesthetic mode: breed from the
        picks, refused without any: InvalidRequest, nothing changes)."""
        self._controls.step()

    def set_mode(self, mode: str) -> None:
        self._controls.set_mode(mode)

    def mark(self, run_id: int | None, generation: int, index: int, action: str) -> SelectionResult:
        """A human action on an individual of the current run (docs/design.md §7); the same action
        again on the same individual and generation is recorded once (``recorded`` False)."""
        return self._controls.mark(run_id, generation, index, action)

    # ---- the taste model (docs/design.md §10) ------------------------------------------------
    def prefer(self, run_id: int | None, better: tuple[int, int], worse: tuple[int, int],
               same: bool = False) -> PreferenceResult:
        """A pairwise answer on two individuals of one completed generation of the current run;
        the same answer on the same pair again is recorded once (``recorded`` False)."""
        return self._controls.prefer(run_id, better, worse, same)

    def next_pair(self) -> PairView:
        """The next informative "A or B" question on the current run's last completed generation."""
        return self._controls.next_pair()

    def set_steer_weight(self, weight: float) -> None:
        self._controls.set_steer_weight(weight)

    def preferences(self, run_id: int) -> list[PreferenceRecord]:
        return self._queries.preferences(run_id)

    def validate_body(self, text: str, name: str = "body") -> Body:
        """Check a body as the lab would take it; changes nothing."""
        return parse_body_input(text, name)

    # ---- the current run ------------------------------------------------------------------
    def snapshot(self) -> RunSnapshot:
        return snapshot(self._state)

    @property
    def current_run_id(self) -> int | None:
        cur = self._state.current
        return cur.run_id if cur else None

    def live(self) -> LiveGeneration | None:
        """The latest completed generation of the current run (heads with their replays)."""
        with self._state.lock:
            return self._state.live

    def body(self) -> BodyView:
        """The current run's body file (before the first run: the one it will start with)."""
        cur = self._state.current
        if cur is None:
            return BodyView(self.options.body_name, self.options.body_text)
        return BodyView.of(cur.body)

    def current_body(self) -> Body | None:
        cur = self._state.current
        return cur.body if cur else None

    def physics(self) -> PhysicsSettings:
        cur = self._state.current
        return cur.runner.config.physics if cur else PhysicsSettings()

    def workers(self) -> int | None:
        """How many workers evaluate the current run (None before the first run)."""
        cur = self._state.current
        return cur.evaluator.workers if cur else None

    def null_evaluation(self) -> Evaluation | None:
        """The null-AI's evaluation of the current run (motors off, §8 Fig. 12), with poses."""
        cur = self._state.current
        return cur.runner.null_evaluation if cur else None

    # ---- replays in a child process (.replays) -----------------------------------------------
    def null_fall(self, frame_dt: float):
        """The current run's null-AI over its whole episode as poses every ``frame_dt`` s (the
        showcase's fall), simulated in a child process with the probe's time limit; None
        before the first run. A failure is an InvalidRequest (one line)."""
        return self._replays.null_fall(frame_dt)

    def bundled_walker(self, frame_dt: float = 0.02) -> Replay:
        """The bundled walker (``bodies/walker.genome.json``) re-simulated over its whole
        episode next to the null-AI's fall, in a child process with a time limit."""
        return self._replays.bundled_walker(frame_dt)

    def elite_full(self, run_id: int, generation: int, seconds: float | None = None,
                   frame_dt: float = 0.02) -> Replay:
        """The elite of a stored generation re-simulated over its whole episode (``seconds``
        long if given) — past the point where its fitness evaluation stopped (§7.1.4: a drop
        below 75 % ends it) — next to the null-AI's fall, in a child process with a time
        limit (the showcase's filmstrip). ``stopped_at`` is where the evaluation stopped;
        the same genome, config and DART give the same poses up to there."""
        return self._replays.elite_full(run_id, generation, seconds, frame_dt)

    def push_replay(self, run_id: int, generation: int, index: int, time_s: float = 2.0, dv_mps: float = 1.0,
                    direction: str = "back") -> PushedReplay:
        """*Push it*: stored individual ``generation-index`` over its whole episode with a push
        of ``dv_mps`` m/s towards ``direction`` (back, forward, left, right of its facing then)
        at ``time_s``, the episode ``evolab simulate --push`` runs, in a child process with a
        time limit; its poses (as often as its stored replay) and the outcome ("pushed 1.0 m/s
        back at 2.0 s: stayed up 10.0 s", the push as applied, the base's velocity around it).
        A push of 0 is the plain episode bit for bit. Bad input: InvalidRequest; an unknown
        individual: NotFound."""
        return self._replays.push(run_id, generation, index, time_s, dv_mps, direction)

    def replay_source(self, run_id: int, generation: int | None = None, elite: bool = False) -> ReplaySource:
        """What *download replay* exports: generation ``generation``'s heads with their
        replays (kept for a run's latest generation only) or, with ``elite``, its elite's
        trajectory (kept for every generation) next to the null-AI's fall (simulated in a
        child process with a time limit)."""
        return self._replays.replay_source(run_id, generation, elite)

    def ancestors(self, run_id: int, generation: int, index: int, depth: int = 2) -> Ancestors:
        """The ancestors view's material: head ``generation-index`` and its recorded parents
        and grandparents (:meth:`lineage`), each with its replay — the stored one where kept,
        else its evaluation simulated again (in one child process, with a time limit). An
        ancestor in another run on another body has no replay here (``why`` says so)."""
        return self._replays.ancestors(run_id, generation, index, depth)

    # ---- the store (.queries) -----------------------------------------------------------------
    def runs(self) -> list[RunSummary]:
        """Every run in the store, newest first."""
        return self._queries.runs()

    def run_rows(self) -> list[RunRow]:
        """Every run in the store, newest first, with its model and best fitness (the run browser)."""
        return self._queries.run_rows()

    def run_summary(self, run_id: int) -> RunSummary:
        return self._queries.run_summary(run_id)

    def generations(self, run_id: int) -> list[GenerationStats]:
        return self._queries.generations(run_id)

    def actions(self, run_id: int) -> list[ActionRecord]:
        return self._queries.actions(run_id)

    def individuals(self, run_id: int, generation: int) -> list[IndividualView]:
        """The heads of a completed generation with their marks and every action on them."""
        return self._queries.individuals(run_id, generation)

    def lineage(self, run_id: int, generation: int, index: int, depth: int = 2) -> dict:
        """The ancestor tree of head ``generation-index``: its origin and
        its parents', ``depth`` generations deep (:func:`evolution.lineage.ancestor_tree`)."""
        return self._queries.lineage(run_id, generation, index, depth)

    def elite_trajectory(self, run_id: int, generation: int) -> Trajectory | None:
        """The recorded replay of a generation's elite (kept for every generation)."""
        return self._queries.elite_trajectory(run_id, generation)

    def export(self, run_id: int, generation: int | None = None) -> GenomeFile:
        """The genome file of a generation's elite (default: the last complete generation)."""
        return self._queries.export(run_id, generation)

    # ---- runs as a tree (.forking) ----------------------------------------------------------
    def fork(self, run_id: int, generation: int, seed: int | None = None, variant: str | None = None,
             body_text: str | None = None, body_name: str | None = None, preset: str | None = None,
             model: str | None = None, generations: int | None = None, terrain: str | None = None) -> ForkView:
        """*Fork from here*: a new run whose generation 0 is ``generation`` of ``run_id``
        (:func:`app.runs.fork.fork_run`: with nothing changed and no seed it reproduces the
        parent's later generations; another body or variant remaps every genome), which
        becomes the current run. Checked (parsed, probed) before the current run stops; a
        refusal is one line and changes nothing. The fork's first population is made (its
        generation 0 simulated, when it must be) outside the lifecycle lock: meanwhile the
        current run's controls (pause, step, mode, marks) answer at once; only the switch to
        the fork holds it. ``terrain``: another ground (every genome simulated again)."""
        return self._forks.fork(run_id, generation, seed=seed, variant=variant, body_text=body_text,
                                body_name=body_name, preset=preset, model=model, generations=generations,
                                terrain=terrain)

    def fork_message(self, run_id: int) -> str | None:
        """What a stored fork kept, in one line (None for a run that is not a fork)."""
        return self._forks.fork_message(run_id)
