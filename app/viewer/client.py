"""One browser tab's own view of the lab (viser's per-client scene and GUI).

A :class:`ClientView` is made by the hub (:class:`~app.viewer.view.LabView`) when a browser
connects: its :class:`~app.viewer.stage.Stage` draws on ``client.scene``, its
:class:`~app.viewer.gui.LabGui` on ``client.gui``. What it holds is this viewer's alone —
the selection, the view mode (population | showcase | preview | ancestors | pair | waiting),
the "A or B" question it is answering (docs/design.md §10), the run it opened (None: follow
the current run), a pushed replay's marker (*push it*), whether the user moved the camera,
its messages — so a preview, a showcase, a push, a question or a selection in one tab never
changes another.
What it shows of the run (the population, marks, mode, status, progress) comes from the
hub's events, the same for every tab.

Camera rule: the camera frames the population when a new generation
arrives unless this viewer moved it; a new layout (a new run, the showcase, the preview,
*back to the population*) is always framed. A move is the user's when a camera report
from the browser differs from where this view last put the camera, once the browser has
had :data:`CAMERA_SETTLE` s to apply it (its reports of our own move come back first).
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..lab import LabError, NotFound
from . import tableaux
from .pairwise import NAMES, pair_tableau
from .showcase import elite_showcase, push_showcase, walker_showcase
from .stage import Stage
from .style import MARK_WORDS, STANDING_WORDS

CAMERA_SETTLE = 0.75  # s after a camera move of ours during which the browser's reports are echoes
PICK_WINDOW = 0.5  # s: a scene click this soon after a body's click is that same click's other half
CAMERA_TOLERANCE = 0.02  # m: a reported camera this close to ours is ours


class ClientView:
    """Attributes tests and tools may read: ``selected`` (index in the shown generation, or
    None), ``selected_generation``, ``view``, ``pair`` (the question shown, a PairView, or
    None), ``opened``, ``camera_moved``, ``stage`` (its ``tableau`` and ``instances``),
    ``gui`` (the :class:`~app.viewer.gui.LabGui` panels)."""

    def __init__(self, hub, client):
        from .gui import LabGui

        self.hub = hub
        self.client = client
        self.lab = hub.lab
        self.token = hub.token
        self.selected: int | None = None
        self.selected_generation: int | None = None
        self.selected_head = None  # the selected individual as it was when selected (it may leave the stage)
        self.view = "waiting"
        self.pair = None  # the "A or B" question on screen (view "pair")
        self.push_marker = None  # the pushed replay's arrow (a showcase of *push it*)
        self.opened: int | None = None
        self.camera_moved = False
        self.closed = False
        self._lock = threading.RLock()
        # this tab's slow calls (preview, showcase, downloads, restart), in the order it asked;
        # another tab's never wait behind them
        self._work = ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"evolab-tab-{client.client_id}")
        self._camera_target = None
        self._camera_set_at = 0.0
        self._picked_at = -PICK_WINDOW  # when a body was last clicked (monotonic s)
        self._token_field = None
        if self.token is not None:
            self._token_field = client.gui.add_text(
                "token", "", hint="this lab is reachable from the network: type its token to make changes",
                order=-100)
        self.stage = Stage(client.scene, client.atomic, self._on_pick)
        self.gui = LabGui(client.gui, self)
        client.scene.on_click()(self._on_scene_click)
        client.camera.on_update(self._on_camera)

    @property
    def live(self):
        """The current run's latest completed generation (shared)."""
        return self.hub.live

    # ---- from the hub -----------------------------------------------------------------------
    def refresh(self) -> None:
        """Show the shared state as it is now (a new tab, or events missed while building)."""
        run_id = self.lab.current_run_id
        if run_id is not None:
            self.gui.on_run(run_id)
        live = self.hub.live
        if live is not None:
            self.gui.on_generation(live)
        self.gui.show_status(self.lab.snapshot())
        with self._lock:
            tab = self.hub.population
            if tab is not None and self.view in ("population", "waiting"):
                self.view = "waiting" if tab.kind == "waiting" else "population"
                self._show(tab, frame=True)

    def on_run(self, run_id: int, tab) -> None:
        """A new (or resumed) run: a preview, a population or an "A or B" question (answers act
        on the current run) gives way to its body at rest (a showcase stays: it names its
        run); the selection goes."""
        with self._lock:
            self.selected = self.selected_generation = None
            if self.view == "pair":
                self.pair = None
            if self.view in ("population", "waiting", "preview", "pair"):
                self.view = "waiting"
                if tab is not None:
                    self._show(tab, frame=True)
                else:
                    self.gui.show_view(self.view)
        self.gui.on_run(run_id)

    def on_generation(self, live, tab) -> None:
        """A new generation: its population replaces the old one (framed unless this viewer
        moved the camera). The selection stays on the individual it names (generation, index):
        off the stage now, still shown in the Selection tab and still markable (a mark on an
        earlier generation's individual is applied as the strategy defines, docs/design.md §7).
        An "A or B" question stays until it is answered or left: it names stored individuals."""
        with self._lock:
            if self.view in ("population", "waiting"):
                self.view = "population"
                self._show(tab, frame=not self.camera_moved)
        self.gui.on_generation(live)

    def on_marks(self, live) -> None:
        with self._lock:
            self._recolor()
        self.gui.show_history()
        self.gui.show_selected()

    def on_status(self, snap) -> None:
        self.gui.show_status(snap)

    def on_progress(self, event) -> None:
        self.gui.show_progress(event.generation, event.done, event.total, event.elapsed)

    def tick(self, now: float) -> bool:
        """The animation thread: this tab's frame due at ``now``; expired messages go."""
        if self.closed:
            return False
        self.gui.expire(now)
        marker = self.push_marker
        if marker is not None:
            marker.tick(now)
        return self.stage.tick(now)

    def show_rate(self, hz: float) -> None:
        if not self.closed:
            self.gui.show_rate(hz, self.stage.instances, self.stage.loop_seconds)

    # ---- the stage ------------------------------------------------------------------------------------
    def _looks(self, tab):
        """(colours, labels, the selected track) of ``tab`` as this viewer sees it, or
        (None, None, None) for a tableau that is not the current population."""
        live = self.hub.live
        if tab is None or tab.kind != "population" or live is None or live.run_id != tab.run_id \
                or live.generation != tab.generation:
            return None, None, None
        sel = self.selected if self.selected_generation == live.generation else None
        return (*tableaux.population_looks(live, tab), sel)

    def _recolor(self) -> None:
        tab = self.stage.tableau
        colors, labels, sel = self._looks(tab)
        if colors is not None:
            self.stage.set_colors(colors)
            self.stage.set_labels(labels)
            self.stage.set_halo(sel)

    def _show(self, tab, frame: bool) -> None:
        if self.push_marker is not None:  # whatever comes next, the push it marked is gone
            self.push_marker.remove()
            self.push_marker = None
        colors, labels, sel = self._looks(tab)
        self.stage.show(tab, colors, labels, sel)
        if frame:
            self.frame(tab)
        self.gui.show_view(self.view)

    def frame(self, tab=None) -> None:
        """Point this viewer's camera at ``tab`` (default: what its stage shows)."""
        tab = tab if tab is not None else self.stage.tableau
        if tab is None:
            return
        pos, look = tableaux.camera_for(tab)
        self._camera_target = (np.asarray(pos, float), np.asarray(look, float))
        self._camera_set_at = time.monotonic()
        self.camera_moved = False
        try:
            self.client.camera.position = pos
            self.client.camera.look_at = look
        except (AssertionError, ValueError):  # no camera report from the browser yet: viser can't move it
            pass

    def _on_camera(self, camera) -> None:
        """A camera report from the browser: the user's move, or the echo of ours."""
        target = self._camera_target
        if target is None or time.monotonic() - self._camera_set_at < CAMERA_SETTLE:
            return
        pos, look = np.asarray(camera.position, float), np.asarray(camera.look_at, float)
        if np.abs(pos - target[0]).max() > CAMERA_TOLERANCE or np.abs(look - target[1]).max() > CAMERA_TOLERANCE:
            self.camera_moved = True

    def show_tableau(self, tab) -> None:
        """Put any tableau (e.g. an individual's ancestors) on this viewer's stage, framed."""
        with self._lock:
            self.view = tab.kind
            self._show(tab, frame=True)

    # ---- selection ------------------------------------------------------------------------------------
    def _on_pick(self, index: int, client=None, segment: int | None = None) -> None:
        """A body clicked: in the population it is selected; in the preview the clicked
        segment is chosen in the Body tab's segment sizes (the edited body's, or the current
        one's, whose ids are the same where the edit kept the tree)."""
        self._picked_at = time.monotonic()
        if self.view == "preview" and segment is not None:
            body = self._preview_segment(segment)
            if body is not None:
                self.gui.body.pick_segment(body)
            return
        self.select(index)

    def _preview_segment(self, k: int) -> int | None:
        """The segment id of geometry index ``k`` of the preview shown (the current body's
        segments first, then the edited one's, each in tree order)."""
        tab = self.stage.tableau
        bodies = tab.info.get("bodies") if tab is not None else None
        if not bodies:
            return None
        for order in bodies:
            if k < len(order):
                return order[k]
            k -= len(order)
        return None

    def _on_scene_click(self, event) -> None:
        """A click anywhere in this viewer's scene: on empty ground it deselects (a click on a
        body is the body's own click, which selects). One click of the pointer on a body sends
        both, in either order, and the scene's ray is tested against the server's pose of now,
        which the page drew a moment later (a moving body may have left the ray): within
        :data:`PICK_WINDOW` of a body's click it is that click, and changes nothing."""
        if self.view != "population" or time.monotonic() - self._picked_at < PICK_WINDOW:
            return
        if self.stage.hit(event.ray_origin, event.ray_direction) is None:
            self.select(None)

    def select(self, index: int | None, live=None) -> None:
        """Select individual ``index`` of the shown generation, or of ``live`` (a generation
        that was shown: a row clicked as the next one arrived acts on what it showed);
        None: deselect."""
        with self._lock:
            shown = self.hub.live
            if live is None:
                live = shown
            elif shown is None or live.run_id != shown.run_id or live.generation > shown.generation:
                return  # another run's generation, or one not shown yet
            if index is None:
                if self.selected is None:
                    return
                self.selected = self.selected_generation = None
            else:
                if self.view != "population" or live is None or not 0 <= index < len(live.heads):
                    return
                self.selected, self.selected_generation = index, live.generation
                self.selected_head = live.heads[index]
            self._recolor()
        self.gui.show_selected()

    def mark_selected(self, action: str) -> str:
        """Apply a human action (favour / elite / veto / more / less / clear, docs/design.md
        §7) to the selected individual."""
        with self._lock:
            live, index, gen = self.hub.live, self.selected, self.selected_generation
        if live is None or index is None or gen is None:
            return "select an individual first: click one in the scene or in the list"
        r = self.lab.mark(live.run_id, gen, index, action)
        what = f"#{index} of generation {gen}" + ("" if gen == live.generation else " (an earlier generation)")
        if not r.recorded:
            if action in STANDING_WORDS:
                return f"{what} is already marked {STANDING_WORDS[action]} this: nothing new recorded"
            return (f"{what} has no mark: nothing to clear" if action == "clear" and r.mark is None else
                    f"{what} is already {MARK_WORDS.get(action, 'cleared')}: nothing new recorded")
        if action == "clear":
            return f"cleared the mark of {what}"
        if action in STANDING_WORDS:
            kept = "favoured, and kept" if action == "more" else "kept"
            return (f"{STANDING_WORDS[action]} {what} ({kept} as a standing preference until cleared);"
                    f" applies when generation {r.applies_at} is bred")
        return f"{MARK_WORDS[action]} {what}; applies when generation {r.applies_at} is bred"

    # ---- "A or B" (docs/design.md §10) --------------------------------------------------------
    def compare(self) -> str:
        """Show the lab's next "A or B" question in this tab alone: its two individuals side
        by side, large, replaying in sync (:func:`app.viewer.pairwise.pair_tableau`). Returns
        the question, or why there is none (never raises a lab error)."""
        try:
            pair = self.lab.next_pair()
        except LabError as e:  # NotFound before the first generation, Starting ...
            return str(e)
        live = next((lv for lv in (self.lab.live(), self.hub.live) if lv is not None and lv.run_id == pair.run_id
                     and lv.generation == pair.generation), None)
        if live is None:  # the generation it names has just been replaced
            return "the run has just moved on to a new generation: ask again"
        a, b = pair_indices(pair)
        tab = pair_tableau(live, a, b, self.lab.physics())
        with self._lock:
            again = self.view == "pair" and self.pair == pair
            self.pair = pair
            self.view = "pair"
            self._show(tab, frame=True)
        ha, hb = live.heads[a], live.heads[b]
        return (f"generation {pair.generation}: {NAMES[0]} = #{a} (fitness {ha.fitness:.3f}), {NAMES[1]} = #{b}"
                f" (fitness {hb.fitness:.3f}). Which moves the way you like?"
                + (" (The same two again: the model has no other question on this generation.)" if again else ""))

    def answer(self, choice: str) -> str:
        """Answer the question on screen: ``choice`` "A", "B" (that one is better) or "same";
        stored by the lab (:meth:`app.lab.Lab.prefer` on the question's run), then the next
        question is shown. Returns what was stored, when it applies, and the next question."""
        with self._lock:
            pair = self.pair if self.view == "pair" else None
        if pair is None:
            return "nothing to answer: *compare two (A or B)* first"
        g = pair.generation
        a, b = pair_indices(pair)
        better, worse = (b, a) if choice == "B" else (a, b)
        r = self.lab.prefer(pair.run_id, (g, better), (g, worse), same=choice == "same")
        said = (f"A (#{a}) and B (#{b}) alike" if choice == "same" else
                f"{choice} (#{better}) better than {'B' if choice == 'A' else 'A'} (#{worse})")
        said += (f": applies when generation {r.applies_at} is bred" if r.recorded
                 else ": already answered so, nothing new recorded")
        return f"{said}. Next: {self.compare()}"

    # ---- views ---------------------------------------------------------------------------------------
    def back_to_population(self) -> None:
        with self._lock:
            self.pair = None
            tab = self.hub.population
            self.view = "waiting" if tab is None or tab.kind == "waiting" else "population"
            if tab is not None:
                self._show(tab, frame=True)
            else:
                self.gui.show_view(self.view)
        self.say("")

    def open_run(self, run_id: int | None) -> str:
        """Look at a stored run read-only (its graphs, its elites through the showcase) while
        the current run goes on; None: follow the current run again."""
        self.opened = run_id
        shown = run_id if run_id is not None else self.lab.current_run_id
        if shown is not None:
            self.gui.graphs.show(shown)
        return "following the current run" if run_id is None else f"opened run {run_id} (read-only)"

    def showcase(self, generation: int, run_id: int | None = None) -> str:
        """The elite of ``generation`` (of ``run_id``, default the opened or current run)
        alone next to the null-AI's fall, both over the whole episode, with filmstrips
        (Fig. 12/13; :mod:`app.viewer.showcase`). Slow: call it off the GUI thread."""
        lab = self.lab
        run_id = run_id if run_id is not None else (self.opened if self.opened is not None else lab.current_run_id)
        tab, message = elite_showcase(lab, run_id, generation)
        if tab is not None:
            with self._lock:
                self.view = "showcase"
                self._show(tab, frame=True)
        return message

    def showcase_walker(self) -> str:
        """The bundled walker (bodies/walker.genome.json) over its whole episode next to the
        null-AI's fall, with filmstrips of both. Slow: call it off the GUI thread."""
        tab, message = walker_showcase(self.lab)
        with self._lock:
            self.view = "showcase"
            self._show(tab, frame=True)
        return message

    def push_target(self) -> tuple[int, int, int]:
        """(run, generation, index) *push it* acts on: the individual selected in this tab,
        else the elite of the Showcase tab's generation (of the opened run, else the current
        one). LabError when there is none."""
        with self._lock:
            live, index, gen = self.hub.live, self.selected, self.selected_generation
        if live is not None and index is not None and gen is not None:
            return live.run_id, gen, index
        run_id = self.opened if self.opened is not None else self.lab.current_run_id
        if run_id is None:
            raise NotFound("the lab is starting: no individual to push yet")
        g = int(self.gui.showcase.generation.value)
        gens = self.lab.generations(run_id)
        if not 0 <= g < len(gens):
            raise NotFound(f"run {run_id} has no complete generation {g}: select an individual or choose"
                           f" a generation{f' (0..{len(gens) - 1})' if gens else ''}")
        return run_id, g, gens[g].elite_index

    def push(self, direction: str, dv_mps: float, time_s: float) -> str:
        """*Push it*: the individual :meth:`push_target` names, its whole episode simulated again
        with the push (:func:`app.viewer.showcase.push_showcase`), shown in this tab's showcase
        with the push marked (:class:`~app.viewer.showcase.PushMarker`); the message says what
        followed. Slow: call it off the GUI thread. A lab refusal is the message."""
        try:
            run_id, g, i = self.push_target()
            tab, marker, message = push_showcase(self.lab, run_id, g, i, time_s, dv_mps, direction)
        except LabError as e:
            return f"refused: {e}"
        with self._lock:
            self.view = "showcase"
            self._show(tab, frame=True)
            if marker is not None and not self.closed:
                marker.start(self.client.scene)
                self.push_marker = marker
        return message

    def preview(self, body) -> str:
        """The edited body at rest as DART builds it, next to the current run's body (this
        viewer only)."""
        tab, text = tableaux.preview(body, self.lab.physics(), current=self.lab.current_body())
        with self._lock:
            self.view = "preview"
            self._show(tab, frame=True)
        return text

    # ---- acting -------------------------------------------------------------------------------------
    def allowed(self, client_id: int | None = None) -> bool:
        """True if state-changing controls may act for this viewer (no token, or it typed it)."""
        if self.token is None:
            return True
        return self.hub.policy.token_ok(self._token_field.value if self._token_field is not None else "")

    def submit(self, fn, *args):
        """Run ``fn(*args)`` on this tab's background worker (slow lab calls)."""
        return self._work.submit(fn, *args)

    def close(self) -> None:
        """The tab is gone: nothing more is drawn for it; its queued slow calls are dropped."""
        self.closed = True
        self._work.shutdown(wait=False, cancel_futures=True)

    def say(self, text: str) -> None:
        """A message to this viewer alone (it expires)."""
        self.gui.say(text)


def pair_indices(pair) -> tuple[int, int]:
    """The indices of a PairView's "G-I" ids."""
    return int(pair.a.rsplit("-", 1)[1]), int(pair.b.rsplit("-", 1)[1])
