"""The Graphs tab, after the thesis: the best of each generation, the best so far (its
running maximum) and the mean fitness with the null-AI's as a dashed line (Fig. 14a,
Fig. 25); dropped and rejected fractions (Fig. 14b); the fraction of families that learned
by mimicking (Fig. 14c, the family model only: docs/design.md §6); seconds per generation
(Fig. 14d); several runs' best fitness on one graph (Fig. 25, the runs ticked in the Runs
tab); and, beyond the thesis, the longest time upright and the farthest distance forward in
each generation (the walking measures) and how the elite moved: one style measure (README
*Style*, docs/design.md §10) per generation, the elite's value and the range over the heads
that stayed upright. The fitness is named as the run's settings name it (§7.1.4 or the
walking fitness, docs/design.md §5), and so is the model (:mod:`.run_words`).

Readable by construction: generation ticks are whole numbers (uPlot's
``incrs``), every axis has a title with its unit and room for its values (``size``), the
legend shows each series' latest value in its label (uPlot's live legend shows "--"
until the pointer is over the plot, so it is off), and the ranges are set from the data,
a single generation included. The builders below are pure functions of the stored
statistics (tested without a browser); :class:`GraphsTab` only hands their output to
viser. Any graph opens large in viser's own modal (the icon at its top right on hover).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...lab import STYLE_KEYS, NotFound
from . import style_measures as sm
from .common import series
from .run_words import RunWords

MAX_COMPARE = 8
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")
GENERATION_INCRS = (1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 2500, 5000, 10000)
"""Tick steps on a generation axis: whole numbers only (uPlot picks the smallest that
leaves ``space`` pixels between ticks)."""
PADDING = (14, 18, 0, 4)  # top, right, bottom, left in CSS px: the last tick's value is not cut off
LEGEND = {"show": True, "live": False}
ASPECT = 1.35
FRACTION = (0.0, 1.0)


# ---- pure builders (no viser) ----------------------------------------------------------------
def generation_range(xs) -> tuple[float, float]:
    """The x range of generations ``xs``: first to last; one generation sits in the middle of
    a unit-wide range (so its only tick is its own whole number), none gives (0, 1)."""
    xs = np.asarray(xs, float)
    if xs.size == 0:
        return 0.0, 1.0
    lo, hi = float(xs.min()), float(xs.max())
    return (lo - 0.5, hi + 0.5) if hi <= lo else (lo, hi)


def value_range(*columns, floor: float | None = None, ceil: float | None = None) -> tuple[float, float]:
    """A y range holding every finite value of ``columns`` with 8 % margin; a single value
    (or equal values) gets a margin of 10 % of its size (at least 0.05); no finite value
    gives (0, 1). ``floor``/``ceil`` clamp it (a fraction stays within 0 … 1)."""
    vals = np.concatenate([np.asarray(c, float).ravel() for c in columns]) if columns else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        lo, hi = 0.0, 1.0
    else:
        lo, hi = float(vals.min()), float(vals.max())
        pad = 0.08 * (hi - lo) if hi > lo else max(0.1 * abs(hi), 0.05)
        lo, hi = lo - pad, hi + pad
    if floor is not None:
        lo = max(lo, floor)
    if ceil is not None:
        hi = min(hi, ceil)
    return lo, hi


def last_value(values) -> float | None:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v[-1]) if v.size else None


def legend_label(name: str, values, digits: int = 3, unit: str = "") -> str:
    """``name: VALUE`` with the series' latest finite value (``name: –`` before there is one).
    The name comes first and never contains ': ', so tests and tools can split it off."""
    v = last_value(values)
    return f"{name}: –" if v is None else f"{name}: {v:.{digits}f}{unit}"


def series_name(label: str) -> str:
    """The series' name in a :func:`legend_label`."""
    return label.split(": ", 1)[0]


def generation_axis() -> dict:
    return {"label": "generation", "incrs": GENERATION_INCRS, "space": 40, "size": 34, "labelSize": 18}


