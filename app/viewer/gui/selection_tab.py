"""The Selection tab (SPEC §7): mark the selected individual, the selection mode, the legend
and the history of every human action."""

from __future__ import annotations

from ...lab import MODES
from ..style import LEGEND, MARK_WORDS

MARK_BUTTONS = (("favour", "favour", "heart", "green"), ("make elite", "elite", "crown", "violet"),
                ("veto", "veto", "ban", "gray"), ("clear mark", "clear", "eraser", None))


class SelectionTab:
    def __init__(self, gui, panel):
        self.panel = panel
        view = panel.view
        self.selected = gui.add_markdown("nothing selected: click a body in the scene")
        self.buttons = {}
        for label, action, icon, color in MARK_BUTTONS:
            b = gui.add_button(label, icon=icon, color=color)
            b.on_click(panel.control(lambda e, a=action: view.mark_selected(a)))
            self.buttons[action] = b
        gui.add_divider()
        self.mode = gui.add_dropdown("selection mode", MODES, initial_value=MODES[0],
                                     hint="aesthetic: fitness is shown but does not select; favour = pick a"
                                          " parent, then breed from the picks")
        self.mode.on_update(self._mode)
        self.breed = gui.add_button("breed from picks", icon="dna")
        self.breed.on_click(panel.control(
            lambda e: (panel.lab.step(), "breeding the next generation from the picks")[1]))
        gui.add_markdown(LEGEND)
        self.history = gui.add_markdown("no human actions yet")

    def _mode(self, event) -> None:
        if event.client is None:  # set by the server itself
            return
        p, lab = self.panel, self.panel.lab
        if not p.view.allowed(event.client_id):
            p.refuse(event)
            self.mode.value = lab.snapshot().mode
            return
        try:
            lab.set_mode(self.mode.value)
            p.say("aesthetic selection: favour = pick a parent; then *breed from picks*"
                  if self.mode.value == "aesthetic" else "fitness selection (human marks still apply)")
        except Exception as e:
            p.say(f"⚠️ {e}")

    def show_mode(self, mode: str) -> None:
        if self.mode.value != mode:
            self.mode.value = mode

    def show_selected(self) -> None:
        v = self.panel.view
        live, i = v.live, v.selected
        if live is None or i is None or v.selected_generation != live.generation:
            self.selected.content = "nothing selected: click a body in the scene"
            return
        h = live.heads[i]
        ev = h.evaluation
        mark = live.marks[i] if i < len(live.marks) else None
        elite = live.elite_index == i
        self.selected.content = (
            f"selected: **#{i}** of generation {live.generation}" + (" ★ elite" if elite else "") + "  \n"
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
            applied = (f"applied at generation {a.applied_generation}" if a.applied_generation is not None
                       else "pending")
            lines.append(f"- generation {a.generation}, #{a.index}: {a.action} — {applied}")
        self.history.content = "\n".join(lines)
