"""The lab's steering tools in the viewer (docs/design.md §7, §10), in process (no browser):
the Selection tab's rows and panel show the style (sorted by any style measure, plain units,
the generation's upright range); *more / less like this* go the marks' way and leave a
standing line with a *stop* button; the steering slider sets the run's weight and needs the
token; the "A or B" pair is this tab's own, two bodies large and in sync, answered into the
store and followed by the next question, kept while the run moves on; the Graphs tab's
style graph (pure builder and its per-run cache). Viewer tests use :class:`support.FakeClient`."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import viser

from app.lab import STYLE_KEYS, Lab, LabOptions
from app.lab.access import AccessPolicy
from app.runs.store import Store
from app.viewer import framing, tableaux
from app.viewer.gui import graphs_tab, style_measures as sm
from app.viewer.gui.graphs_tab import StyleSpan, series_name, style_chart, style_span
from app.viewer.gui.selection_tab import SORTS, STEERING, row_order, row_text, standing_kinds, standing_text
from app.viewer.pairwise import pair_tableau
from app.viewer.view import LabView
from evolution.evaluation.fitness import Outcome
from sim.measure import Style
from sim.parser import load_body
from support import FakeClient, free_port, one_generation, REPO, watching

SMALL = load_body(REPO / "bodies" / "small.body")


def style(**kw) -> Style:
    return Style(**{k: kw.get(k) for k in STYLE_KEYS})


def head(fitness: float, outcome: Outcome = Outcome.COMPLETED, st: Style | None = None, origin: str = "member"):
    return SimpleNamespace(fitness=fitness, origin=origin,
                           evaluation=SimpleNamespace(outcome=outcome, style=st, steps=10, frames=None, frame_dt=0.02))


# ---- words, rows, the panel (pure) ----------------------------------------------------------------
def test_every_style_key_has_words_and_a_sort():
    assert set(sm.WORDS) == set(STYLE_KEYS) and len(STYLE_KEYS) == 11
    assert SORTS[:2] == ("index", "fitness") and [sm.SORT_LABELS[s] for s in SORTS[2:]] == list(STYLE_KEYS)
    assert sm.text("knee_flexion_deg", {"knee_flexion_deg": 12.04}) == "knee flexion 12.0°"
    assert sm.text("stride_m", {"stride_m": 0.3021}) == "stride 0.302 m"
    assert sm.text("speed_mps", {"speed_mps": 0.5}) == "speed 0.50 m/s"
    assert sm.text("cadence_hz", {"cadence_hz": 3.25}) == "cadence 3.25 /s"
    assert sm.text("arm_swing_deg", {"arm_swing_deg": None}) == "arm swing —"
    assert sm.text("lateral_m", None) == "lateral —"
    assert sm.range_text("trunk_lean_deg", (-2.5, 4.0)) == "-2.5–4.0°" and sm.range_text("stride_m", None) == "—"


def test_rows_show_the_style_measure_sorted_by_and_sort_by_it():
    heads = [head(1.0, st=style(stride_m=0.2)), head(3.0, st=style(stride_m=None)),
             head(2.0, st=style(stride_m=0.5)), head(0.5, Outcome.DROPPED, None)]
    by = "stride (m)"
    assert row_order(heads, by) == [2, 0, 1, 3]  # largest first, not measured last (by index)
    assert row_order(heads, "fitness") == [1, 2, 0, 3] and row_order(heads, "index") == [0, 1, 2, 3]
    assert row_text(2, heads[2], None, False, by) == "#2 · family 2 · 2.000 · stride 0.500 m · completed · member ·" \
                                                     " no mark"
    assert row_text(1, heads[1], "favour", True, by, "more") == \
        "#1 · family 1 · 3.000 · stride — · completed · member · elite · favoured · more like this"
    assert row_text(0, heads[0], None, False) == "#0 · family 0 · 1.000 · completed · member · no mark"


def test_the_panel_gives_eleven_values_and_the_upright_range():
    heads = [head(1.0, st=style(knee_flexion_deg=10.0, stride_m=0.3)),
             head(2.0, Outcome.STOPPED_LATE, style(knee_flexion_deg=30.0)),
             head(3.0, Outcome.DROPPED, style(knee_flexion_deg=80.0, stride_m=9.0)),  # fell: not in the range
             head(4.0, Outcome.FAILED, None)]
    ranges = sm.upright_range(sm.head_rows(heads))
    assert ranges["knee_flexion_deg"] == (10.0, 30.0) and ranges["stride_m"] == (0.3, 0.3)
    assert ranges["arm_swing_deg"] is None
    lines = sm.panel_table(sm.as_dict(heads[0].evaluation.style), ranges, 4, 0)
    assert lines[0] == "| style | #0 | generation 4, upright heads |" and len(lines) == 2 + 11
    assert "| knee flexion | 10.0° | 10.0–30.0° |" in lines and "| arm hang | — | — |" in lines
    fallen = sm.panel_table(None, sm.upright_range(sm.head_rows(heads[2:])), 4, 2)
    assert "none upright" in fallen[0] and all(line.endswith("| — | — |") for line in fallen[2:])


def test_the_standing_line():
    acts = [SimpleNamespace(generation=3, index=4, action="less"), SimpleNamespace(generation=3, index=4, action="more"),
            SimpleNamespace(generation=2, index=1, action="less"), SimpleNamespace(generation=2, index=0, action="favour")]
    kinds = standing_kinds(("2-1", "3-4"), acts)
    assert kinds == {"2-1": "less", "3-4": "more"}  # the last of more / less on each
    assert standing_text({"3-4": "more"}) == "standing: more like 3-4 · clear it to stop"
    assert standing_text(kinds) == "standing: less like 2-1, more like 3-4 · clear them to stop"
    assert standing_text({}).startswith("standing: none")


# ---- the style graph (pure) ---------------------------------------------------------------------
def test_the_style_graph_has_the_elite_and_the_upright_range_by_whole_generation():
    views = [SimpleNamespace(style={"stride_m": 0.4}, outcome="completed", elite=True),
             SimpleNamespace(style={"stride_m": 0.1}, outcome="rejected", elite=False),
             SimpleNamespace(style={"stride_m": 2.0}, outcome="dropped", elite=False)]
    s0 = style_span(0, views)
    assert s0.elite == {"stride_m": 0.4} and s0.ranges["stride_m"] == (0.1, 0.4)
    spans = [s0, StyleSpan(1, None, {k: None for k in STYLE_KEYS}), StyleSpan(2, {"stride_m": 0.5},
                                                                                 {"stride_m": (0.2, 0.6)})]
    c = style_chart("stride_m", spans)
    x, elite, lo, hi = c.data
    assert list(x) == [0.0, 1.0, 2.0] and elite[0] == 0.4 and np.isnan(elite[1]) and elite[2] == 0.5
    assert lo[0] == 0.1 and hi[2] == 0.6 and np.isnan(lo[1])  # a generation without it: a gap
    assert [s["label"] for s in c.series[1:]] == ["elite: 0.500 m", "upright min: 0.200 m", "upright max: 0.600 m"]
    assert c.axes[0]["incrs"] == graphs_tab.GENERATION_INCRS and c.axes[1]["label"] == "stride (m)"
    lo_y, hi_y = c.scales["y"]["range"]
    assert lo_y < 0.1 and hi_y > 0.6 and c.scales["x"]["range"] == (0.0, 2.0)
    one = style_chart("knee_flexion_deg", spans[:1])
    assert one.scales["x"]["range"] == (-0.5, 0.5) and series_name(one.series[1]["label"]) == "elite"
    assert one.series[1]["label"] == "elite: –" and one.axes[1]["label"] == "knee flexion (°)"
    empty = style_chart("stride_m", [])
    assert len(empty.data[0]) == 1 and all(len(col) == 1 for col in empty.data)  # never empty columns


# ---- in process on a real lab ---------------------------------------------------------------------
@pytest.fixture
def lab(tmp_path):
    store = Store(tmp_path)
    lab = Lab(store, LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="smoke", backend="serial",
                                start_paused=True))
    yield lab
    lab.shutdown()
    store.close()


@pytest.fixture
def server():
    s = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield s
    s.stop()


@pytest.fixture
def hub(lab, server):
    h = LabView(server, lab)
    yield h
    h.close()


def click(handle, client=None):
    """What viser runs for a client's click on a button."""
    for cb in list(handle._impl.update_cb):
        cb(SimpleNamespace(client=client, client_id=None, target=handle))


