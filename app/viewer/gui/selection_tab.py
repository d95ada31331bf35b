"""The Selection tab (docs/design.md §7, §10): the list of the current generation's
individuals with their style, marking the selected one (favour, elite, veto,
*more / less like this*, clear), the standing preferences in force, the steering weight
(fitness against the taste model), the "A or B" questions, the selection mode, breeding from
the picks, the legend and the history of every human action.

viser 1.1.1 has no table widget: the list is one button per row (its label is the row:
index, family (the family model only: docs/design.md §6), fitness, the style measure sorted
by, outcome, origin, mark), sortable by index, fitness or any style measure; a click on a
row selects that body in this tab's scene, a click on a body or on empty ground selects the
row or none. The list, the selection and
the question on screen are this tab's own; marks, standing preferences, the steering weight
and the mode are the run's, shared by every tab.
"""

from __future__ import annotations

from ...lab import MODES, InvalidRequest, LabError
from ..style import MARK_WORDS, STANDING_WORDS
from . import style_measures as sm
from .run_words import RunWords

MARK_BUTTONS = (("favour", "favour", "heart", "green"), ("make elite", "elite", "crown", "violet"),
                ("veto", "veto", "ban", "gray"), ("more like this", "more", "thumb-up", "teal"),
                ("less like this", "less", "thumb-down", "orange"), ("clear mark", "clear", "eraser", None))
SORTS = ("index", "fitness") + tuple(sm.SORT_LABELS)  # the style measures as "knee flexion (°)"
STEERING = "steering: fitness ↔ your taste"
ANSWERS = (("A is better", "A"), ("B is better", "B"), ("same", "same"))
ROW_COLOR, ROW_PLAIN = "blue", "gray"  # the selected row, the others


ORIGIN_WORDS = {"picked": "your pick", "human-elite": "copy of your elite"}  # origins a person's action made


def origin_words(origin: str, shaped: bool) -> str:
    """A head's origin in a person's words: what their action made ("your pick", "copy of
    your elite"); a CMA-ES sample of a generation bred after their actions (``shaped``) is
    "sampled after your picks" (the list's heading names them)."""
    if origin == "sample" and shaped:
        return "sampled after your picks"
    return ORIGIN_WORDS.get(origin, origin)


def row_text(i: int, head, mark: str | None, elite: bool, sort: str = "index", standing: str | None = None,
             families: bool = True, shaped: bool = False) -> str:
    """One row of the list (also the button's label, which tests click by); sorted by a style
    measure, the row shows its value after the fitness; ``standing``: "more" / "less" like it;
    ``families``: the run's model has families (#i is the head of family i), else the row
    names no family (the GA's and CMA-ES' individuals, docs/design.md §6); ``shaped``: the
    generation was bred after the person's actions (:func:`origin_words`)."""
    ev = head.evaluation
    outcome = ev.outcome.value if ev is not None else "failed"
    key = sm.SORT_LABELS.get(sort)
    shown = "" if key is None else f" · {sm.text(key, sm.as_dict(ev.style) if ev is not None else None)}"
    family = f"family {i} · " if families else ""
    return (f"#{i} · {family}{head.fitness:.3f}{shown} · {outcome} · {origin_words(head.origin, shaped)}"
            + (" · elite" if elite else "") + f" · {MARK_WORDS.get(mark, 'no mark') if mark else 'no mark'}"
            + (f" · {STANDING_WORDS[standing]} this" if standing in STANDING_WORDS else ""))


def row_order(heads, sort: str) -> list[int]:
    """Row order: by index, by fitness (best first), or by a style measure (largest first,
    not measured last); ties by index."""
    idx = list(range(len(heads)))
    if sort == "fitness":
        return sorted(idx, key=lambda i: (-heads[i].fitness, i))
    key = sm.SORT_LABELS.get(sort)
    if key is None:
        return idx

    def measure(i):
        ev = heads[i].evaluation
        v = sm.value(key, sm.as_dict(ev.style) if ev is not None else None)
        return (1, 0.0, i) if v is None else (0, -v, i)

    return sorted(idx, key=measure)


def list_heading(generation: int, n: int, words: RunWords, sort_key: str | None = None) -> str:
    """The line over the rows: what a row shows, in the run's words (its model's individuals,
    its fitness; the family model's rows are its families' heads)."""
    who = "the head of family i is #i" if words.families else words.model_name
    return (f"generation {generation}: {n} individuals ({who}) · {words.fitness_name}"
            + (f" · {sm.name(sort_key)}" if sort_key else "") + " · outcome · origin · mark")


