"""The Graphs tab, after the thesis: best and mean fitness with the null-AI's as a dashed
line (Fig. 14a, Fig. 25); dropped and rejected fractions (Fig. 14b); the fraction of
families that learned by mimicking (Fig. 14c); seconds per generation (Fig. 14d); several
runs' best fitness on one graph (Fig. 25); and, beyond the thesis, how long the best
individual stayed upright and how far it went (the walking measures)."""

from __future__ import annotations

import re

import numpy as np

from ...lab import NotFound
from .common import empty, series

MAX_COMPARE = 8
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")


class GraphsTab:
    def __init__(self, gui, panel):
        self.gui = gui
        self.panel = panel
        x_scale = {"x": {"time": False, "auto": True}}
        unit = {**x_scale, "y": {"auto": False, "range": (0, 1)}}
        self.fitness = gui.add_uplot(
            empty(4), ({"label": "generation"}, series("best", "#1f77b4"), series("mean", "#ff7f0e"),
                       series("null-AI", "#7f7f7f", (6, 4))),
            title="fitness (Fig. 14a)", scales=x_scale, aspect=1.6)
        self.fractions = gui.add_uplot(
            empty(3), ({"label": "generation"}, series("dropped", "#d62728"), series("rejected", "#9467bd")),
            title="dropped / rejected (Fig. 14b)", scales=unit, aspect=1.6)
        self.mimic = gui.add_uplot(
            empty(2), ({"label": "generation"}, series("learned by mimicking", "#2ca02c")),
            title="learned by mimicking (Fig. 14c)", scales=unit, aspect=1.6)
        self.seconds = gui.add_uplot(
            empty(2), ({"label": "generation"}, series("seconds", "#8c564b")),
            title="seconds per generation (Fig. 14d)", scales=x_scale, aspect=1.6)
        self.walking = gui.add_uplot(
            empty(3), ({"label": "generation"}, series("best upright (s)", "#17becf"),
                       series("best forward (m)", "#e377c2")),
            title="best upright seconds and forward metres", scales=x_scale, aspect=1.6)
        gui.add_divider()
        self.compare_runs = panel.shared(gui.add_text("compare runs", "", hint="run ids, e.g. '1, 3, 4'; empty:"
                                                                                f" the newest {MAX_COMPARE} runs"))
        self.compare = gui.add_button("compare", icon="chart-dots")
        self.compare.on_click(panel.gated(lambda e: panel.view.submit(panel.guard(self.show_comparison))))
        self.comparison = None
        self._compared: set[int] = set()
        self.comparison_folder = gui.add_folder("comparison (Fig. 25)")

    def show(self, run_id: int) -> None:
        """The run's statistics, generation by generation."""
        lab = self.panel.lab
        try:
            gens = lab.generations(run_id)
        except NotFound:  # not (or no longer) in the store
            gens = []
        self.panel.showcase.set_generations(len(gens))
        if not gens:
            for chart, n in ((self.fitness, 4), (self.fractions, 3), (self.mimic, 2), (self.seconds, 2),
                             (self.walking, 3)):
                chart.data = empty(n)
            return
        null = lab.snapshot().null_fitness
        x = np.array([g.generation for g in gens], float)
        col = lambda k: np.array([float(getattr(g, k) or 0.0) for g in gens], float)  # noqa: E731
        nulls = np.array([g.null_fitness if g.null_fitness is not None else (null or 0.0) for g in gens], float)
        self.fitness.data = (x, col("best"), col("mean"), nulls)
        self.fractions.data = (x, col("dropped"), col("rejected"))
        self.mimic.data = (x, col("learned_by_mimicking"))
        self.seconds.data = (x, col("seconds"))
        nan = lambda k: np.array([np.nan if getattr(g, k) is None else float(getattr(g, k)) for g in gens])  # noqa: E731
        self.walking.data = (x, nan("best_upright_s"), nan("best_forward_m"))

    def follow(self, run_id: int) -> None:
        """Keep the comparison current (by default: the newest runs, this one included)."""
        if self.comparison is None or run_id in self._compared or not self.compare_runs.value.strip():
            self.show_comparison(quiet=True)

    def show_comparison(self, quiet: bool = False) -> None:
        """Best fitness of several runs on one graph (Fig. 25)."""
        lab = self.panel.lab
        say = (lambda text: None) if quiet else self.panel.say
        text = self.compare_runs.value.strip()
        if text:
            try:
                ids = [int(t) for t in re.split(r"[,\s]+", text) if t][:MAX_COMPARE]
            except ValueError:
                say("⚠️ compare runs: give run ids separated by commas, e.g. '1, 3'")
                return
        else:
            ids = sorted(r.id for r in lab.runs()[:MAX_COMPARE])
        runs = []
        for rid in ids:
            try:
                runs.append((lab.run_summary(rid), [g.best for g in lab.generations(rid)]))
            except NotFound:
                say(f"⚠️ compare runs: no run {rid}")
                return
        runs = [(rec, b) for rec, b in runs if b]
        if not runs:
            say("⚠️ compare runs: none of them has a complete generation yet")
            return
        n = max(len(b) for _, b in runs)
        data = [np.arange(n, dtype=float)]
        lines = [{"label": "generation"}]
        for k, (rec, b) in enumerate(runs):
            y = np.full(n, np.nan)
            y[:len(b)] = b
            data.append(y)
            lines.append(series(f"run {rec.id} ({rec.body}, {rec.variant})", COLORS[k % len(COLORS)]))
        if self.comparison is not None and [x["label"] for x in self.comparison.series] == [
                x["label"] for x in lines]:
            self.comparison.data = tuple(data)  # same runs: new points only (keeps the user's zoom)
        else:
            if self.comparison is not None:
                self.comparison.remove()
            with self.comparison_folder:
                self.comparison = self.gui.add_uplot(
                    tuple(data), tuple(lines), title="best fitness by run (Fig. 25)",
                    scales={"x": {"time": False, "auto": True}}, aspect=1.4)
        self._compared = {rec.id for rec, _ in runs}
        if not quiet:
            self.panel.say(f"comparing runs {', '.join(str(r.id) for r, _ in runs)}")
