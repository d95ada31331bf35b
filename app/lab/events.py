"""What the lab tells its listeners, and the thread that tells them.

Events are frozen records. The runner's thread only *publishes* them: the listeners (the
viewer building its tableau, the GUI reading the store) run on the bus's own dispatcher
thread, one event after another in publication order, so no listener ever slows down
evolution and a broken listener never stops it. Progress events that pile up while a
listener is busy are coalesced: only the newest is delivered.
"""

from __future__ import annotations

import threading
import traceback
from collections import deque
from dataclasses import dataclass
from typing import Callable

from .views import LiveGeneration, RunSnapshot


@dataclass(frozen=True)
class RunChanged:
    """A run became the lab's current run (started, resumed, or replacing another)."""

    run_id: int
    resumed: bool = False  # a stored run going on (start-up, the run browser, a failed switch's rollback)


@dataclass(frozen=True)
class StatusChanged:
    """The run's status line changed (published only when it does)."""

    run: RunSnapshot


@dataclass(frozen=True)
class ProgressMoved:
    """Evaluations done in the generation in flight."""

    run_id: int
    generation: int
    done: int
    total: int
    elapsed: float


@dataclass(frozen=True)
class GenerationCompleted:
    live: LiveGeneration
    restored: bool = False  # the last stored generation of a run just made current, not a new one


@dataclass(frozen=True)
class MarksChanged:
    """A human action (docs/design.md §7); ``live`` is the shown generation with its marks, if current."""

    live: LiveGeneration | None
    generation: int
    index: int
    action: str


Event = RunChanged | StatusChanged | ProgressMoved | GenerationCompleted | MarksChanged
Listener = Callable[[Event], None]


class EventBus:
    """Publish from any thread; listeners run on one dispatcher thread."""

    def __init__(self):
        self._listeners: list[Listener] = []
        self._queue: deque[Event] = deque()
        self._cond = threading.Condition()
        self._busy = False
        self._closed = False
        self._thread = threading.Thread(target=self._dispatch, name="evolab-events", daemon=True)
        self._thread.start()

    def subscribe(self, fn: Listener) -> None:
        with self._cond:
            self._listeners.append(fn)

    def publish(self, event: Event) -> None:
        with self._cond:
            if self._closed:
                return
            if isinstance(event, ProgressMoved) and self._queue and isinstance(self._queue[-1], ProgressMoved):
                self._queue[-1] = event  # a newer count replaces one not yet delivered
            else:
                self._queue.append(event)
            self._cond.notify_all()

    def flush(self, timeout: float = 30.0) -> bool:
        """Wait until every event published so far has been delivered (for tests and tools)."""
        with self._cond:
            return self._cond.wait_for(lambda: not self._queue and not self._busy, timeout)

    def close(self, timeout: float = 5.0) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _dispatch(self) -> None:
        while True:
            with self._cond:
                self._busy = False
                self._cond.notify_all()
                self._cond.wait_for(lambda: self._queue or self._closed)
                if not self._queue:
                    return  # closed and drained
                event = self._queue.popleft()
                listeners = list(self._listeners)
                self._busy = True
            for fn in listeners:
                try:
                    fn(event)
                except Exception:  # a broken listener must not stop the others, nor evolution
                    traceback.print_exc()