def pressed(generation: int, actions) -> str | None:
    """The actions the breeding of ``generation`` took, named by the buttons pressed
    ("favour on 3-1 and 3-4, veto on 3-7"); None when it took none."""
    by: dict[str, list[str]] = {}
    for a in actions:
        if a.applied_generation == generation and a.action != "clear":
            by.setdefault(a.action, []).append(f"{a.generation}-{a.index}")
    if not by:
        return None
    label = {action: label for label, action, *_ in MARK_BUTTONS}
    return ", ".join(f"{label[k]} on {' and '.join(v) if len(v) < 3 else ', '.join(v[:-1]) + ' and ' + v[-1]}"
                     for k, v in by.items())


def bred_after(generation: int, actions) -> str | None:
    """What a person did that shaped ``generation`` ("generation 4 was bred after you pressed
    favour on 3-1 and 3-4, veto on 3-7"); None when its breeding took no action."""
    said = pressed(generation, actions)
    return None if said is None else f"generation {generation} was bred after you pressed {said}"


def pick_effects(actions, gens, individuals, key: str | None = None, most: int = 5) -> list[str]:
    """"Your picks" and what followed, newest first (at most ``most``): for each generation
    bred after a person's actions, what they pressed, and that generation's best and mean
    fitness against the generation they picked in (the latest, when they picked in several);
    with a style measure ``key`` (the one the list is sorted by), the picked individuals'
    mean value against that generation's upright heads, and the upright heads' mean in the
    generation bred after. ``gens``: the run's GenerationStats; ``individuals(g)``:
    generation g's IndividualViews (each read once)."""
    bred = sorted({a.applied_generation for a in actions if a.applied_generation is not None
                   and a.action != "clear" and 0 < a.applied_generation < len(gens)}, reverse=True)[:most]
    read: dict[int, dict] = {}

    def style_of(g: int, i: int):
        if g not in read:
            read[g] = {v.index: v.style for v in individuals(g)}
        return read[g].get(i)

    lines = []
    for g in bred:
        acted = [a for a in actions if a.applied_generation == g and a.action != "clear"]
        picked = [a for a in acted if a.action in ("favour", "elite", "more")]
        pg = min(max(a.generation for a in acted), g - 1)
        before = gens[pg]
        line = (f"- {pressed(g, actions)} → generation {g}: best {gens[g].best:.3f}"
                f" (generation {pg}: {before.best:.3f}), mean {gens[g].mean:.3f} (generation {pg}: {before.mean:.3f})")
        if key is not None and picked:
            vals = [sm.value(key, style_of(a.generation, a.index)) for a in picked]
            vals = [v for v in vals if v is not None]
            up = (before.upright_style or {}).get(key), (gens[g].upright_style or {}).get(key)
            if vals:
                line += (f"; {sm.name(key)}: your picks {sm.number(key, sum(vals) / len(vals))}, generation {pg}'s"
                         f" upright heads {sm.number(key, up[0])}, generation {g}'s {sm.number(key, up[1])}")
        lines.append(line)
    return lines


def standing_kinds(standing, actions) -> dict[str, str]:
    """"G-I" → "more" / "less" of the standing preferences in force (``standing``, the run
    snapshot's), each the last of those two actions stored on that individual."""
    last = {}
    for a in actions:
        if a.action in STANDING_WORDS:
            last[f"{a.generation}-{a.index}"] = a.action
    return {label: last.get(label, "more") for label in standing}


