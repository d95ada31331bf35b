"""What the lab tells of its current run: the status snapshot, the live generation, and the
runner's callbacks relayed as events (:mod:`app.lab.events`) — published, never waited on,
so the evolution thread never waits for a listener."""

from __future__ import annotations

from evolution.individual import Individual
from sim.body import Body

from ..runs.records import GenerationStats
from ..runs.runner import Runner, RunListener
from .events import GenerationCompleted, ProgressMoved, StatusChanged
from .state import LabState
from .views import LiveGeneration, Progress, RunSnapshot


def snapshot(s: LabState) -> RunSnapshot:
    """The current run as the UIs show it (taken under a short lock, never waits for evaluation)."""
    with s.lock:
        cur, error = s.current, s.error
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


def push_status(s: LabState) -> None:
    """A :class:`StatusChanged` event, only when the status line changed."""
    with s.status_lock:
        snap = snapshot(s)
        line = snap.status_line()
        if line == s.last_status:
            return
        s.last_status = line
        s.events.publish(StatusChanged(snap))


def live_of(runner: Runner, generation: int, stats: GenerationStats | None, heads, body: Body) -> LiveGeneration:
    """A completed generation of ``runner`` with the marks pending on its heads."""
    pending = runner.pending_marks()
    return LiveGeneration(runner.run_id, generation, tuple(heads), stats, body,
                          tuple(pending.get(h.key) for h in heads))


class Relay(RunListener):
    """The runner's callbacks (on its thread) as the lab's events: publish, never wait."""

    def __init__(self, state: LabState, run_id: int):
        self.state, self.run_id = state, run_id

    def on_progress(self, generation, done, total, elapsed):
        self.state.events.publish(ProgressMoved(self.run_id, generation, done, total, elapsed))

    def on_generation(self, generation: int, stats: GenerationStats, heads: list[Individual]) -> None:
        s = self.state
        with s.lock:
            cur = s.current
            if cur is None or cur.run_id != self.run_id:
                return
        live = live_of(cur.runner, generation, stats, heads, cur.body)
        with s.lock:
            s.live = live
        s.events.publish(GenerationCompleted(live))
        push_status(s)

    def on_status(self, status):
        push_status(self.state)