def value_axis(label: str, side: int = 3, scale: str = "y", size: int = 58) -> dict:
    return {"label": label, "scale": scale, "side": side, "size": size, "labelSize": 18,
            **({"grid": {"show": False}} if side == 1 else {})}


@dataclass(frozen=True)
class Chart:
    """What one uPlot shows: its data columns (x first), series, scales and axes."""

    data: tuple
    series: tuple
    scales: dict
    axes: tuple


def _col(gens, key: str) -> np.ndarray:
    return np.array([np.nan if getattr(g, key) is None else float(getattr(g, key)) for g in gens], float)


def _x_scale(x) -> dict:
    return {"time": False, "auto": False, "range": generation_range(x)}


def best_so_far(best) -> np.ndarray:
    """The running maximum of the generation bests (gaps skipped; NaN before the first):
    it never decreases, while the best of a generation may (CMA-ES samples afresh)."""
    return np.fmax.accumulate(np.asarray(best, float)) if len(best) else np.zeros(0)


def run_charts(gens, null_fitness: float | None = None, words: RunWords = RunWords()) -> dict[str, Chart]:
    """The graphs of one run from its generation statistics (oldest first): ``fitness``,
    ``fractions``, ``mimic`` (only if the run's model has families), ``seconds``,
    ``walking``; ``words`` are the run's model and fitness. A generation without its own
    null-AI fitness uses the run's (``null_fitness``); a walking measure not recorded is a gap."""
    if gens:
        x = np.array([g.generation for g in gens], float)
        col = lambda key: _col(gens, key)  # noqa: E731
    else:  # viser's uPlot never recovers its x-scale from empty columns: one gap at 0
        x = np.zeros(1)
        col = lambda key: np.full(1, np.nan)  # noqa: E731
    best, mean, nulls = col("best"), col("mean"), col("null_fitness")
    so_far = best_so_far(best)
    if gens and null_fitness is not None:
        nulls = np.where(np.isnan(nulls), float(null_fitness), nulls)
    xs = _x_scale(x if gens else ())
    dropped, rejected, mimic = col("dropped"), col("rejected"), col("learned_by_mimicking")
    seconds, upright, forward = col("seconds"), col("best_upright_s"), col("best_forward_m")
    gen = {"label": "generation"}
    charts = {
        "fitness": Chart(
            (x, best, so_far, mean, nulls),
            (gen, series(legend_label("best of the generation", best), "#1f77b4", width=1.5),
             series(legend_label("best so far", so_far), "#08306b", width=2.5),
             series(legend_label("mean", mean), "#ff7f0e"), series(legend_label("null-AI", nulls), "#7f7f7f", (6, 4))),
            {"x": xs, "y": {"auto": False, "range": value_range(best, mean, nulls)}},
            (generation_axis(), value_axis(words.fitness_axis))),
        "fractions": Chart(  # of every evaluation of the generation (members and rounds included)
            (x, dropped, rejected),
            (gen, series(legend_label("dropped", dropped, 2), "#d62728"),
             series(legend_label("rejected", rejected, 2), "#9467bd")),
            {"x": xs, "y": {"auto": False, "range": FRACTION}},
            (generation_axis(), value_axis("fraction of evaluations (0-1)"))),
    }
    if words.families:
        charts["mimic"] = Chart(
            (x, mimic),
            (gen, series(legend_label("learned by mimicking", mimic, 2), "#2ca02c")),
            {"x": xs, "y": {"auto": False, "range": FRACTION}},
            (generation_axis(), value_axis("fraction of families (0-1)")))
    return charts | {
        "seconds": Chart(
            (x, seconds),
            (gen, series(legend_label("seconds", seconds, 1, " s"), "#8c564b")),
            {"x": xs, "y": {"auto": False, "range": value_range(seconds, floor=0.0)}},
            (generation_axis(), value_axis("wall time per generation (s)"))),
        "walking": Chart(
            (x, upright, forward),
            (gen, series(legend_label("longest upright", upright, 1, " s"), "#17becf"),
             {**series(legend_label("farthest forward", forward, 2, " m"), "#e377c2"), "scale": "m"}),
            {"x": xs, "y": {"auto": False, "range": value_range(upright, floor=0.0)},
             "m": {"auto": False, "range": value_range(forward)}},
            (generation_axis(), value_axis("time upright (s)"),
             value_axis("distance forward (m)", side=1, scale="m", size=50))),
    }