def standing_text(kinds: dict[str, str]) -> str:
    """"standing: more like 3-4 · clear it to stop" (the line under the mark buttons)."""
    if not kinds:
        return "standing: none (*more / less like this* keeps a direction in the taste model until cleared)"
    said = ", ".join(f"{STANDING_WORDS[k]} {label}" for label, k in kinds.items())
    return f"standing: {said} · clear {'it' if len(kinds) == 1 else 'them'} to stop"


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
        self.standing_folder = gui.add_folder("standing preferences")
        with self.standing_folder:
            self.standing = gui.add_markdown(standing_text({}))
        self.stops: dict[str, object] = {}  # "G-I" -> its *stop* button
        self.kinds: dict[str, str] = {}  # the standing preferences shown: "G-I" -> "more" / "less"
        snap = panel.lab.snapshot()
        self.steer = gui.add_slider(STEERING, min=0.0, max=1.0, step=0.05,
                                    initial_value=float(snap.steer_weight if snap.steer_weight is not None else 0.5),
                                    hint="0: fitness alone selects; 1: the model of your taste (favours, more / less"
                                         " like this, A-or-B answers) alone; from the next breeding on")
        self.steer.on_update(self._steer)
        with gui.add_folder("style of the selected individual"):
            self.style = gui.add_markdown("select an individual to see how it moved")
        gui.add_divider()
        self.compare = gui.add_button("compare two (A or B)", icon="arrows-left-right")
        self.compare.on_click(lambda e: panel.guard(lambda: self._note(view.compare(), self.pair_note))())
        self.answers = {}
        for label, choice in ANSWERS:
            b = gui.add_button(label, visible=False)
            b.on_click(panel.control(lambda e, c=choice: self._note(view.answer(c), self.pair_note)))
            self.answers[choice] = b
        self.pair_note = gui.add_markdown("two individuals side by side in this tab: say which moves the way you"
                                          " like (it trains the taste model)")
        gui.add_divider()
        self.mode = gui.add_dropdown("selection mode", MODES, initial_value=MODES[0],
                                     hint="aesthetic: fitness is shown but does not select; favour = pick a"
                                          " parent, then breed from the picks")
        self.mode.on_update(self._mode)
        self.breed = gui.add_button("breed from picks", icon="dna")
        self.breed.on_click(panel.control(self._breed))
        self.breed_note = gui.add_markdown("")
        self.sort = gui.add_dropdown("sort by", SORTS, initial_value=SORTS[0])
        self.sort.on_update(self._sorted)
        self.list_folder = gui.add_folder("individuals")
        with self.list_folder:
            self.list_head = gui.add_markdown("no generation complete yet")
            self.shaped: str | None = None  # what the person did that shaped the generation shown (bred_after)
        self.rows: list = []  # one button per row, bound to the individual it shows
        self.order: list[int] = []  # individual shown by each row
        self._rows_key = None  # (run, generation, order) the rows were made for
        self._retired: list = []  # the rows they replaced: hidden, removed at the next change
        self.history = gui.add_markdown("no human actions yet")

    def _note(self, text: str | None, where=None) -> None:
        if text:
            self.panel.say(text, where if where is not None else self.note, expires=where is not self.pair_note)

    def _sorted(self, event) -> None:
        self.show_list()
        self.show_history()  # "your picks" shows the measure sorted by
        key = sm.SORT_LABELS.get(self.sort.value)
        if key is not None:  # the Graphs tab's style graph follows a sort by a style measure
            self.panel.graphs.show_style(key)

    # ---- steering (docs/design.md §10) -------------------------------------------------------
    def _steer(self, event) -> None:
        """The slider: the taste model's weight against fitness (token-gated; the server's own
        updates, which follow the run, pass through)."""
        if event.client is None:
            return
        p, lab = self.panel, self.panel.lab
        if not p.view.allowed():
            p.refuse(event)
            self.follow_steering(lab.snapshot().steer_weight)
            return
        w = round(min(1.0, max(0.0, float(self.steer.value))), 2)
        try:
            lab.set_steer_weight(w)
        except LabError as e:
            p.say(f"refused: {e}")
            return
        p.say(f"steering {w:.2f}: {100 * (1 - w):.0f} % fitness, {100 * w:.0f} % your taste, from the next"
              " breeding on")

    def follow_steering(self, weight: float | None) -> None:
        """Show the run's steering weight (every tab)."""
        if weight is not None and abs(float(self.steer.value) - float(weight)) > 1e-9:
            self.steer.value = float(weight)

    def show_standing(self, standing, actions=None) -> None:
        """The standing preferences in force (the run snapshot's ``standing``; more or less
        like it from the run's ``actions``), with a *stop* button for each: it clears that
        individual's, whatever generation is shown. On status events and on marks (a *less*
        after a *more* on one individual leaves the snapshot's labels as they were)."""
        lab = self.panel.lab
        run_id = lab.current_run_id
        if standing and run_id is not None and actions is None:
            actions = lab.actions(run_id)
        kinds = standing_kinds(standing, actions) if standing and run_id is not None else {}
        self.standing.content = standing_text(kinds)
        if kinds == self.kinds:
            return
        self.kinds = kinds
        for b in self.stops.values():
            b.remove()
        self.stops = {}
        with self.standing_folder:
            for label, k in kinds.items():
                b = self.gui.add_button(f"stop {STANDING_WORDS[k]} {label}", icon="x")
                b.on_click(self.panel.control(lambda e, lb=label: self._stop(lb)))
                self.stops[label] = b
        self.show_selected()  # the rows and the panel say which are standing

    def _stop(self, label: str) -> str:
        g, i = (int(v) for v in label.split("-"))
        self.panel.lab.mark(None, g, i, "clear")
        return f"stopped the standing preference of {label} (cleared it)"

    # ---- "A or B" ------------------------------------------------------------------------------
    def show_pair(self, on: bool) -> None:
        """The answer buttons show while this tab shows a question."""
        for b in self.answers.values():
            if b.visible != on:
                b.visible = on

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
    def show_list(self) -> None:
        """The current generation's heads, one row each. A row is bound to the individual it
        shows: when the generation or the order changes, new rows replace the old ones, which
        are hidden at once and removed at the next change, so a click sent on an old row (as
        the new generation arrived) still acts on the individual that row showed."""
        live = self.panel.view.live
        heads = live.heads if live is not None else ()
        order = row_order(heads, self.sort.value)
        key = (live.run_id, live.generation, tuple(order)) if live is not None else None
        if key != self._rows_key:
            for b in self._retired:
                b.remove()
            for b in self.rows:
                b.visible = False
            self._retired, self.rows, self._rows_key = self.rows, [], key
            with self.list_folder:
                for i in order:
                    b = self.gui.add_button(f"#{i}", color=ROW_PLAIN)
                    b.on_click(lambda e, i=i, shown=live: self.panel.view.select(i, shown))
                    self.rows.append(b)
        self.order = order
        if live is None:
            self.list_head.content = "no generation complete yet"
            return
        words = self.words(live.run_id)
        self.list_head.content = (list_heading(live.generation, len(heads), words, sm.SORT_LABELS.get(self.sort.value))
                                  + (f"  \n{self.shaped}" if self.shaped else ""))
        elite = live.elite_index
        sort = self.sort.value
        for b, i in zip(self.rows, self.order):
            mark = live.marks[i] if i < len(live.marks) else None
            b.label = row_text(i, heads[i], mark, i == elite, sort, self.kinds.get(f"{live.generation}-{i}"),
                               words.families, self.shaped is not None)
        self._color_rows()

    def words(self, run_id: int) -> RunWords:
        """The model and fitness of run ``run_id`` (the Graphs tab reads and keeps them)."""
        return self.panel.graphs.words(run_id)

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
        if live is None or i is None or v.selected_generation is None:
            self.selected.content = "nothing selected: click a body in the scene or a row of the list"
            self.style.content = "select an individual to see how it moved"
            return
        earlier = v.selected_generation != live.generation  # it stays selected after its generation left the stage
        h = v.selected_head if earlier else live.heads[i]
        ev = h.evaluation if h is not None else None
        self.style.content = "\n".join(sm.panel_table(sm.as_dict(ev.style) if ev is not None else None,
                                                       sm.upright_range(sm.head_rows(live.heads)), live.generation, i))
        if earlier:
            self.selected.content = (
                f"selected: **#{i}** of generation {v.selected_generation} — an earlier generation, off the"
                f" stage; a mark given now still applies to it, at the next breeding  \n"
                + (f"fitness {h.fitness:.4f} · {ev.outcome.value if ev else '?'} · origin {origin_words(h.origin, False)}"
                   if h is not None else ""))
            return
        mark = live.marks[i] if i < len(live.marks) else None
        elite = live.elite_index == i
        standing = self.kinds.get(f"{live.generation}-{i}")
        self.selected.content = (
            f"selected: **#{i}** of generation {live.generation}" + (" (elite)" if elite else "") + "  \n"
            f"fitness {h.fitness:.4f} · {ev.outcome.value if ev else '?'} · {ev.steps if ev else '?'} steps ·"
            f" origin {origin_words(h.origin, self.shaped is not None)} · mark: {MARK_WORDS.get(mark, 'none') if mark else 'none'}"
            + (f" · {STANDING_WORDS[standing]} this" if standing else ""))

    def show_history(self) -> None:
        lab = self.panel.lab
        run_id = lab.current_run_id
        if run_id is None:
            return
        acts = lab.actions(run_id)
        live = self.panel.view.live
        self.shaped = bred_after(live.generation, acts) if live is not None and live.run_id == run_id else None
        self.show_standing(lab.snapshot().standing, acts)
        if not acts:
            self.history.content = "no human actions yet"
            return
        lines = []
        effects = pick_effects(acts, lab.generations(run_id), lambda g: lab.individuals(run_id, g),
                               sm.SORT_LABELS.get(self.sort.value))
        if effects:
            lines += ["**your picks** and the generation bred after them (sort by a style measure to see it here)",
                      *effects, ""]
        lines.append("**history** (generation, individual, action, applied at)")
        for a in acts[-30:]:
            applied = (f"applied when generation {a.applied_generation} was bred" if a.applied_generation is not None
                       else "pending")
            lines.append(f"- generation {a.generation}, #{a.index}: {a.action} — {applied}")
        self.history.content = "\n".join(lines)
