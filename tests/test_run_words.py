"""The Graphs and Selection tabs speak the run's model and fitness (docs/design.md §5, §6, §8):
a CMA-ES run on the walking fitness is shown with the walking fitness' name, without the
mimicking graph and without families, a family-model run on the thesis' fitness with §7.1.4,
its mimicking graph and its families; the fitness graph has the best of each generation and
the best so far (which never decreases while the generation's best may); the walking
measures are labelled in seconds and metres. Pure builders first, then in process with
:class:`support.FakeClient` (no browser)."""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from app.lab import Lab, LabOptions
from app.runs.config import RunConfig
from app.runs.records import GenerationStats, RunSummary
from app.runs.store import Store
from app.viewer.gui.graphs_tab import best_so_far, chart_titles, comparison_chart, run_charts, series_name
from app.viewer.gui.run_words import RunWords
from app.viewer.gui.selection_tab import list_heading, row_text
from app.viewer.view import LabView
from evolution.evaluation.fitness import Outcome
from sim.parser import load_body
from support import REPO, FakeClient, free_port, one_generation, wait_until

SMALL = load_body(REPO / "bodies" / "small.body")
FAMILY_WORDS = re.compile(r"famil|mimick|member", re.I)
CMAES_WALK = RunWords("cmaes", "walking")
FAMILY_THESIS = RunWords("family", "thesis")


def stats(g: int, best: float) -> GenerationStats:
    return GenerationStats(generation=g, best=best, mean=best / 2, median=best / 2, dropped=0.25, rejected=0.0,
                           learned_by_mimicking=0.0, evaluations=16, seconds=3.0, elite_index=0,
                           best_upright_s=9.5, best_forward_m=1.25)


def texts(chart) -> list[str]:
    """Every word a chart shows: its series' and axes' labels."""
    return [s["label"] for s in chart.series] + [a["label"] for a in chart.axes]


# ---- the words of a run's settings ----------------------------------------------------------------
def test_the_words_come_from_the_runs_settings():
    walk = RunConfig.from_preset(SMALL.name, SMALL.source, "walk")
    assert RunWords.from_settings(walk.settings()) == RunWords("cmaes", "walking", 1.0, 5.0)
    thesis = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", variant="sin")
    assert RunWords.from_settings(thesis.settings()) == FAMILY_THESIS
    ga = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", variant="cpg", model="ga")
    assert RunWords.from_settings(ga.settings()) == RunWords("ga", "walking")
    assert not RunWords("ga").families and not CMAES_WALK.families and FAMILY_THESIS.families
    assert CMAES_WALK.model_name == "CMA-ES" and CMAES_WALK.fitness_name == "walking fitness"
    assert "§7.1.4" in FAMILY_THESIS.fitness_axis and "§7.1.4" not in CMAES_WALK.fitness_axis
    assert "per second upright" in CMAES_WALK.fitness_rule and "docs/design.md §5" in CMAES_WALK.fitness_rule
    def summary(preset, variant):
        return RunSummary(1, "created", 0, 3, "small", variant, preset, 0, 0.0, 0.0, None, None)

    assert RunWords.guess(summary("walk", "cpg")) == CMAES_WALK
    assert RunWords.guess(summary("smoke", "sin")) == FAMILY_THESIS
    assert RunWords.guess(summary("smoke", "cpg")) == RunWords("family", "walking")


