"""The lab's GUI panels (docs/design.md §7, §8): a header (status, progress, messages) and one module
per tab — Run, Selection, Graphs, Runs, Body, Showcase, Tree.

:class:`LabGui` is built once per browser tab on that tab's ``client.gui`` for its
:class:`~app.viewer.client.ClientView`, so what a control shows
(validate, preview, showcase, compare, the list of individuals) changes that tab alone and
needs no token: such a control calls its handler directly. Every control that changes the lab goes through
:meth:`LabGui.control`: it checks the token (when the server has one; each tab types it
into its own *token* field) and runs quick lab calls at once, slow ones (restart) on the
tab's own background worker, so the animation never waits. The inputs that describe the run
(seed, preset, body name, body text: :meth:`LabGui.shared`) follow the current run in every
tab, and with a token a change by a tab without it is refused and reverted. Errors are
shown where the user acted, never raised; the header's messages expire after
:data:`MESSAGE_SECONDS`. Labels are stable: tests find widgets by them. No emoji: they
render as empty boxes without an emoji font.
"""

from __future__ import annotations

import time
import traceback

from sim.errors import BodyFileError

from ...lab import LabError, RunSnapshot
from ..style import LEGEND
from .body_tab import BodyTab
from .common import fmt
from .graphs_tab import GraphsTab
from .run_tab import RunTab
from .runs_tab import RunsTab
from .selection_tab import SelectionTab
from .showcase_tab import ShowcaseTab
from .tree_tab import TreeTab

MESSAGE_SECONDS = 20.0  # a message in the header stays this long
INTRO = ("**What you see:** every body on the ground is one individual of the current generation,"
         " replaying its trial in the DART physics engine; ★ marks the generation's best.  \n"
         "**What you can do:** click a body (or its row in *Selection*), then *favour* it, *veto* it"
         " or ask for *more like this*: the next generation is bred with your picks. *Graphs* shows"
         " the learning, *Showcase* the best so far, *Body* the body file.")


