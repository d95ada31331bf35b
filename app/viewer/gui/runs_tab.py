"""The Runs tab, the run browser: every run in the store, newest first
(id; body, preset, variant, model and seed as its setup; status, generations, best
fitness, parent run), and per
run *open* (its graphs, generations and elites in this viewer, read-only, while the current
run keeps evolving; *back to the current run* returns), *resume* (it becomes the current
run, :meth:`~app.lab.Lab.resume_run`) and a *compare* tick that puts its best-fitness curve
on the comparison graph (Fig. 25) — no run ids to type.

viser has no table widget: the table is markdown, each run's controls one labelled row
(``run N``: a button group *open* / *resume*, and a checkbox *compare run N*). The opened
run belongs to this viewer (each browser tab has its own GUI and ``ClientView.open_run``).
"""

from __future__ import annotations

import threading

from ...lab import NotFound
from .common import fmt

MAX_GENERATION_LINES = 12  # the opened run's last generations listed (the graphs hold them all)


def run_table(rows, current: int | None, opened: int | None, current_status: str | None = None) -> str:
    """The markdown table of the run browser (``rows``: :class:`~app.lab.RunRow`, newest
    first). Six columns fit the panel: *setup* is body · preset · variant · model · seed.
    The current run's status is the live one (``current_status``: e.g. paused, which the
    store does not record)."""
    if not rows:
        return "no run in the store yet"
    lines = ["| run | setup | status | gens | best | parent |", "|---|---|---|---|---|---|"]
    for r in rows:
        s = r.run
        tags = [t for t, on in (("current", s.id == current), ("open", s.id == opened)) if on]
        parent = "–" if s.parent_run is None else (
            f"{s.parent_run}" + (f" (g {s.parent_generation})" if s.parent_generation is not None else ""))
        rid = f"**{s.id}**" + (f" ({', '.join(tags)})" if tags else "")
        setup = f"{s.body} · {s.preset} · {s.variant} · {r.model} · seed {s.seed}"
        status = current_status if s.id == current and current_status else s.status
        lines.append(f"| {rid} | {setup} | {status} | {s.generations_done}/{s.generations_target} |"
                     f" {fmt(r.best)} | {parent} |")
    return "\n".join(lines)


def generation_lines(gens) -> str:
    """The opened run's last generations: best, mean and its elite (markdown)."""
    if not gens:
        return "no complete generation yet"
    shown = gens[-MAX_GENERATION_LINES:]
    head = "" if len(shown) == len(gens) else f"last {len(shown)} of {len(gens)} generations\n\n"
    lines = ["| generation | best | mean | elite |", "|---|---|---|---|"]
    lines += [f"| {g.generation} | {fmt(g.best)} | {fmt(g.mean)} | #{g.elite_index} |" for g in reversed(shown)]
    return head + "\n".join(lines)