# ---- the graph builders ---------------------------------------------------------------------------
def test_a_cmaes_walk_run_has_the_walking_fitness_and_no_mimicking_graph():
    gens = [stats(0, 20.78), stats(1, 15.66), stats(2, 14.84), stats(3, 22.5)]
    charts = run_charts(gens, null_fitness=1.0, words=CMAES_WALK)
    assert set(charts) == {"fitness", "fractions", "seconds", "walking"}
    for key, c in charts.items():
        assert not any(FAMILY_WORDS.search(t) for t in texts(c)), (key, texts(c))
    fit = charts["fitness"]
    assert fit.axes[1]["label"] == "walking fitness (no unit)"
    assert [series_name(s["label"]) for s in fit.series[1:]] == ["best of the generation", "best so far", "mean",
                                                                 "null-AI"]
    best, so_far = fit.data[1], fit.data[2]
    assert list(best) == [20.78, 15.66, 14.84, 22.5]  # the generation's best falls between generations
    assert list(so_far) == [20.78, 20.78, 20.78, 22.5]  # the best so far never does
    assert np.all(np.diff(so_far) >= 0) and np.any(np.diff(best) < 0)
    assert fit.series[2]["label"] == "best so far: 22.500"
    titles = chart_titles(CMAES_WALK)
    assert titles["fitness"].startswith("walking fitness") and "§7.1.4" not in titles["fitness"]
    assert not any(FAMILY_WORDS.search(titles[k]) for k in charts)


def test_a_family_model_run_keeps_the_thesis_fitness_and_its_mimicking_graph():
    charts = run_charts([stats(0, 1.0), stats(1, 0.5)], null_fitness=0.2, words=FAMILY_THESIS)
    assert set(charts) == {"fitness", "fractions", "mimic", "seconds", "walking"}
    assert charts["fitness"].axes[1]["label"] == "thesis fitness (§7.1.4, no unit)"
    assert series_name(charts["mimic"].series[1]["label"]) == "learned by mimicking"
    assert charts["mimic"].axes[1]["label"] == "fraction of families (0-1)"
    assert chart_titles(FAMILY_THESIS)["fitness"] == "thesis fitness: best and mean (Fig. 14a)"
    assert list(charts["fitness"].data[2]) == [1.0, 1.0]


def test_the_walking_measures_and_fractions_are_in_plain_units():
    c = run_charts([stats(0, 1.0)], words=CMAES_WALK)
    walking = c["walking"]
    assert [a["label"] for a in walking.axes[1:]] == ["time upright (s)", "distance forward (m)"]
    assert [s["label"] for s in walking.series[1:]] == ["longest upright: 9.5 s", "farthest forward: 1.25 m"]
    assert "(s)" in chart_titles()["walking"] and "(m)" in chart_titles()["walking"]
    assert c["fractions"].axes[1]["label"] == "fraction of evaluations (0-1)"  # dropped and rejected: per evaluation


def test_best_so_far_skips_gaps_and_an_empty_run():
    assert np.isnan(best_so_far([np.nan, 1.0, np.nan, 0.5])[0])
    assert list(best_so_far([np.nan, 1.0, np.nan, 0.5])[1:]) == [1.0, 1.0, 1.0]
    assert best_so_far([]).size == 0
    empty = run_charts([], words=CMAES_WALK)["fitness"]
    assert len(empty.data[2]) == 1 and np.isnan(empty.data[2]).all()


def test_the_comparison_names_one_fitness_or_each_runs_own():
    runs = [(RunSummary(1, "stopped", 2, 2, "small", "sin", "smoke", 0, 0.0, 0.0, None, 0.1), [1.0, 2.0]),
            (RunSummary(2, "stopped", 1, 2, "small", "cpg", "walk", 0, 0.0, 0.0, None, 0.1), [5.0])]
    same = comparison_chart(runs, [CMAES_WALK, CMAES_WALK])
    assert same.axes[1]["label"] == "best walking fitness (no unit)"
    mixed = comparison_chart(runs, [FAMILY_THESIS, CMAES_WALK])
    assert mixed.axes[1]["label"] == "best fitness (each run's own, no unit)"
    assert [series_name(s["label"]) for s in mixed.series[1:]] == ["run 1 (small, sin, thesis fitness)",
                                                                   "run 2 (small, cpg, walking fitness)"]


# ---- the Selection tab's words (pure) -------------------------------------------------------------
def test_rows_and_heading_name_families_only_in_the_family_model():
    h = SimpleNamespace(fitness=2.5, origin="sample", evaluation=SimpleNamespace(outcome=Outcome.COMPLETED, style=None))
    assert row_text(3, h, None, True, families=False) == "#3 · 2.500 · completed · sample · elite · no mark"
    assert row_text(3, h, None, True).startswith("#3 · family 3 · 2.500")
    cma = list_heading(4, 16, CMAES_WALK)
    assert cma == "generation 4: 16 individuals (CMA-ES) · walking fitness · outcome · origin · mark"
    assert not FAMILY_WORDS.search(cma)
    assert "the head of family i is #i" in list_heading(0, 4, FAMILY_THESIS) and "thesis fitness" in list_heading(
        0, 4, FAMILY_THESIS)


