"""The run browser and the graphs in process (no browser): the Runs tab lists the store's
runs newest first with every column, opening a run shows its graphs and generations while
the current run goes on (and back returns), ticks feed the comparison graph, resume makes
a stored run current; the graph builders give whole-number generation ticks, axis titles,
legends with values and sensible ranges with one point."""

from __future__ import annotations


import numpy as np
import pytest
import viser

from app.lab import Lab, LabOptions
from app.runs.records import GenerationStats, RunSummary
from app.runs.store import Store
from app.viewer.gui.graphs_tab import (GENERATION_INCRS, comparison_chart, generation_range, legend_label, run_charts,
                                       series_name, value_range)
from app.viewer.view import LabView
from support import REPO, FakeClient, free_port, wait_until



def stats(g: int, best: float, **kw) -> GenerationStats:
    return GenerationStats(generation=g, best=best, mean=best / 2, median=best / 2, dropped=0.25, rejected=0.5,
                           learned_by_mimicking=0.1, evaluations=10, seconds=1.5, elite_index=g % 3, **kw)


# ---- the graph builders ---------------------------------------------------------------------------
def test_generation_ticks_are_whole_numbers_and_axes_have_titles():
    charts = run_charts([stats(0, 1.0), stats(1, 2.0), stats(2, 2.5)], null_fitness=0.5)
    assert set(charts) == {"fitness", "fractions", "mimic", "seconds", "walking"}
    for key, c in charts.items():
        x_axis, *y_axes = c.axes
        assert x_axis["label"] == "generation" and all(float(i).is_integer() for i in x_axis["incrs"]), key
        assert x_axis["incrs"] == GENERATION_INCRS
        assert all(a["label"] and a["size"] >= 50 for a in y_axes), key  # titled, room for the values
        assert len(c.data) == len(c.series) and all(len(col) == 3 for col in c.data), key
    assert "(s)" in charts["seconds"].axes[1]["label"]
    assert [a["label"] for a in charts["walking"].axes[1:]] == ["time upright (s)", "distance forward (m)"]
    assert charts["walking"].series[2]["scale"] == "m" == charts["walking"].axes[2]["scale"]


def test_legends_show_the_latest_values():
    c = run_charts([stats(0, 1.0), stats(1, 2.25)], null_fitness=0.5)["fitness"]
    assert [s["label"] for s in c.series[1:]] == ["best of the generation: 2.250", "best so far: 2.250",
                                                  "mean: 1.125", "null-AI: 0.500"]
    assert series_name("best so far: 2.250") == "best so far"
    assert legend_label("best upright", [np.nan, np.nan], 1, " s") == "best upright: –"
    assert legend_label("seconds", [1.0, 2.04, np.nan], 1, " s") == "seconds: 2.0 s"  # the last finite one


def test_ranges_with_one_generation_and_with_none():
    assert generation_range([0]) == (-0.5, 0.5)  # its only whole-number tick is 0, in the middle
    assert generation_range([4]) == (3.5, 4.5)
    assert generation_range([0, 1, 2]) == (0.0, 2.0)
    assert generation_range([]) == (0.0, 1.0)
    lo, hi = value_range([0.8])
    assert lo < 0.8 < hi and hi - lo == pytest.approx(0.16)
    assert value_range([0.0]) == pytest.approx((-0.05, 0.05))
    assert value_range([np.nan]) == (0.0, 1.0)
    lo, hi = value_range([1.0, 3.0], [np.nan, 2.0])
    assert lo < 1.0 and hi > 3.0
    assert value_range([0.0, 0.5], floor=0.0)[0] == 0.0
    one = run_charts([stats(0, 0.8)], null_fitness=0.3)["fitness"]
    assert one.scales["x"]["range"] == (-0.5, 0.5)
    ylo, yhi = one.scales["y"]["range"]
    assert ylo < 0.3 and yhi > 0.8
    empty = run_charts([])
    assert all(len(c.data[0]) == 1 and np.isnan(c.data[1]).all() for c in empty.values())


def test_the_comparison_holds_one_curve_per_run_with_gaps_after_the_shorter():
    runs = [(RunSummary(1, "stopped", 3, 3, "small", "sin", "smoke", 0, 0.0, 0.0, None, 0.1), [1.0, 2.0, 3.0]),
            (RunSummary(2, "running", 1, 3, "small", "cpg", "smoke", 1, 0.0, 0.0, 1, 0.1), [0.5])]
    c = comparison_chart(runs)
    assert [series_name(s["label"]) for s in c.series[1:]] == ["run 1 (small, sin)", "run 2 (small, cpg)"]
    assert list(c.data[0]) == [0.0, 1.0, 2.0]
    assert np.isnan(c.data[2][1:]).all() and c.data[2][0] == 0.5
    assert c.axes[1]["label"].startswith("best fitness")


