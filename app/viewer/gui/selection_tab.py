"""The Selection tab (SPEC §7): the list of the current generation's individuals (issue 11
item 2), marking the selected one, the selection mode, breeding from the picks, the legend
and the history of every human action.

viser 1.1.1 has no table widget: the list is one button per row (its label is the row:
index, family, fitness, outcome, origin, mark), sortable by index or fitness; a click on a
row selects that body in this tab's scene, a click on a body or on empty ground selects the
row or none. The list and the selection are this tab's own; marks and the mode are the
run's, shared by every tab.
"""

from __future__ import annotations

from ...lab import MODES, InvalidRequest
from ..style import LEGEND, MARK_WORDS

MARK_BUTTONS = (("favour", "favour", "heart", "green"), ("make elite", "elite", "crown", "violet"),
                ("veto", "veto", "ban", "gray"), ("clear mark", "clear", "eraser", None))
SORTS = ("index", "fitness")
ROW_COLOR, ROW_PLAIN = "blue", "gray"  # the selected row, the others


def row_text(i: int, head, mark: str | None, elite: bool) -> str:
    """One row of the list (also the button's label, which tests click by)."""
    ev = head.evaluation
    outcome = ev.outcome.value if ev is not None else "failed"
    return (f"#{i} · family {i} · {head.fitness:.3f} · {outcome} · {head.origin}"
            + (" · elite" if elite else "") + f" · {MARK_WORDS.get(mark, 'no mark') if mark else 'no mark'}")


def row_order(heads, sort: str) -> list[int]:
    """Row order: by index, or by fitness (best first, ties by index)."""
    idx = list(range(len(heads)))
    return sorted(idx, key=lambda i: (-heads[i].fitness, i)) if sort == "fitness" else idx


class SelectionTab:
    def __init__(self, gui, panel):
        self.gui = gui
        self.panel = panel
        view = panel.view
        self.selected = gui.add_markdown("nothing selected: click a body in the scene or a row of the list")
        self.buttons = {}
        for label, action, icon, color in MARK_BUTTONS:
            b = gui.add_button(label, icon=icon, color=color)
            b.on_click(panel.control(lambda e, a=action: self._note(view.mark_selected(a))))
            self.buttons[action] = b
        self.note = gui.add_markdown("")
        gui.add_divider()
        self.mode = gui.add_dropdown("selection mode", MODES, initial_value=MODES[0],
                                     hint="aesthetic: fitness is shown but does not select; favour = pick a"
                                          " parent, then breed from the picks")
        self.mode.on_update(self._mode)
        self.breed = gui.add_button("breed from picks", icon="dna")
        self.breed.on_click(panel.control(self._breed))
        self.breed_note = gui.add_markdown("")
        gui.add_markdown(LEGEND)
        self.sort = gui.add_dropdown("sort by", SORTS, initial_value=SORTS[0])
        self.sort.on_update(lambda e: self.show_list())
        self.list_folder = gui.add_folder("individuals")
        with self.list_folder:
            self.list_head = gui.add_markdown("no generation complete yet")
        self.rows: list = []  # one button per row
        self.order: list[int] = []  # individual shown by each row
        self.history = gui.add_markdown("no human actions yet")

    def _note(self, text: str | None, where=None) -> None:
        if text:
            self.panel.say(text, where if where is not None else self.note, expires=True)

    def _breed(self, event) -> None:
        """Breed the next generation from the picks (in fitness mode: one generation);
        without a pick in aesthetic mode: the error here, and nothing changes."""
        lab = self.panel.lab
        before = lab.snapshot()
        try:
            lab.step()
        except InvalidRequest as e:
            self._note(str(e), self.breed_note)
            return None
        n = before.in_flight + 1 if before.in_flight is not None else before.generation
        self._note(f"breeding generation {n} from the picks" if before.mode == "aesthetic"
                   else f"running one generation: generation {n}", self.breed_note)
        return None

    def _mode(self, event) -> None:
        if event.client is None:  # set by the server itself
            return
        p, lab = self.panel, self.panel.lab
        if not p.view.allowed():
            p.refuse(event)
            self.mode.value = lab.snapshot().mode
            return
        try:
            lab.set_mode(self.mode.value)
            p.say("aesthetic selection: favour = pick a parent; then *breed from picks*"
                  if self.mode.value == "aesthetic" else "fitness selection (human marks still apply)")
        except Exception as e:
            p.say(f"error: {e}")

    def show_mode(self, mode: str) -> None:
        if self.mode.value != mode:
            self.mode.value = mode

    # ---- the list ---------------------------------------------------------------------------
    def _row_clicked(self, k: int) -> None:
        if k < len(self.order):
            self.panel.view.select(self.order[k])

    def show_list(self) -> None:
        """The current generation's heads, one row each (rebuilt only when their number changes)."""
        live = self.panel.view.live
        heads = live.heads if live is not None else ()
        self.order = row_order(heads, self.sort.value)
        while len(self.rows) > len(heads):
            self.rows.pop().remove()
        with self.list_folder:
            while len(self.rows) < len(heads):
                b = self.gui.add_button(f"row {len(self.rows)}", color=ROW_PLAIN)
                b.on_click(lambda e, k=len(self.rows): self._row_clicked(k))
                self.rows.append(b)
        if live is None:
            self.list_head.content = "no generation complete yet"
            return
        self.list_head.content = (f"generation {live.generation}: {len(heads)} individuals (the head of family i"
                                  " is #i) · fitness · outcome · origin · mark")
        elite = live.elite_index
        for b, i in zip(self.rows, self.order):
            mark = live.marks[i] if i < len(live.marks) else None
            b.label = row_text(i, heads[i], mark, i == elite)
        self._color_rows()

    def _color_rows(self) -> None:
        v = self.panel.view
        live = v.live
        sel = v.selected if live is not None and v.selected_generation == live.generation else None
        for b, i in zip(self.rows, self.order):
            want = ROW_COLOR if i == sel else ROW_PLAIN
            if b.color != want:
                b.color = want

    def show_selected(self) -> None:
        v = self.panel.view
        live, i = v.live, v.selected
        self.show_list()
        if live is None or i is None or v.selected_generation != live.generation:
            self.selected.content = "nothing selected: click a body in the scene or a row of the list"
            return
        h = live.heads[i]
        ev = h.evaluation
        mark = live.marks[i] if i < len(live.marks) else None
        elite = live.elite_index == i
        self.selected.content = (
            f"selected: **#{i}** of generation {live.generation}" + (" (elite)" if elite else "") + "  \n"
            f"fitness {h.fitness:.4f} · {ev.outcome.value if ev else '?'} · {ev.steps if ev else '?'} steps ·"
            f" origin {h.origin} · mark: {MARK_WORDS.get(mark, 'none') if mark else 'none'}")

    def show_history(self) -> None:
        lab = self.panel.lab
        run_id = lab.current_run_id
        if run_id is None:
            return
        acts = lab.actions(run_id)
        if not acts:
            self.history.content = "no human actions yet"
            return
        lines = ["**history** (generation, individual, action, applied at)"]
        for a in acts[-30:]:
            applied = (f"applied when generation {a.applied_generation} was bred" if a.applied_generation is not None
                       else "pending")
            lines.append(f"- generation {a.generation}, #{a.index}: {a.action} — {applied}")
        self.history.content = "\n".join(lines)