def chart_titles(words: RunWords = RunWords()) -> dict[str, str]:
    """The title of each graph of :func:`run_charts` for a run with ``words``."""
    return {"fitness": f"{words.fitness_name}: best and mean"
                       + (" (Fig. 14a)" if words.fitness == "thesis" else " (as Fig. 14a)"),
            "fractions": "dropped / rejected (Fig. 14b)", "mimic": "learned by mimicking (Fig. 14c)",
            "seconds": "seconds per generation (Fig. 14d)",
            "walking": "walking measures: longest time upright (s), farthest forward (m)"}


@dataclass(frozen=True)
class StyleSpan:
    """One generation's style as the style graph draws it: the elite's measures and, per key,
    the (min, max) over the heads that stayed upright (None: none has it)."""

    generation: int
    elite: dict | None
    ranges: dict


def style_span(generation: int, individuals) -> StyleSpan:
    """A :class:`StyleSpan` from a generation's :class:`app.lab.IndividualView` list."""
    elite = next((v.style for v in individuals if v.elite), None)
    return StyleSpan(generation, elite, sm.upright_range((v.style, v.outcome) for v in individuals))


def style_chart(key: str, spans) -> Chart:
    """Style measure ``key`` by generation: the elite's value and the min and max over the
    upright heads as dashed lines (``spans``: StyleSpans, oldest first); a generation without
    it is a gap. (No uPlot band between min and max: across a gap it fills a false wedge.)"""
    if spans:
        x = np.array([s.generation for s in spans], float)
        elite = np.array([np.nan if (v := sm.value(key, s.elite)) is None else v for s in spans], float)
        rng = [s.ranges.get(key) for s in spans]
        lo = np.array([np.nan if r is None else r[0] for r in rng], float)
        hi = np.array([np.nan if r is None else r[1] for r in rng], float)
    else:
        x, elite, lo, hi = np.zeros(1), np.full(1, np.nan), np.full(1, np.nan), np.full(1, np.nan)
    _, unit, digits = sm.WORDS[key]
    return Chart(
        (x, elite, lo, hi),
        ({"label": "generation"}, series(legend_label("elite", elite, digits, unit), "#1f77b4"),
         series(legend_label("upright min", lo, digits, unit), "#7f7f7f", (4, 3), 1.5),
         series(legend_label("upright max", hi, digits, unit), "#7f7f7f", (4, 3), 1.5)),
        {"x": _x_scale(x if spans else ()), "y": {"auto": False, "range": value_range(elite, lo, hi)}},
        (generation_axis(), value_axis(f"{sm.name(key)} ({sm.unit(key)})")))


def comparison_chart(runs, words=None) -> Chart:
    """Best fitness by generation of several runs on one graph (Fig. 25): ``runs`` is a list
    of (RunSummary, [best of generation 0, 1, …]), ``words`` their RunWords (None: not
    known); shorter runs end in a gap. One fitness names the axis; runs on different
    fitnesses say theirs in the legend."""
    n = max((len(b) for _, b in runs), default=0)
    x = np.arange(max(n, 1), dtype=float)
    kinds = {w.fitness for w in words} if words else set()
    mixed = len(kinds) > 1
    data, lines, ys = [x], [{"label": "generation"}], []
    for k, (rec, bests) in enumerate(runs):
        y = np.full(len(x), np.nan)
        y[:len(bests)] = bests
        ys.append(y)
        data.append(y)
        said = f"{rec.body}, {rec.variant}" + (f", {words[k].fitness_name}" if mixed else "")
        lines.append(series(legend_label(f"run {rec.id} ({said})", y), COLORS[k % len(COLORS)]))
    axis = (f"best {words[0].fitness_axis}" if len(kinds) == 1 else
            "best fitness (each run's own, no unit)" if mixed else "best fitness (no unit)")
    return Chart(tuple(data), tuple(lines),
                 {"x": _x_scale(x if n else ()), "y": {"auto": False, "range": value_range(*ys)}},
                 (generation_axis(), value_axis(axis)))


