"""The Viser lab (SPEC §8) on a :class:`~app.lab.Lab`: the stage, the GUI, the animation.

:class:`LabView` is what ``evolab serve`` builds: ``LabView(server, lab, policy=...)``
(the lab's :class:`~app.lab.access.AccessPolicy`, whose token the GUI's changes need). It
subscribes to the lab's events, builds the GUI panels (:mod:`app.viewer.gui`), puts
tableaux (:mod:`app.viewer.tableaux`) on the stage (:mod:`app.viewer.stage`) and runs one
animation thread that replays them at real time; the tick rate is measured server-side
(:attr:`LabView.tick_hz`, also shown in the Run panel).

Threads: lab events arrive on the lab's event thread (never the evolution thread), where
tableaux are built and the GUI's queries run; slow lab calls from the GUI (restart,
preview, showcase) run on the view's one background worker; the animation thread only
slices arrays. The view talks to the lab alone (no store, no runner).

What a person looks at — the selection, the view (population, showcase, preview) — is
the view's own state, separate from the run state every browser shares; today one view
serves every browser (``server.scene``/``server.gui``), and stage and panels take their
viser handles as arguments so that one per client (``client.scene``/``client.gui``) is a
matter of wiring. A selection belongs to the generation on screen and is cleared when the
next generation arrives. Clicking a body selects it.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections import deque
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..lab import GenerationCompleted, MarksChanged, ProgressMoved, RunChanged, StatusChanged
from ..lab.access import AccessPolicy
from . import tableaux
from .showcase import elite_showcase, walker_showcase
from .stage import Stage
from .style import MARK_WORDS


class LabView:
    """Attributes tests and tools may read: ``selected`` (index in the shown generation, or
    None), ``selected_generation``, ``tick_hz`` (measured animation rate), ``view``
    (population | showcase | preview | waiting), ``stage`` (its ``tableau`` and
    ``instances``), ``gui`` (the :class:`~app.viewer.gui.LabGui` panels)."""

    def __init__(self, server, lab, token: str | None = None, fps: float = 40.0, policy: AccessPolicy | None = None):
        from .gui import LabGui

        self.server = server
        self.lab = lab
        self.policy = policy if policy is not None else AccessPolicy.for_bind("127.0.0.1", (), token)
        self.token = self.policy.token  # bytes, or None: no token needed
        self.fps = float(fps)
        self.selected: int | None = None
        self.selected_generation: int | None = None
        self.tick_hz = 0.0
        self.view = "waiting"
        self.live = None
        self.population: tableaux.Tableau | None = None
        self._closed = False
        self._stop = threading.Event()
        self._lock = threading.RLock()
        self._work = ThreadPoolExecutor(max_workers=1, thread_name_prefix="evolab-view")
        self._tokens: dict[int, object] = {}
        self._last_progress = 0.0
        self._camera_key = None
        server.scene.set_up_direction("+z")
        server.scene.configure_environment_map("warehouse", environment_intensity=0.45)
        self.stage = Stage(server.scene, server.atomic, self._on_pick)
        self.gui = LabGui(server.gui, self)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(lambda client: self._tokens.pop(client.client_id, None))
        lab.subscribe(self._on_event)
        self._thread = threading.Thread(target=self._animate, name="evolab-animation", daemon=True)
        self._thread.start()

    # ---- lifecycle -----------------------------------------------------------------------
    def close(self) -> None:
        """Stop the animation thread and the background worker (the lab keeps running)."""
        self._closed = True
        self._stop.set()
        self._thread.join(2.0)
        self._work.shutdown(wait=False, cancel_futures=True)

    def _on_connect(self, client) -> None:
        if self.token is not None:
            self._tokens[client.client_id] = client.gui.add_text(
                "token", "", hint="this lab is reachable from the network: type its token to make changes",
                order=-100)
        tab = self.stage.tableau
        if tab is not None:
            pos, look = tableaux.camera_for(tab)
            client.camera.position = pos
            client.camera.look_at = look

    # ---- the animation thread ----------------------------------------------------------------
    def _animate(self) -> None:
        period = 1.0 / self.fps
        stamps: deque[float] = deque()
        shown = 0.0
        nxt = time.perf_counter()
        while not self._stop.is_set():
            now = time.perf_counter()
            try:
                if self.stage.tick(now):
                    stamps.append(now)
            except Exception:  # never let a bad frame stop the animation
                traceback.print_exc()
            while stamps and now - stamps[0] > 2.0:
                stamps.popleft()
            if len(stamps) > 1 and stamps[-1] > stamps[0]:
                self.tick_hz = (len(stamps) - 1) / (stamps[-1] - stamps[0])
            if now - shown > 1.0:
                shown = now
                self.gui.show_rate(self.tick_hz, self.stage.instances, self.stage.loop_seconds)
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
            self.gui.show_status(event.run)
        elif isinstance(event, RunChanged):
            self._on_run(event.run_id)

    def _on_run(self, run_id: int) -> None:
        """A new (or resumed) run: until its first generation, its body stands at rest."""
        with self._lock:
            self.live = None
            self.selected = self.selected_generation = None
            self.population = tableaux.waiting(run_id, self.lab.current_body(), self.lab.physics(),
                                               self.lab.null_evaluation())
            if self.population is not None and self.view in ("population", "waiting"):
                self.view = "waiting"
                self._show(self.population)
        self.gui.on_run(run_id)

    def _on_generation(self, live) -> None:
        with self._lock:
            self.live = live
            self.selected = self.selected_generation = None
            tab = tableaux.population(live, self.lab.physics())
            self.population = tab
            if self.view in ("population", "waiting"):
                self.view = "population"
                self._show(tab)
        self.gui.on_generation(live)

    def _on_marks(self, event: MarksChanged) -> None:
        with self._lock:
            live = self.live
            if event.live is not None and live is not None and event.live.run_id == live.run_id \
                    and event.live.generation == live.generation:
                self.live = event.live
                self._recolor()
        self.gui.show_history()
        self.gui.show_selected()

    def _on_progress(self, event: ProgressMoved) -> None:
        now = time.perf_counter()
        if event.done < event.total and now - self._last_progress < 0.25:
            return
        self._last_progress = now
        self.gui.show_progress(event.generation, event.done, event.total, event.elapsed)

    # ---- the stage ------------------------------------------------------------------------------------
    def _selected_in(self, live) -> int | None:
        return self.selected if self.selected_generation == live.generation else None

    def _recolor(self) -> None:
        live, tab = self.live, self.population
        if live is None or tab is None or tab.kind != "population":
            return
        tab.colors, tab.labels = tableaux.population_looks(live, tab, self._selected_in(live))
        if self.stage.tableau is tab:
            self.stage.set_colors(tab.colors)
            self.stage.set_labels(tab.labels)

    def _show(self, tab: tableaux.Tableau, move_camera: bool = False) -> None:
        """Put ``tab`` on the stage. Cameras are moved only when the layout changes (a new
        run or body, the showcase, the preview), never between generations of one run."""
        self.stage.show(tab)
        key = (tab.kind, len(tab.frames), tuple(np.round(np.concatenate(tab.bounds), 1)))
        if key != self._camera_key or move_camera:
            self._camera_key = key
            pos, look = tableaux.camera_for(tab)
            self.server.initial_camera.position = pos
            self.server.initial_camera.look_at = look
            for cl in list(self.server.get_clients().values()):
                cl.camera.position = pos
                cl.camera.look_at = look
        self.gui.show_view(self.view)

    # ---- selection ------------------------------------------------------------------------------------
    def _on_pick(self, index: int, client=None) -> None:
        with self._lock:
            if self.view != "population" or self.live is None or not 0 <= index < len(self.live.heads):
                return
            self.selected, self.selected_generation = index, self.live.generation
            self._recolor()
        self.gui.show_selected()

    def mark_selected(self, action: str) -> str:
        """Apply a human action (favour / elite / veto / clear) to the selected individual."""
        with self._lock:
            live, index, gen = self.live, self.selected, self.selected_generation
        if live is None or index is None or gen != live.generation:
            return "select an individual first: click one in the scene"
        self.lab.mark(live.run_id, live.generation, index, action)
        if action == "clear":
            return f"cleared the mark of #{index} (generation {live.generation})"
        return (f"{MARK_WORDS[action]} #{index} of generation {live.generation}; "
                f"applies when generation {live.generation + 1} is bred")

    # ---- views ---------------------------------------------------------------------------------------
    def back_to_population(self) -> None:
        with self._lock:
            tab = self.population
            self.view = "waiting" if tab is None or tab.kind == "waiting" else "population"
            if tab is not None:
                self._show(tab, move_camera=True)
            else:
                self.gui.show_view(self.view)
        self.gui.say("")

    def showcase(self, generation: int) -> str:
        """The elite of ``generation`` (current run) alone next to the null-AI's fall, both
        over the whole episode (:mod:`app.viewer.showcase`). Slow: call it off the GUI thread."""
        tab, message = elite_showcase(self.lab, None, generation)
        if tab is not None:
            with self._lock:
                self.view = "showcase"
                self._show(tab, move_camera=True)
        return message

    def showcase_walker(self) -> str:
        """The bundled walker next to the null-AI's fall. Slow: call it off the GUI thread."""
        tab, message = walker_showcase(self.lab)
        with self._lock:
            self.view = "showcase"
            self._show(tab, move_camera=True)
        return message

    def preview(self, body) -> str:
        """The edited body at rest as DART builds it, next to the current run's body."""
        tab, text = tableaux.preview(body, self.lab.physics(), current=self.lab.current_body())
        with self._lock:
            self.view = "preview"
            self._show(tab, move_camera=True)
        return text

    # ---- token ---------------------------------------------------------------------------------------
    def allowed(self, client_id: int | None) -> bool:
        """True if state-changing controls may act for this client (no token, or it typed it)."""
        if self.token is None:
            return True
        h = self._tokens.get(client_id) if client_id is not None else None
        return self.policy.token_ok(h.value if h is not None else "")

    def submit(self, fn, *args):
        """Run ``fn(*args)`` on the view's background worker (slow lab calls)."""
        return self._work.submit(fn, *args)
