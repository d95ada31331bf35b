"""The Viser lab (docs/design.md §8) on a :class:`~app.lab.Lab`: the shared hub of every browser tab.

:class:`LabView` is what ``evolab serve`` builds: ``LabView(server, lab, policy=...)``
(the lab's :class:`~app.lab.access.AccessPolicy`, whose token the GUI's changes need). It
subscribes to the lab's events and keeps only what every viewer shares: the live
generation and its population tableau (built once per generation, :mod:`app.viewer.tableaux`).
Everything a person looks at — the selection, the preview, the showcase, the opened run,
the camera, the messages — belongs to one browser tab: a :class:`~app.viewer.client.ClientView`
created in ``server.on_client_connect`` on that client's own ``client.scene`` and
``client.gui``, dropped on disconnect. Every lab event is forwarded to
every ClientView, so the run, its marks, mode, status and progress update everyone.

Threads: lab events arrive on the lab's event thread (never the evolution thread), where
the tableau is built and the clients' GUIs are updated; slow lab calls from a GUI
(restart, preview, showcase) run on that tab's own background worker; one animation thread
ticks every client's stage at real time and only slices arrays; its rate is measured
server-side (:attr:`LabView.tick_hz`, shown in each Run tab's diagnostics). The view talks
to the lab alone (no store, no runner).
"""

from __future__ import annotations

import threading
import time
import traceback
from collections import deque

from ..lab import GenerationCompleted, MarksChanged, ProgressMoved, RunChanged, StatusChanged
from ..lab.access import AccessPolicy
from . import tableaux
from .client import ClientView

PROGRESS_PERIOD = 0.25  # s between progress updates sent to the browsers


class LabView:
    """Attributes tests and tools may read: ``clients`` (client id → ClientView),
    ``live`` (the latest generation), ``population`` (its tableau, or the waiting one),
    ``tick_hz`` (measured animation rate), ``token`` (bytes, or None)."""

    def __init__(self, server, lab, token: str | None = None, fps: float = 40.0, policy: AccessPolicy | None = None):
        self.server = server
        self.lab = lab
        self.policy = policy if policy is not None else AccessPolicy.for_bind("127.0.0.1", (), token)
        self.token = self.policy.token  # bytes, or None: no token needed
        self.fps = float(fps)
        self.tick_hz = 0.0
        self.live = None
        self.population: tableaux.Tableau | None = None
        self.clients: dict[int, ClientView] = {}
        self._closed = False
        self._stop = threading.Event()
        self._lock = threading.RLock()
        self._last_progress = (None, 0.0)  # (generation, time) of the last progress forwarded
        server.scene.set_up_direction("+z")
        server.scene.configure_environment_map("warehouse", environment_intensity=0.45)
        server.on_client_connect(self.connect)
        server.on_client_disconnect(self.disconnect)
        lab.subscribe(self._on_event)
        self._thread = threading.Thread(target=self._animate, name="evolab-animation", daemon=True)
        self._thread.start()

    # ---- lifecycle -----------------------------------------------------------------------
    def close(self) -> None:
        """Stop the animation thread and every tab's background worker (the lab keeps running)."""
        self._closed = True
        self._stop.set()
        self._thread.join(2.0)
        for cv in self._each():
            cv.close()

    def connect(self, client) -> ClientView:
        """A new browser tab: its own view, showing the shared population (or whatever
        ``client`` is: anything with viser's ``client_id, scene, gui, camera, atomic``)."""
        cv = ClientView(self, client)
        with self._lock:
            self.clients[client.client_id] = cv
        cv.refresh()  # events that arrived while it was being built
        return cv

    def disconnect(self, client) -> None:
        with self._lock:
            cv = self.clients.pop(client.client_id, None)
        if cv is not None:
            cv.close()

    def _each(self) -> list[ClientView]:
        with self._lock:
            return list(self.clients.values())

    # ---- the animation thread ----------------------------------------------------------------
    def _animate(self) -> None:
        period = 1.0 / self.fps
        stamps: deque[float] = deque()
        shown = 0.0
        nxt = time.perf_counter()
        while not self._stop.is_set():
            now = time.perf_counter()
            ticked = False
            for cv in self._each():
                try:
                    ticked = cv.tick(now) or ticked
                except Exception:  # never let a bad frame stop the animation
                    traceback.print_exc()
            if ticked:
                stamps.append(now)
            while stamps and now - stamps[0] > 2.0:
                stamps.popleft()
            if len(stamps) > 1 and stamps[-1] > stamps[0]:
                self.tick_hz = (len(stamps) - 1) / (stamps[-1] - stamps[0])
            if now - shown > 1.0:
                shown = now
                for cv in self._each():
                    cv.show_rate(self.tick_hz)
            nxt += period
            delay = nxt - time.perf_counter()
            if delay < -period:  # fell behind (a long pause): don't burst to catch up
                nxt = time.perf_counter()
                delay = 0.0
            if delay > 0:
                self._stop.wait(delay)

    # ---- lab events (the lab's event thread) -------------------------------------------------------
    def _on_event(self, event) -> None:
        if self._closed:
            return
        if isinstance(event, GenerationCompleted):
            self._on_generation(event.live)
        elif isinstance(event, MarksChanged):
            self._on_marks(event)
        elif isinstance(event, ProgressMoved):
            self._on_progress(event)
        elif isinstance(event, StatusChanged):
            for cv in self._each():
                cv.on_status(event.run)
        elif isinstance(event, RunChanged):
            self._on_run(event.run_id)

    def _frame_new_clients(self, tab) -> None:
        """What a browser opened from now on sees first (viser's initial camera)."""
        if tab is None:
            return
        pos, look = tableaux.camera_for(tab)
        self.server.initial_camera.position = pos
        self.server.initial_camera.look_at = look

    def _on_run(self, run_id: int) -> None:
        """A new (or resumed) run: until its first generation, its body stands at rest."""
        with self._lock:
            self.live = None
            self.population = tableaux.waiting(run_id, self.lab.current_body(), self.lab.physics(),
                                               self.lab.null_evaluation())
            self._frame_new_clients(self.population)
        for cv in self._each():
            cv.on_run(run_id, self.population)

    def _on_generation(self, live) -> None:
        tab = tableaux.population(live, self.lab.physics())
        with self._lock:
            self.live = live
            self.population = tab
            self._frame_new_clients(tab)
        for cv in self._each():
            cv.on_generation(live, tab)

    def _on_marks(self, event: MarksChanged) -> None:
        with self._lock:
            live = self.live
            if event.live is not None and live is not None and event.live.run_id == live.run_id \
                    and event.live.generation == live.generation:
                self.live = live = event.live
        for cv in self._each():
            cv.on_marks(live)

    def _on_progress(self, event: ProgressMoved) -> None:
        now = time.perf_counter()
        gen, last = self._last_progress
        if event.done < event.total and gen == event.generation and now - last < PROGRESS_PERIOD:
            return
        self._last_progress = (event.generation, now)
        for cv in self._each():
            cv.on_progress(event)