def drag(handle, value, client):
    """What viser runs when a browser moves an input (a slider) to ``value``."""
    handle._impl.value = value
    for cb in list(handle._impl.update_cb):
        cb(SimpleNamespace(client=client, client_id=client.client_id, target=handle))


def test_more_like_this_marks_and_stands_until_stopped(hub, lab):
    v = watching(hub, lab)
    sel = v.gui.selection
    live = hub.live
    v.select(1)
    panel = sel.style.content.splitlines()
    for k, line in zip(STYLE_KEYS, panel[2:], strict=True):  # the selected body's eleven values
        assert line.startswith(f"| {sm.name(k)} | {sm.number(k, getattr(live.heads[1].evaluation.style, k))} | ")
    click(sel.buttons["more"])
    lab.flush_events()
    g = live.generation
    assert sel.note.content.startswith(f"more like #1 of generation {g}") and "applies when generation 1 is bred" \
        in sel.note.content
    assert lab.snapshot().standing == (f"{g}-1",) and hub.live.marks[1] == "favour"  # the favour path, and a direction
    assert sel.standing.content == f"standing: more like {g}-1 · clear it to stop"
    assert list(sel.stops) == [f"{g}-1"] and sel.stops[f"{g}-1"].label == f"stop more like {g}-1"
    assert sel.rows[sel.order.index(1)].label.endswith("favoured · more like this")
    click(sel.buttons["less"])  # less like this replaces it: no mark, a direction the other way
    lab.flush_events()
    assert hub.live.marks[1] is None and sel.standing.content.startswith(f"standing: less like {g}-1")
    one_generation(lab)  # the next generation: the standing preference stays, its individual is gone from view
    assert lab.snapshot().standing == (f"{g}-1",) and sel.stops[f"{g}-1"].label == f"stop less like {g}-1"
    click(sel.stops[f"{g}-1"])
    lab.flush_events()
    assert lab.snapshot().standing == () and sel.standing.content.startswith("standing: none") and not sel.stops
    assert [a.action for a in lab.actions(live.run_id)] == ["more", "less", "clear"]