def _update(handle, chart: Chart) -> None:
    """Give a uPlot handle ``chart``'s options and data; an option is sent only if it changed
    (viser sends every dict it is given, and the page rebuilds the chart for each)."""
    for name in ("scales", "axes", "series"):
        value = getattr(chart, name)
        if getattr(handle, name) != value:
            setattr(handle, name, value)
    handle.data = chart.data


# ---- the tab ----------------------------------------------------------------------------------
class GraphsTab:
    """``show(run_id)``: one run's graphs (the current run, unless this viewer opened
    another); ``compare(run_ids)``: the comparison graph (the Runs tab's ticks)."""

    def __init__(self, gui, panel):
        self.gui = gui
        self.panel = panel
        self.shown: int | None = None  # the run whose graphs are on screen
        self.heading = gui.add_markdown("no run yet")
        self.hint = gui.add_markdown("To see a graph large, point at it and click the icon at its top right.")
        self._words: dict[int, RunWords] = {}  # run -> its model and fitness (read once)
        empty = run_charts([])
        self.charts = {}
        for key, title in chart_titles().items():
            c = empty[key]
            self.charts[key] = gui.add_uplot(c.data, c.series, title=title, scales=c.scales, axes=c.axes,
                                             legend=LEGEND, padding=PADDING, aspect=ASPECT)
        self.style_key = STYLE_KEYS[0]
        self.style_measure = gui.add_dropdown("style measure", tuple(sm.SORT_LABELS),
                                              initial_value=sm.sort_label(self.style_key),
                                              hint="the style graph's measure (follows the Selection tab's sort by"
                                                   " a style measure)")
        self.style_measure.on_update(lambda e: self._style_chosen())
        c = style_chart(self.style_key, [])
        self.style_chart = gui.add_uplot(c.data, c.series, title="style: the elite and the upright heads' range",
                                         scales=c.scales, axes=c.axes, legend=LEGEND,
                                         padding=PADDING, aspect=ASPECT)
        self._spans: dict[int, dict[int, StyleSpan]] = {}  # run -> generation -> its style (read once)
        gui.add_divider()
        self.comparison_info = gui.add_markdown("comparison (Fig. 25): tick runs in the Runs tab")
        self.comparison_folder = gui.add_folder("comparison (Fig. 25)")
        self.comparison = None
        self.compared: tuple[int, ...] = ()

    def show(self, run_id: int | None) -> None:
        """The graphs of ``run_id`` (the current run on the lab's events, or the run this
        viewer opened: ``ClientView.opened``, which stays on screen until it is closed; a
        stored run's graphs are drawn once, they do not change)."""
        opened = self.panel.view.opened
        target = opened if opened is not None else run_id
        if target is None or (target == self.shown and target != self.panel.lab.current_run_id):
            return
        self._draw(target)

    def _draw(self, run_id: int) -> None:
        lab = self.panel.lab
        try:
            gens = lab.generations(run_id)
            rec = lab.run_summary(run_id)
        except NotFound:  # not (or no longer) in the store
            gens, rec = [], None
        self.shown = run_id
        self.panel.showcase.set_generations(len(gens))
        null = rec.null_fitness if rec is not None else None
        words = self.words(run_id)
        charts = run_charts(gens, null, words)
        titles = chart_titles(words)
        for key, handle in self.charts.items():
            shown = key in charts
            if handle.visible != shown:  # no mimicking without families (docs/design.md §6)
                handle.visible = shown
            if shown:
                if handle.title != titles[key]:
                    handle.title = titles[key]
                _update(handle, charts[key])
        self._draw_style(run_id, len(gens))
        which = "current run" if run_id == lab.current_run_id else "opened read-only; the current run goes on"
        self.heading.content = (f"**run {run_id}** ({which}) · {len(gens)} complete generation"
                                f"{'' if len(gens) == 1 else 's'}" + (f" · {rec.body} · {rec.variant}" if rec else "")
                                + f" · {words.model_name}  \n{words.fitness_rule}")

    def words(self, run_id: int) -> RunWords:
        """The model and fitness of ``run_id`` from its settings: the current run's snapshot,
        else the stored run's configuration (read once: a run's settings do not change); a
        stored run without a generation yet: its preset's choice."""
        if run_id in self._words:
            return self._words[run_id]
        lab = self.panel.lab
        snap = lab.snapshot()
        if snap.id == run_id and snap.settings:
            words = RunWords.from_settings(snap.settings)
        else:
            try:
                words = RunWords.from_settings(lab.export(run_id, 0).config.settings())
            except NotFound:
                try:
                    return RunWords.guess(lab.run_summary(run_id))
                except NotFound:
                    return RunWords()
        self._words[run_id] = words
        return words

    # ---- the style graph ----------------------------------------------------------------------
    def spans(self, run_id: int, n: int) -> list[StyleSpan]:
        """The style of generations 0 … n−1 of ``run_id``: each read from the lab once
        (:meth:`app.lab.Lab.individuals`), then kept for this tab."""
        cache = self._spans.setdefault(run_id, {})
        for g in range(n):
            if g not in cache:
                try:
                    cache[g] = style_span(g, self.panel.lab.individuals(run_id, g))
                except NotFound:
                    break
        return [cache[g] for g in range(n) if g in cache]

    def _draw_style(self, run_id: int, n: int) -> None:
        _update(self.style_chart, style_chart(self.style_key, self.spans(run_id, n)))

    def _style_chosen(self) -> None:
        key = sm.SORT_LABELS.get(self.style_measure.value)
        if key is None or key == self.style_key:
            return
        self.style_key = key
        if self.shown is not None:
            self._draw_style(self.shown, len(self._spans.get(self.shown, {})))

    def show_style(self, key: str) -> None:
        """Draw style measure ``key`` (the Selection tab's sort by it)."""
        self.style_measure.value = sm.sort_label(key)  # its update draws it

    def follow(self, run_id: int) -> None:
        """A generation of ``run_id`` completed: redraw the comparison if it holds that run."""
        if run_id in self.compared:
            self.compare(list(self.compared))

    def compare(self, run_ids) -> str:
        """Best fitness of ``run_ids`` (at most :data:`MAX_COMPARE`, unknown ones left out) on
        the comparison graph; none: the graph goes away. Returns what it shows."""
        lab = self.panel.lab
        runs, words = [], []
        for rid in list(dict.fromkeys(int(r) for r in run_ids))[:MAX_COMPARE]:
            try:
                runs.append((lab.run_summary(rid), [g.best for g in lab.generations(rid)]))
            except NotFound:
                continue
            words.append(self.words(rid))
        self.compared = tuple(rec.id for rec, _ in runs)
        if not runs:
            if self.comparison is not None:
                self.comparison.remove()
                self.comparison = None
            self.comparison_info.content = "comparison (Fig. 25): tick runs in the Runs tab"
            return "no run ticked for the comparison"
        c = comparison_chart(runs, words)
        if self.comparison is not None and len(self.comparison.series) == len(c.series):
            _update(self.comparison, c)
        else:  # a new number of series: a new chart (viser sends data and series separately)
            if self.comparison is not None:
                self.comparison.remove()
            with self.comparison_folder:
                self.comparison = self.gui.add_uplot(c.data, c.series, title="best fitness by run (Fig. 25)",
                                                     scales=c.scales, axes=c.axes, legend=LEGEND, padding=PADDING,
                                                     aspect=ASPECT)
        text = f"comparing runs {', '.join(str(r) for r in self.compared)}"
        self.comparison_info.content = f"comparison (Fig. 25): {text.removeprefix('comparing ')}"
        return text