class RunsTab:
    def __init__(self, gui, panel):
        self.gui = gui
        self.panel = panel
        self._lock = threading.RLock()
        self._rows: dict[int, tuple] = {}  # run id -> (button group, compare checkbox)
        self.heading = gui.add_markdown("following the current run")
        self.back = gui.add_button("back to the current run", icon="arrow-back-up", visible=False)
        self.back.on_click(lambda e: self.open_clicked(None))
        self.opened_folder = gui.add_folder("opened run", visible=False)
        with self.opened_folder:
            self.generations = gui.add_markdown("")
            self.elite_generation = gui.add_number("elite of generation", 0, min=0, step=1)
            self.show_elite = gui.add_button("show this elite", icon="trophy")
            self.show_elite.on_click(lambda e: panel.view.submit(panel.guard(self._show_elite)))
        self.table = gui.add_markdown("")
        self.rows_folder = gui.add_folder("open · resume · compare")
        self.follow()

    # ---- what the view calls ------------------------------------------------------------------
    def follow(self) -> None:
        """The runs changed (a new run, a generation completed, a status changed): refresh the
        table, add rows for new runs, redraw the opened run's generations."""
        lab = self.panel.lab
        rows = lab.run_rows()
        snap = lab.snapshot()
        with self._lock:
            self.table.content = run_table(rows, snap.id, self.opened, snap.status)
            ids = [r.run.id for r in rows]
            if ids != list(self._rows):
                self._rebuild(ids)
        if self.opened is not None:
            self._show_opened()

    @property
    def opened(self) -> int | None:
        """The run this viewer opened (None: it follows the current run): ``ClientView.opened``."""
        return self.panel.view.opened

    def open(self, run_id: int | None) -> None:
        """This tab for the opened run ``run_id`` (its generations, *back*, the table's mark;
        None: back to the current run), after ``ClientView.open_run`` showed its graphs."""
        self.back.visible = run_id is not None
        self.opened_folder.visible = run_id is not None
        if run_id is None:
            self.heading.content = "following the current run"
        self.follow()  # the table's marks, and the opened run's generations

    @property
    def ticked(self) -> list[int]:
        """The runs ticked for the comparison graph."""
        with self._lock:
            return sorted(rid for rid, (_, box) in self._rows.items() if box.value)

    # ---- rows ------------------------------------------------------------------------------------
    def _rebuild(self, ids: list[int]) -> None:
        """One row per run, newest first (the ticks survive)."""
        ticked = {rid for rid, (_, box) in self._rows.items() if box.value}
        for group, box in self._rows.values():
            group.remove()
            box.remove()
        self._rows = {}
        with self.rows_folder:
            for rid in ids:
                group = self.gui.add_button_group(f"run {rid}", ("open", "resume"))
                group.on_click(self._row_click(rid))
                box = self.gui.add_checkbox(f"compare run {rid}", rid in ticked)
                box.on_update(lambda e: self._compare())  # what this viewer sees
                self._rows[rid] = (group, box)

    def _row_click(self, run_id: int):
        open_it = lambda e: self.open_clicked(run_id)
        resume_it = self.panel.control(lambda e: self._resume(run_id), slow=True)

        def clicked(event):
            (open_it if event.target.value == "open" else resume_it)(event)

        return clicked

    def open_clicked(self, run_id: int | None) -> None:
        """*open* / *back to the current run*."""
        try:
            self._open_here(run_id)
            self.panel.say("" if run_id is None else f"run {run_id} opened read-only; the current run goes on")
        except NotFound as e:
            self.panel.say(f"{e}")

    def _open_here(self, run_id: int | None) -> None:
        """This viewer's ``open_run`` (it keeps the opened run and shows its graphs, which
        set the showcase's range), then this tab (:meth:`open`)."""
        self.panel.view.open_run(run_id)
        self.open(run_id)

    def _resume(self, run_id: int) -> str:
        lab = self.panel.lab
        lab.resume_run(run_id)
        if self.opened is not None:
            self._open_here(None)  # the resumed run is the current one: follow it
        done = len(lab.generations(run_id))
        return f"run {run_id} is the current run, going on from generation {done}"

    def _compare(self) -> None:
        text = self.panel.graphs.compare(self.ticked)
        self.panel.say(text + (" (the Graphs tab)" if self.ticked else ""))

    # ---- the opened run ------------------------------------------------------------------------
    def _show_opened(self) -> None:
        rid = self.opened
        lab = self.panel.lab
        try:
            rec = lab.run_summary(rid)
            gens = lab.generations(rid)
        except NotFound:
            self.heading.content = f"run {rid} is no longer in the store"
            return
        snap = lab.snapshot()
        status = snap.status if rid == snap.id else rec.status  # the current run's live status
        self.heading.content = (f"**run {rid} opened** (read-only) · {rec.body} · {rec.preset} · {rec.variant} ·"
                                f" seed {rec.seed} · {status}; the current run ({snap.id}) goes on")
        self.generations.content = generation_lines(gens)
        self.elite_generation.max = max(0, len(gens) - 1)

    def _show_elite(self) -> None:
        """The opened run's elite of the chosen generation in this viewer's showcase."""
        view, rid, g = self.panel.view, self.opened, int(self.elite_generation.value)
        if rid is None:
            return
        text = view.showcase(g, run_id=rid)
        self.panel.say(text)