# ---- in process: a CMA-ES walk run current, a family-model run beside it ---------------------------
@pytest.fixture
def two_runs(tmp_path):
    """A lab whose current run is CMA-ES on the walking fitness (small body, smoke size, cpg),
    with a family-model run on the thesis' fitness stored before it; one viewer tab."""
    store = Store(tmp_path)
    family = store.create_run(RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", variant="sin",
                                                    generations=1))
    cmaes = store.create_run(RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", variant="cpg",
                                                   model="cmaes", fitness="walking", generations=3))
    lab = Lab(store, LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="smoke", backend="serial",
                                start_paused=True))
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    hub = LabView(server, lab)
    view = hub.connect(FakeClient(server))
    try:
        yield lab, view, family, cmaes
    finally:
        lab.shutdown()
        hub.close()
        server.stop()
        store.close()


def shown_words(view) -> list[str]:
    """What the Graphs tab and the Selection list show: headings, visible graphs' titles,
    series and axes, the rows."""
    g, sel = view.gui.graphs, view.gui.selection
    out = [g.heading.content, sel.list_head.content] + [r.label for r in sel.rows]
    for h in g.charts.values():
        if h.visible:
            out += [h.title] + [s["label"] for s in h.series] + [a["label"] for a in h.axes]
    return out


def test_the_tabs_speak_the_current_and_the_opened_runs_model(two_runs):
    lab, view, family, cmaes = two_runs
    assert lab.start() == cmaes  # the newest unfinished run
    for _ in range(3):
        one_generation(lab)
    graphs, sel = view.gui.graphs, view.gui.selection
    words = shown_words(view)
    assert [w for w in words if FAMILY_WORDS.search(w)] == []
    assert not graphs.charts["mimic"].visible
    assert graphs.charts["fitness"].axes[1]["label"] == "walking fitness (no unit)"
    assert "CMA-ES" in graphs.heading.content and "walking fitness" in graphs.heading.content
    header = view.gui.status.content  # plain words: the generation's best, the do-nothing body's fitness
    assert "best of the generation" in header and "fitness of a body that does nothing" in header
    assert "null-AI" not in header
    assert len(sel.rows) == 20 and all(re.match(r"#\d+ · -?\d+\.\d{3} · ", r.label) for r in sel.rows)
    bests = [g.best for g in lab.generations(cmaes)]
    data = graphs.charts["fitness"].data
    assert list(data[1]) == pytest.approx(bests)
    assert list(data[2]) == pytest.approx(np.maximum.accumulate(bests)) and np.all(np.diff(data[2]) >= 0)

    # the family-model run made current: its words, its mimicking graph, its families
    lab.resume_run(family)  # not paused: it runs its one generation and finishes
    wait_until(lambda: lab.snapshot().id == family and lab.snapshot().status == "finished", 120,
               what="the family-model run's generation")
    lab.flush_events()
    assert graphs.charts["mimic"].visible
    assert graphs.charts["fitness"].axes[1]["label"] == "thesis fitness (§7.1.4, no unit)"
    assert "family model" in graphs.heading.content
    assert sel.rows[0].label.startswith("#0 · family 0 · ")
    assert "the head of family i is #i" in sel.list_head.content

    # the CMA-ES run opened read-only (its stored settings): no mimicking again, the family rows stay
    view.open_run(cmaes)
    assert not graphs.charts["mimic"].visible
    assert graphs.charts["fitness"].title.startswith("walking fitness")
    assert f"run {cmaes}" in graphs.heading.content and "CMA-ES" in graphs.heading.content
    assert sel.rows[0].label.startswith("#0 · family 0 · ")  # the list is the current run's