def test_rows_sort_by_a_style_measure_and_the_graph_follows(hub, lab, monkeypatch):
    v = hub.connect(FakeClient(hub.server, 1))
    run_id = lab.start()
    calls = []
    real = lab.individuals
    monkeypatch.setattr(lab, "individuals", lambda r, g: (calls.append((r, g)), real(r, g))[1])
    one_generation(lab)
    one_generation(lab)
    sel, graphs = v.gui.selection, v.gui.graphs
    key = "trunk_lean_deg"  # measured on the small body (it has no knee, no arm)
    sel.sort.value = sm.sort_label(key)  # its update re-sorts and redraws the style graph
    heads = hub.live.heads
    values = [heads[i].evaluation.style.trunk_lean_deg for i in sel.order]
    assert values == sorted(values, reverse=True)
    assert all(f" · {sm.text(key, heads[i].evaluation.style.to_dict())} · " in b.label
               for b, i in zip(sel.rows, sel.order))
    assert graphs.style_key == key and graphs.style_measure.value == "trunk lean (°)"
    x, elite = graphs.style_chart.data[:2]
    stats = lab.generations(run_id)
    assert list(x) == [0.0, 1.0] and list(elite) == pytest.approx([s.elite_style[key] for s in stats])
    assert graphs.style_chart.axes[1]["label"] == "trunk lean (°)"
    assert sorted(set(calls)) == [(run_id, 0), (run_id, 1)] and len(calls) == 2  # each generation read once


def test_the_steering_slider_sets_the_weight_and_needs_the_token(lab, server):
    hub = LabView(server, lab, policy=AccessPolicy.for_bind("127.0.0.1", (), "s3cret"))
    try:
        lab.start()
        lab.flush_events()
        v = hub.connect(FakeClient(server, 1))
        other = hub.connect(FakeClient(server, 2))
        slider = v.gui.selection.steer
        assert slider.label == STEERING and (slider.min, slider.max, slider.step) == (0.0, 1.0, 0.05)
        assert slider.value == pytest.approx(lab.snapshot().steer_weight)
        drag(slider, 0.8, v.client)  # no token typed: refused, put back
        assert v.client.notes == ["token required"] and lab.snapshot().steer_weight == 0.5 and slider.value == 0.5
        v._token_field = SimpleNamespace(value="s3cret")
        drag(slider, 0.7000000001, v.client)
        assert lab.snapshot().steer_weight == 0.7 and "70 % your taste" in v.gui.message.content
        lab.flush_events()
        assert other.gui.selection.steer.value == pytest.approx(0.7)  # every tab follows the run's weight
    finally:
        hub.close()