class LabGui:
    def __init__(self, gui, view):
        self.gui = gui
        self.view = view
        self.status = gui.add_markdown("**evolab** — starting…")
        self.progress = gui.add_progress_bar(0.0)
        self.progress_text = gui.add_markdown("waiting for the first evaluations")
        self.message = gui.add_markdown("")
        self.intro = gui.add_markdown(INTRO)  # what is on screen and what to do, until dismissed
        self.got_it = gui.add_button("got it", icon="check", hint="hide these two lines (this tab only)")
        self.got_it.on_click(lambda e: self.dismiss_intro())
        self.legend = gui.add_markdown(LEGEND)  # the colours, always in view beside the canvas
        self._expiry: dict[int, tuple[object, float]] = {}  # id(markdown) → (markdown, time it clears)
        self._eta_base: tuple[int, int, float] | None = None  # (generation, done, elapsed) of its first report
        self._shown_in_flight: int | None = None
        self.back = gui.add_button("back to the population", visible=False, icon="arrow-back-up")
        self.back.on_click(lambda e: view.back_to_population())
        if view.token is not None:
            gui.add_markdown("This lab is reachable from the network: type its token into the *token* field"
                             " to make changes.")
        tabs = gui.add_tab_group()
        with tabs.add_tab("Run", icon="player-play"):
            self.run = RunTab(gui, self)
        with tabs.add_tab("Selection", icon="hand-click"):
            self.selection = SelectionTab(gui, self)
        with tabs.add_tab("Graphs", icon="chart-line"):
            self.graphs = GraphsTab(gui, self)
        with tabs.add_tab("Runs", icon="list-details"):
            self.runs = RunsTab(gui, self)
        with tabs.add_tab("Body", icon="pencil"):
            self.body = BodyTab(gui, self)
        with tabs.add_tab("Showcase", icon="movie"):
            self.showcase = ShowcaseTab(gui, self)
        with tabs.add_tab("Tree", icon="git-fork"):
            self.tree = TreeTab(gui, self)

    def dismiss_intro(self) -> None:
        self.intro.visible = self.got_it.visible = False

    @property
    def lab(self):
        return self.view.lab

    # ---- running controls ----------------------------------------------------------------
    def say(self, text: str, where=None, expires: bool | None = None) -> None:
        """Show ``text`` to this tab: in the header, or in ``where`` (a line next to the
        control the user acted on). A message in the header (or with ``expires``) clears
        after MESSAGE_SECONDS; a tab's own status line (``where``) stays by default."""
        target = where if where is not None else self.message
        target.content = text
        if expires if expires is not None else where is None:
            if text:
                self._expiry[id(target)] = (target, time.perf_counter() + MESSAGE_SECONDS)
        else:
            self._expiry.pop(id(target), None)

    def expire(self, now: float) -> None:
        """Clear the messages whose time is up (the animation thread calls this)."""
        for key, (target, until) in list(self._expiry.items()):
            if now >= until:
                self._expiry.pop(key, None)
                target.content = ""

    def guard(self, fn):
        """``fn()`` with its errors shown, never raised into viser's thread pool."""

        def run():
            try:
                fn()
            except Exception as e:
                traceback.print_exc()
                self.say(f"error: {type(e).__name__}: {e}")

        return run

    def control(self, fn, slow: bool = False):
        """A state-changing control: token check, then ``fn(event)`` → message shown."""

        def run(event):
            try:
                msg = fn(event)
            except LabError as e:
                msg = f"refused: {e}"
            except BodyFileError as e:
                msg = f"error: `` {e.line}:{e.column}: {e.message} ``"
            except Exception as e:
                traceback.print_exc()
                msg = f"error: {type(e).__name__}: {e}"
            if msg:
                self.say(msg)

        def callback(event):
            if not self.view.allowed():
                self.refuse(event)
                return
            if slow:
                self.view.submit(run, event)
            else:
                run(event)

        return callback

    def shared(self, handle):
        """A shared input: a change by a client without the token is refused and reverted
        (the server's own changes, ``event.client is None``, always pass)."""
        accepted = [handle.value]

        def on_update(event):
            if event.client is None or self.view.allowed():
                accepted[0] = handle.value
                return
            self.refuse(event)
            handle.value = accepted[0]

        handle.on_update(on_update)
        return handle

    def refuse(self, event) -> None:
        if event.client is not None:
            event.client.add_notification("token required", "type this lab's token into the 'token' field first",
                                          color="red", auto_close_seconds=5.0)

    # ---- displays (called by the view, from the lab's event thread or the worker) ------------
    def show_status(self, info: RunSnapshot) -> None:
        if info.id is None:
            self.status.content = "**evolab** — starting…" + (f"\n\nerror: {info.error}" if info.error else "")
            return
        self._shown_in_flight = info.in_flight
        parts = [f"**run {info.id}** · {info.status}", generations_text(info),
                 f"best of the generation {fmt(info.best)}",
                 f"fitness of a body that does nothing {fmt(info.null_fitness)}", f"mode {info.mode}"]
        if info.pausing_after is not None:
            parts.append(f"pausing after generation {info.pausing_after}")
        tail = f"{info.body} · {info.preset} · {info.variant} · seed {info.seed}"
        if info.parent_run is not None:
            tail += f" · from run {info.parent_run}"
        err = f"\n\nerror: {info.error}" if info.error else ""
        self.status.content = " · ".join(parts) + "  \n" + tail + err
        self.selection.show_mode(info.mode)
        self.selection.follow_steering(info.steer_weight)
        self.selection.show_standing(info.standing)
        self.runs.follow()  # the run browser: on RunChanged, GenerationCompleted, StatusChanged

    def show_progress(self, generation: int, done: int, total: int, elapsed: float) -> None:
        """The generation in flight; the ETA from this generation's own rate, measured from its
        first report on (breeding and the workers' start-up left out)."""
        if generation != self._shown_in_flight:  # the status line names the generation in flight
            self.show_status(self.lab.snapshot())
        frac = done / total if total else 0.0
        self.progress.value = float(max(0.0, min(100.0, 100.0 * frac)))
        base = self._eta_base
        if base is None or base[0] != generation or done < base[1]:
            base = self._eta_base = (generation, done, elapsed)
        eta = eta_seconds(done - base[1], elapsed - base[2], total - done)
        self.progress_text.content = (f"generation {generation} in flight: {done}/{total} evaluations ·"
                                      f" {elapsed:.1f} s" + (f" · ETA {eta:.0f} s" if eta is not None else ""))

    def show_rate(self, hz: float, instances: int, loop: float) -> None:
        self.run.show_rate(hz, instances, loop)

    def show_view(self, view: str) -> None:
        self.back.visible = view not in ("population", "waiting")
        self.selection.show_pair(view == "pair")

    def show_selected(self) -> None:
        self.selection.show_selected()

    def show_history(self) -> None:
        self.selection.show_history()

    # ---- lab events ---------------------------------------------------------------------------
    def _shown_run(self, run_id: int) -> int:
        """The run this tab's graphs show: the one it opened, else the current one."""
        return self.view.opened if self.view.opened is not None else run_id

    def on_run(self, run_id: int) -> None:
        snap = self.lab.snapshot()
        self.show_status(snap)
        self.graphs.show(self._shown_run(run_id))
        self.show_history()
        self.show_selected()
        self.progress.value = 0.0
        self.progress_text.content = f"run {run_id}: {generations_text(snap)}"
        self.run.follow(snap)
        self.body.follow(self.lab.body())

    def on_generation(self, live) -> None:
        self.show_status(self.lab.snapshot())
        self.graphs.show(self._shown_run(live.run_id))
        self.show_history()
        self.show_selected()
        self.progress.value = 100.0
        self.graphs.follow(live.run_id)
        s = live.stats
        self.progress_text.content = (
            f"generation {live.generation} complete: best {fmt(s.best if s else None)},"
            f" mean {fmt(s.mean if s else None)}, {s.evaluations if s else '?'} evaluations in"
            f" {fmt(s.seconds if s else None, 1)} s")


def generations_text(info: RunSnapshot) -> str:
    """One way of counting generations everywhere: numbers from 0; how many are complete
    (e.g. "generation 4 in flight · 4 of 100 complete")."""
    done = f"{info.generation} of {info.generations_target} complete" if info.generations_target else \
        f"{info.generation} complete"
    return f"generation {info.in_flight} in flight · {done}" if info.in_flight is not None else done


def eta_seconds(done: int, seconds: float, left: int) -> float | None:
    """Seconds left at the rate of ``done`` evaluations in ``seconds`` (None: no rate yet)."""
    if done <= 0 or seconds <= 0:
        return None
    return left * seconds / done
