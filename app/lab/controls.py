"""The controls of the current run: pause, resume, step, mode, marks (docs/design.md §7) and
the taste model's answers and weight (docs/design.md §10).

Each acts on the current run under the lifecycle lock (:meth:`Controls._on_current`); what
the runner refuses (a ``ValueError``, an ``IndexError`` for an unknown individual) reaches
the caller as :class:`InvalidRequest` / :class:`NotFound` (:func:`_refusals`).
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import replace
from typing import Iterator

from .errors import Conflict, InvalidRequest, NotFound
from .events import MarksChanged
from .lifecycle import Lifecycle
from .state import Current, LabState
from .status import push_status
from .views import PairView, PreferenceResult, SelectionResult


@contextmanager
def _refusals() -> Iterator[None]:
    """The runner's refusals as the lab's: ValueError → InvalidRequest, IndexError → NotFound."""
    try:
        yield
    except IndexError as e:
        raise NotFound(str(e)) from None
    except ValueError as e:
        raise InvalidRequest(str(e)) from None


class Controls:
    """What the user does to the current run."""

    def __init__(self, state: LabState, lifecycle: Lifecycle):
        self.s, self.lifecycle = state, lifecycle

    @contextmanager
    def _on_current(self, run_id: int | None = None, acts: str = "") -> Iterator[Current]:
        """The current run, under the lifecycle lock (:class:`Starting` before the first run);
        ``run_id`` given: :class:`Conflict` unless it is the current run (``acts``: what the
        refusal says acts on the current run)."""
        with self.s.lifecycle:
            cur = self.s.require()
            if run_id is not None and run_id != cur.run_id:
                raise Conflict(f"run {run_id} is not the current run ({cur.run_id}); {acts} act on the current run")
            yield cur

    def pause(self) -> None:
        with self._on_current() as cur:
            cur.runner.pause()
        push_status(self.s)

    def resume(self) -> None:
        with self._on_current() as cur:
            if not cur.runner.resume():
                r = cur.runner
                self.lifecycle.start_loop(cur, r.settings.generations if r.finished else None)
        push_status(self.s)

    def step(self) -> None:
        with self._on_current() as cur:
            if cur.runner.needs_picks():
                raise InvalidRequest("pick at least one individual first: favour or make elite one, then breed")
            if not cur.runner.step():
                self.lifecycle.start_loop(cur, 1)
        push_status(self.s)

    def set_mode(self, mode: str) -> None:
        with self._on_current() as cur, _refusals():
            cur.runner.set_mode(mode)
        push_status(self.s)

    def set_steer_weight(self, weight: float) -> None:
        with self._on_current() as cur, _refusals():
            cur.runner.set_steer_weight(weight)
        push_status(self.s)

    def mark(self, run_id: int | None, generation: int, index: int, action: str) -> SelectionResult:
        s = self.s
        with self._on_current(run_id, "marks") as cur:
            with _refusals():
                key = cur.runner.key_of(generation, index)
                done = cur.runner.mark(generation, index, action)
            pending = cur.runner.pending_marks()
            with s.lock:
                live = s.live
                if live is not None and live.run_id == cur.run_id:
                    live = s.live = replace(live, marks=tuple(pending.get(h.key) for h in live.heads))
                else:
                    live = None
        if done.recorded:
            s.events.publish(MarksChanged(live, generation, index, action))
            push_status(s)  # more / less / clear change the standing preferences in the status line
        return SelectionResult(done.action_id, cur.run_id, generation, index, action, pending.get(key), done.recorded,
                               done.applies_at)

    def prefer(self, run_id: int | None, better: tuple[int, int], worse: tuple[int, int],
               same: bool = False) -> PreferenceResult:
        if better[0] != worse[0]:
            raise InvalidRequest(f"compare two individuals of one generation (found generations {better[0]} and"
                                 f" {worse[0]})")
        with self._on_current(run_id, "answers") as cur, _refusals():
            done = cur.runner.prefer(better[0], better[1], worse[1], same)
        return PreferenceResult(done.action_id, cur.run_id, f"{better[0]}-{better[1]}", f"{worse[0]}-{worse[1]}",
                                same, done.recorded, done.applies_at)

    def next_pair(self) -> PairView:
        cur = self.s.require()  # no lock: a question is asked on whatever run is current
        pair = cur.runner.next_pair()
        if pair is None:
            raise NotFound("no pair to compare yet: the first generation is not complete, or it has fewer than two"
                           " individuals")
        g, a, b = pair
        return PairView(cur.run_id, g, f"{g}-{a}", f"{g}-{b}")