def test_a_pair_is_this_tabs_own_answered_into_the_store_and_kept_while_the_run_goes_on(hub, lab):
    a_tab = hub.connect(FakeClient(hub.server, 1))
    b_tab = hub.connect(FakeClient(hub.server, 2))
    sel = a_tab.gui.selection
    run_id = lab.start()
    lab.flush_events()
    click(sel.compare)  # before the first generation: a message, not an error
    assert sel.pair_note.content.startswith("no pair to compare yet") and a_tab.view != "pair"
    one_generation(lab)
    click(sel.compare)
    pair = a_tab.pair
    assert a_tab.view == "pair" and b_tab.view == "population" and b_tab.stage.tableau is hub.population
    ia, ib = (int(x.split("-")[1]) for x in (pair.a, pair.b))
    tab = a_tab.stage.tableau
    assert tab.kind == "pair" and len(tab.frames) == 2 and [t for t, _ in tab.labels] == ["A", "B"]
    assert tab.info["pair"] == (ia, ib) and a_tab.stage.instances == 2 * len(SMALL.segments)
    assert all(b.visible for b in sel.answers.values()) and a_tab.gui.back.visible
    assert not any(b.visible for b in b_tab.gui.selection.answers.values())
    assert f"A = #{ia}" in sel.pair_note.content and f"B = #{ib}" in sel.pair_note.content

    g0 = pair.generation
    one_generation(lab)  # the run moves on: the question stays on screen
    assert a_tab.view == "pair" and a_tab.stage.tableau is tab and a_tab.pair == pair
    click(sel.answers["B"])
    prefs = lab.preferences(run_id)
    assert [(p.generation, p.better, p.worse, p.same) for p in prefs] == [(g0, ib, ia, False)]
    assert sel.pair_note.content.startswith(f"B (#{ib}) better than A (#{ia}): applies when generation") and \
        "Next: generation 1: A = #" in sel.pair_note.content  # the next question, on the new generation
    assert a_tab.pair.generation == g0 + 1 and a_tab.stage.tableau.generation == g0 + 1
    click(sel.answers["same"])
    assert lab.preferences(run_id)[-1].same
    a_tab.back_to_population()
    assert a_tab.view == "population" and a_tab.pair is None and not any(b.visible for b in sel.answers.values())
    assert sel.answers["A"].label == "A is better"
    assert "nothing to answer" in a_tab.answer("A")


def test_the_pair_replays_in_sync_large_and_apart(hub, lab):
    lab.start()
    one_generation(lab)
    live = hub.live
    tab = pair_tableau(live, 3, 1, lab.physics())
    stacked = tableaux.stack_tracks(tab.frames, tab.offsets)
    for k, i in enumerate((3, 1)):  # frame 0 of both is each episode's frame 0: one clock
        rec = live.heads[i].evaluation.frames
        assert np.allclose(stacked[0, k, :, :3], rec[0, :, :3] + tab.offsets[k])
        assert np.allclose(stacked[len(rec) - 1, k, :, :3], rec[-1, :, :3] + tab.offsets[k])
    (a_lo, a_hi), (b_lo, b_hi) = tab.boxes
    assert a_hi[1] < b_lo[1]  # their poses (a fall included) never overlap
    pos, look = tableaux.camera_for(tab)
    (pa, pb), _ = framing.project(np.array([p for _, p in tab.labels]), pos, look)
    assert pa[0] < pb[0]  # A on the left
    geometry = tab.geometry
    rest = np.array([tableaux.rest_box(f[0], geometry) for f in tab.frames]) + tab.offsets[:, None, :]
    assert framing.projected_heights(rest, pos, look).min() > framing.CANVAS_HEIGHT / 3  # large, standing
    px, depth = framing.project(framing.layout_points(tab.boxes), pos, look)  # and every pose on the canvas
    width = framing.CANVAS_HEIGHT * framing.DEFAULT_ASPECT
    assert (depth > 0).all() and px[:, 0].min() >= 0 and px[:, 0].max() <= width * (1 - framing.PANEL_FRACTION) + 1
    assert px[:, 1].min() >= 0 and px[:, 1].max() <= framing.CANVAS_HEIGHT + 1
