"""The lab's GUI panels (SPEC §7, §8): a header (status, progress, messages) and one module
per tab — Run, Selection, Graphs, Body, Showcase.

:class:`LabGui` builds them on a viser ``gui`` handle (``server.gui``, shared by every
browser; or one client's ``client.gui``) for a :class:`~app.viewer.view.LabView`. Every
control that changes the lab goes through :meth:`LabGui.control`: it checks the token
(when the server has one; each browser types it into its own, unshared *token* field) and
runs quick lab calls at once, slow ones (restart) on the view's background worker, so the
animation never waits. Every browser shares these panels and the scene, so with a token
*every* control needs it — also those that only change what is shown (validate, preview,
showcase, compare, upload: :meth:`LabGui.gated`), and every shared input (seed, body name,
body text, …: :meth:`LabGui.shared`), whose change by a client without the token is
refused and reverted. Errors are shown, never raised. Labels are stable: tests find widgets by
them.
"""

from __future__ import annotations

import traceback

from sim.errors import BodyFileError

from ...lab import LabError, RunSnapshot
from .body_tab import BodyTab
from .common import fmt
from .graphs_tab import GraphsTab
from .run_tab import RunTab
from .selection_tab import SelectionTab
from .showcase_tab import ShowcaseTab
from .tree_tab import TreeTab


class LabGui:
    def __init__(self, gui, view):
        self.gui = gui
        self.view = view
        self.status = gui.add_markdown("**evolab** — starting…")
        self.progress = gui.add_progress_bar(0.0)
        self.progress_text = gui.add_markdown("waiting for the first evaluations")
        self.message = gui.add_markdown("")
        self.back = gui.add_button("back to the population", visible=False, icon="arrow-back-up")
        self.back.on_click(lambda e: view.back_to_population())
        if view.token is not None:
            gui.add_markdown("🔒 This lab is reachable from the network: type its token into the *token* field"
                             " to make changes.")
        tabs = gui.add_tab_group()
        with tabs.add_tab("Run", icon="player-play"):
            self.run = RunTab(gui, self)
        with tabs.add_tab("Selection", icon="hand-click"):
            self.selection = SelectionTab(gui, self)
        with tabs.add_tab("Graphs", icon="chart-line"):
            self.graphs = GraphsTab(gui, self)
        with tabs.add_tab("Body", icon="pencil"):
            self.body = BodyTab(gui, self)
        with tabs.add_tab("Showcase", icon="movie"):
            self.showcase = ShowcaseTab(gui, self)
        with tabs.add_tab("Tree", icon="git-fork"):
            self.tree = TreeTab(gui, self)

    @property
    def lab(self):
        return self.view.lab

    # ---- running controls ----------------------------------------------------------------
    def say(self, text: str, where=None) -> None:
        (where or self.message).content = text

    def guard(self, fn):
        """``fn()`` with its errors shown, never raised into viser's thread pool."""

        def run():
            try:
                fn()
            except Exception as e:
                traceback.print_exc()
                self.say(f"⚠️ {type(e).__name__}: {e}")

        return run

    def control(self, fn, slow: bool = False):
        """A state-changing control: token check, then ``fn(event)`` → message shown."""

        def run(event):
            try:
                msg = fn(event)
            except LabError as e:
                msg = f"⚠️ {e}"
            except BodyFileError as e:
                msg = f"❌ `` {e.line}:{e.column}: {e.message} ``"
            except Exception as e:
                traceback.print_exc()
                msg = f"⚠️ {type(e).__name__}: {e}"
            if msg:
                self.say(msg)

        def callback(event):
            if not self.view.allowed(event.client_id):
                self.refuse(event)
                return
            if slow:
                self.view.submit(run, event)
            else:
                run(event)

        return callback

    def gated(self, fn):
        """A control that changes what every browser sees: ``fn(event)`` if the client may."""

        def callback(event):
            if not self.view.allowed(event.client_id):
                self.refuse(event)
                return
            fn(event)

        return callback

    def shared(self, handle):
        """A shared input: a change by a client without the token is refused and reverted
        (the server's own changes, ``event.client is None``, always pass)."""
        accepted = [handle.value]

        def on_update(event):
            if event.client is None or self.view.allowed(event.client_id):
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
            self.status.content = "**evolab** — starting…" + (f"\n\n⚠️ {info.error}" if info.error else "")
            return
        parts = [f"**run {info.id}** · {info.status}", f"generation {info.generation}/{info.generations_target} done",
                 f"best {fmt(info.best)}", f"null-AI {fmt(info.null_fitness)}", f"mode {info.mode}"]
        if info.paused and info.status == "running":
            parts.append("pausing")
        tail = f"{info.body} · {info.preset} · {info.variant} · seed {info.seed}"
        if info.parent_run is not None:
            tail += f" · from run {info.parent_run}"
        err = f"\n\n⚠️ {info.error}" if info.error else ""
        self.status.content = " · ".join(parts) + "  \n" + tail + err
        self.selection.show_mode(info.mode)

    def show_progress(self, generation: int, done: int, total: int, elapsed: float) -> None:
        frac = done / total if total else 0.0
        self.progress.value = float(max(0.0, min(100.0, 100.0 * frac)))
        eta = elapsed / done * (total - done) if done else None
        self.progress_text.content = (f"generation {generation}: {done}/{total} evaluations · {elapsed:.1f} s"
                                      + (f" · ETA {eta:.1f} s" if eta is not None else ""))

    def show_rate(self, hz: float, instances: int, loop: float) -> None:
        self.run.show_rate(hz, instances, loop)

    def show_view(self, view: str) -> None:
        self.back.visible = view not in ("population", "waiting")

    def show_selected(self) -> None:
        self.selection.show_selected()

    def show_history(self) -> None:
        self.selection.show_history()

    # ---- lab events ---------------------------------------------------------------------------
    def on_run(self, run_id: int) -> None:
        snap = self.lab.snapshot()
        self.show_status(snap)
        self.graphs.show(run_id)
        self.show_history()
        self.show_selected()
        self.progress.value = 0.0
        self.progress_text.content = f"run {run_id}: starting generation 0"
        self.run.follow(snap)
        self.body.follow(self.lab.body())

    def on_generation(self, live) -> None:
        self.show_status(self.lab.snapshot())
        self.graphs.show(live.run_id)
        self.show_history()
        self.show_selected()
        self.progress.value = 100.0
        self.graphs.follow(live.run_id)
        s = live.stats
        self.progress_text.content = (
            f"generation {live.generation} complete: best {fmt(s.best if s else None)},"
            f" mean {fmt(s.mean if s else None)}, {s.evaluations if s else '?'} evaluations in"
            f" {fmt(s.seconds if s else None, 1)} s")