# ---- the Runs tab in process ---------------------------------------------------------------------
def viewer(server, lab, **kw):
    """(hub, one browser tab's own view: tests/support.py's FakeClient stands for the tab)."""
    hub = LabView(server, lab, **kw)
    return hub, hub.connect(FakeClient(server))


@pytest.fixture
def lab_view(tmp_path):
    text = (REPO / "bodies" / "small.body").read_text()
    store = Store(tmp_path)
    lab = Lab(store, LabOptions(body_name="small", body_text=text, preset="smoke", backend="serial", start_paused=True))
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    hub, view = viewer(server, lab)
    yield lab, view
    lab.shutdown()
    hub.close()
    server.stop()
    store.close()


def generations(lab, run_id, n):
    lab.step()
    wait_until(lambda: len(lab.generations(run_id)) >= n and lab.snapshot().status == "paused", 60,
               what=f"{n} generations of run {run_id}")
    lab.flush_events()


def test_runs_tab_lists_opens_compares_and_resumes(lab_view):
    lab, view = lab_view
    g = view.gui
    a = lab.start()
    generations(lab, a, 1)
    b = lab.restart(seed=4)
    lab.pause()
    wait_until(lambda: lab.snapshot().status == "paused", 60, what="run b to pause")
    lab.flush_events()
    wait_until(lambda: list(g.runs._rows) == [b, a], 10, what="a row per run, newest first")
    table = g.runs.table.content.splitlines()
    assert table[0] == "| run | setup | status | gens | best | parent |"
    assert table[2].startswith(f"| **{b}** (current) | small · smoke · sin · family · seed 4 | paused |")
    assert table[3].startswith(f"| **{a}** | small · smoke · sin · family · seed 0 | stopped | 1/3 |")
    assert table[2].split("|")[4].strip() == f"{len(lab.generations(b))}/3"
    assert table[3].split("|")[5].strip() == f"{lab.generations(a)[0].best:.3f}"
    assert table[2].rstrip().endswith(f"| {a} |")  # b's parent is a

    # open a: its graphs and generations, while b evolves and the graphs stay on a
    g.runs.open_clicked(a)
    assert g.graphs.shown == a and g.runs.opened == a
    assert "run " + str(a) + " opened" in g.runs.heading.content and "| 0 |" in g.runs.generations.content
    fit = g.graphs.charts["fitness"]
    assert list(fit.data[0]) == [0.0]
    generations(lab, b, 1)
    assert g.graphs.shown == a and list(fit.data[1]) == [lab.generations(a)[0].best]
    g.runs.open_clicked(None)
    assert g.graphs.shown == b and g.runs.opened is None and not g.runs.back.visible

    # ticks feed the comparison graph
    box_a, box_b = g.runs._rows[a][1], g.runs._rows[b][1]
    for box in (box_a, box_b):
        box.value = True
    g.runs._compare()
    assert g.graphs.compared == (a, b)
    assert [series_name(s["label"]) for s in g.graphs.comparison.series[1:]] == [f"run {a} (small, sin)",
                                                                                 f"run {b} (small, sin)"]
    box_a.value = False
    g.runs._compare()
    assert len(g.graphs.comparison.series) == 2 and g.graphs.compared == (b,)

    # resume a: it becomes the current run
    assert g.runs._resume(a).startswith(f"run {a} is the current run")
    assert lab.current_run_id == a
    lab.pause()


def test_resume_needs_the_token(tmp_path):
    from types import SimpleNamespace

    from app.lab.access import AccessPolicy

    text = (REPO / "bodies" / "small.body").read_text()
    store = Store(tmp_path)
    lab = Lab(store, LabOptions(body_name="small", body_text=text, preset="smoke", backend="serial", start_paused=True))
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    hub, view = viewer(server, lab, policy=AccessPolicy.for_bind("127.0.0.1", (), "s3cret"))
    try:
        a = lab.start()
        b = lab.restart(seed=2)
        lab.flush_events()
        wait_until(lambda: a in view.gui.runs._rows, 10, what="a row for run a")
        group = view.gui.runs._rows[a][0]
        notes = []
        client = SimpleNamespace(add_notification=lambda title, body, **kw: notes.append(title))
        group._impl.value = "resume"

        def click():  # what viser does for a click
            for cb in list(group._impl.update_cb):
                cb(SimpleNamespace(client=client, client_id=7, target=group))

        click()
        view.submit(lambda: None).result(30)
        assert notes == ["token required"] and lab.current_run_id == b
        view._token_field = SimpleNamespace(value="s3cret")  # the tab's own token field
        click()
        view.submit(lambda: None).result(60)
        assert lab.current_run_id == a
        assert view.gui.message.content.startswith(f"run {a} is the current run")
    finally:
        lab.shutdown()
        hub.close()
        server.stop()
        store.close()
