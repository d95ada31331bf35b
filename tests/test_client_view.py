"""The viewer's per-tab views, the selection list and the camera rule, in process (no browser): every browser
tab's view is its own (selection, preview, camera, messages) while the run's state reaches
every tab; marks are idempotent in the runner, the lab and the API; "applies when
generation N is bred" follows the runner's real schedule; breed-from-picks without a pick
changes nothing; a pending pause is in the snapshot and ``/api/run``; a generation's stored
mode is the mode it was bred with; the ETA is this generation's own rate; no emoji.
Viewer tests use :class:`support.FakeClient` (the server's own scene and GUI for a tab)."""

from __future__ import annotations

import re
import threading
import time
from types import SimpleNamespace

import pytest
from fastapi.testclient import TestClient

from app.lab import InvalidRequest, Lab, LabOptions
from app.runs.config import RunConfig
from app.runs.runner import Runner, RunListener
from app.runs.store import Store
from app.viewer import client as client_module
from app.viewer import tableaux
from app.viewer.gui import MESSAGE_SECONDS, eta_seconds, generations_text
from app.viewer.style import MARK_COLORS
from app.web.app import create_app
from evolution.evaluation.factory import make_evaluator
from evolution.evaluation.serial import SerialEvaluator
from sim.parser import load_body
from support import lab_view, FakeClient, one_generation, REPO, scaled, wait_until, watching

SMALL = load_body(REPO / "bodies" / "small.body")
EMOJI = re.compile("[\U0001F300-\U0001FAFF\u2600-\u2604\u2606-\u27BF]")  # ★ (U+2605) is a text symbol every font has


def options(**kw) -> LabOptions:
    return LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="smoke", backend="serial", **kw)


class Gated:
    """An evaluator factory whose evaluations wait at a gate: a generation stays in flight
    until the test opens it."""

    def __init__(self):
        self.gate = threading.Event()
        self.gate.set()
        self.entered = threading.Event()

    def __call__(self, *a, **kw):
        ev = make_evaluator(*a, **kw)
        inner = ev.evaluate

        def evaluate(*args, **kw2):
            self.entered.set()
            self.gate.wait(120)
            return inner(*args, **kw2)

        ev.evaluate = evaluate
        return ev


def color_of(stage, i: int) -> tuple:
    """The colour stage draws individual ``i`` in (its first segment of the first mesh)."""
    g, h = stage._meshes[0]
    return tuple(int(v) for v in h.batched_colors[i * len(g.segments)])


def click(handle):
    """What viser runs for a client's click on a button."""
    for cb in list(handle._impl.update_cb):
        cb(SimpleNamespace(client=None, client_id=None, target=handle))


@pytest.fixture
def lab(tmp_path):
    store = Store(tmp_path)
    gated = Gated()
    lab = Lab(store, options(start_paused=True), evaluator_factory=gated)
    lab.gated = gated
    yield lab
    gated.gate.set()
    lab.shutdown()
    store.close()


@pytest.fixture
def hub(lab):
    with lab_view(lab) as h:
        yield h


# ---- the runner's schedule, idempotent marks, the bred-with mode -----------------------------------
def test_marks_are_idempotent_and_apply_when_the_runner_breeds_them(tmp_path):
    store = Store(tmp_path)
    cfg = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke")
    rid = store.create_run(cfg)
    seen = {}

    class During(RunListener):
        def on_progress(self, generation, done, total, elapsed):
            if generation == 1 and not seen:  # generation 1 is bred and in flight
                seen["veto"] = runner.mark(0, 2, "veto")
                seen["in_flight"] = runner.in_flight
                runner.set_mode("aesthetic")  # switched during generation 1: it changes the next one

    try:
        with SerialEvaluator(cfg.eval_context()) as ev:
            runner = Runner(store, rid, ev, During())
            runner.run(1)
            assert runner.applies_at == 1 and runner.in_flight is None
            first = runner.mark(0, 1, "favour")
            again = runner.mark(0, 1, "favour")
            assert first.recorded and not again.recorded and again.action_id == first.action_id
            assert first.applies_at == 1
            assert [(a.index, a.action) for a in store.actions(rid)] == [(1, "favour")]
            nothing = runner.mark(0, 3, "clear")
            assert not nothing.recorded and nothing.action_id is None
            runner.run(1)
            assert seen["in_flight"] == 1 and seen["veto"].recorded and seen["veto"].applies_at == 2
            assert store.generations(rid)[1].mode == "fitness"  # the mode it was bred with
            runner.set_mode("fitness")
            runner.run(1)
            applied = {a.action: a.applied_generation for a in store.actions(rid)}
            assert applied == {"favour": 1, "veto": 2}
            assert runner.mark(0, 2, "veto").recorded  # bred: marking it again is a new action
    finally:
        store.close()


def test_breed_from_picks_without_picks_changes_nothing(lab):
    lab.start()
    one_generation(lab)
    lab.set_mode("aesthetic")
    before = lab.snapshot()
    with pytest.raises(InvalidRequest, match="pick at least one individual first"):
        lab.step()
    threading.Event().wait(0.7)  # longer than the paused runner's 0.5 s poll: it would have moved
    assert lab.snapshot() == before and before.status == "paused"
    with TestClient(create_app(lab), base_url="http://127.0.0.1") as api:
        r = api.post("/api/run/step")
        assert r.status_code == 422 and "pick at least one individual first" in r.text
    assert lab.snapshot() == before


def test_a_pending_pause_and_the_schedule_are_reported(lab):
    lab.start()
    one_generation(lab)
    lab.gated.gate.clear()
    lab.gated.entered.clear()
    lab.resume()
    assert lab.gated.entered.wait(60)  # generation 1 is bred and in flight
    lab.pause()
    snap = lab.snapshot()
    assert snap.in_flight == 1 and snap.pausing_after == 1 and snap.status == "running"
    with TestClient(create_app(lab), base_url="http://127.0.0.1") as api:
        run = api.get("/api/run").json()
        assert run["pausing_after"] == 1 and run["in_flight"] == 1
        body = {"generation": 0, "index": 1, "action": "favour"}
        first, again = api.post("/api/selection", json=body).json(), api.post("/api/selection", json=body).json()
        assert first["recorded"] and not again["recorded"] and again["action_id"] == first["action_id"]
        assert first["applies_at"] == 2  # generation 1 was bred before the mark
        assert [a["action"] for a in api.get(f"/api/runs/{snap.id}/actions").json()] == ["favour"]
        lab.gated.gate.set()
        wait_until(lambda: lab.snapshot().status == "paused", 60, what="the pause")
        assert lab.snapshot().pausing_after is None
        one_generation(lab)
        acts = api.get(f"/api/runs/{snap.id}/actions").json()
        assert acts[0]["applied_generation"] == first["applies_at"]


# ---- per-viewer views -----------------------------------------------------------------------------
def test_a_tabs_selection_preview_and_messages_are_its_own(hub, lab):
    a, b = watching(hub, lab, 1, 2)
    assert a.view == b.view == "population" and a.stage.tableau is b.stage.tableau is hub.population
    a.select(1)
    assert a.selected == 1 and b.selected is None
    assert a.stage.halo_track == 1 and b.stage.halo_track is None  # a's selection is outlined in a's scene only
    assert color_of(a.stage, 1) == color_of(b.stage, 1)  # in its own colour
    a.preview(SMALL)
    assert a.view == "preview" and b.view == "population" and b.stage.tableau is hub.population
    a.say("only for a")
    assert a.gui.message.content == "only for a" and b.gui.message.content != "only for a"
    a.gui.expire(time.perf_counter() + MESSAGE_SECONDS + 1)
    assert a.gui.message.content == ""

    # the run's state reaches both: a mark, the status
    b.select(2)
    assert "favoured" in b.mark_selected("favour")
    lab.flush_events()
    favoured = MARK_COLORS["favour"]
    assert hub.live.marks[2] == "favour" and color_of(b.stage, 2) == favoured and b.stage.halo_track == 2
    assert "generation 0, #2: favour" in a.gui.selection.history.content
    a.back_to_population()
    assert a.view == "population" and color_of(a.stage, 2) == favoured

    # a new run: a's preview gives way to it by itself; the selection goes
    new = lab.restart(seed=3)
    lab.flush_events()  # the new run waits for its generation 0, or (a quiet machine) already shows it
    assert a.view == b.view and a.view in ("waiting", "population") and b.selected is None
    assert a.stage.tableau is b.stage.tableau is hub.population and hub.population.run_id == new
    hub.disconnect(a.client)
    assert 1 not in hub.clients and a.closed


def test_the_list_of_individuals_and_the_scene_select_each_other(hub, lab):
    """A row selects its body and a body its row; a click on empty ground deselects, one that
    meets a body does not, nor the scene's half of a click whose other half picked a body."""
    v = watching(hub, lab)
    sel = v.gui.selection
    live = hub.live
    assert len(sel.rows) == len(live.heads) and sel.rows[0].label.startswith("#0 · family 0 · ")
    sel.sort.value = "fitness"
    sel.show_list()
    fits = [live.heads[i].fitness for i in sel.order]
    assert fits == sorted(fits, reverse=True)
    k = 2
    click(sel.rows[k])  # a row selects its body
    assert v.selected == sel.order[k] and sel.rows[k].color == "blue"
    assert sum(r.color == "blue" for r in sel.rows) == 1
    v._on_pick(0)  # a click on a body selects its row
    assert sel.rows[sel.order.index(0)].color == "blue" and sum(r.color == "blue" for r in sel.rows) == 1

    # a click on empty ground deselects; a click that meets a body does not
    v._picked_at -= client_module.PICK_WINDOW  # (a later click than the pick's)
    stacked = v.stage._stacked
    centre = stacked[max(v.stage._last_k, 0), 0, 0, :3].astype(float)
    v._on_scene_click(SimpleNamespace(ray_origin=tuple(centre + [50.0, 0, 0]), ray_direction=(-1.0, 0, 0)))
    assert v.selected == 0
    v._on_scene_click(SimpleNamespace(ray_origin=(0.0, 0.0, 50.0), ray_direction=(0.0, 0.0, 1.0)))
    assert v.selected is None and all(r.color == "gray" for r in sel.rows)

    # a body's own click and the scene's click come from one click of the pointer, in either
    # order: the scene's, meeting nothing where the server's pose is now, does not undo the pick
    v._on_pick(1)
    v._on_scene_click(SimpleNamespace(ray_origin=(0.0, 0.0, 50.0), ray_direction=(0.0, 0.0, 1.0)))
    assert v.selected == 1
    v._picked_at -= client_module.PICK_WINDOW
    v._on_scene_click(SimpleNamespace(ray_origin=(0.0, 0.0, 50.0), ray_direction=(0.0, 0.0, 1.0)))
    assert v.selected is None


def test_the_camera_frames_each_generation_unless_the_viewer_moved_it(hub, lab, monkeypatch):
    monkeypatch.setattr(client_module, "CAMERA_SETTLE", 0.0)
    moved, still = watching(hub, lab, 1, 2)
    framed = tableaux.camera_for(hub.population)
    assert tuple(moved.client.camera.position) == framed[0] and tuple(still.client.camera.look_at) == framed[1]
    assert tuple(hub.server.initial_camera.position) == pytest.approx(framed[0])  # a new browser's camera
    moved._on_camera(SimpleNamespace(position=framed[0], look_at=framed[1]))  # the echo of our own move
    assert not moved.camera_moved
    moved._on_camera(SimpleNamespace(position=(9.0, 9.0, 9.0), look_at=(0.0, 0.0, 0.0)))  # the user's
    moved.client.camera.position = (9.0, 9.0, 9.0)
    assert moved.camera_moved
    first = hub.population
    one_generation(lab)
    assert hub.population is not first
    assert moved.client.camera.position == (9.0, 9.0, 9.0)
    assert tuple(still.client.camera.position) == tableaux.camera_for(hub.population)[0]
    moved.back_to_population()  # asked for: framed again, and followed from then on
    assert not moved.camera_moved and tuple(moved.client.camera.position) == tableaux.camera_for(hub.population)[0]


# ---- words ------------------------------------------------------------------------------------------
def test_one_way_of_counting_generations_and_the_eta_of_this_generation(hub, lab):
    from app.lab import RunSnapshot

    assert generations_text(RunSnapshot(id=1, generation=3, in_flight=3, generations_target=100)) == \
        "generation 3 in flight · 3 of 100 complete"
    assert generations_text(RunSnapshot(id=1, generation=3, generations_target=100)) == "3 of 100 complete"
    assert eta_seconds(0, 4.0, 10) is None and eta_seconds(10, 2.0, 30) == pytest.approx(6.0)
    v = hub.connect(FakeClient(hub.server, 1))
    g = v.gui
    g.show_progress(3, 1, 101, 30.0)  # the first report: start-up time, no rate yet
    assert "ETA" not in g.progress_text.content
    g.show_progress(3, 21, 101, 32.0)  # 20 evaluations in 2 s: 80 left take 8 s (not 80 · 32/21)
    assert g.progress_text.content.endswith("ETA 8 s") and "generation 3 in flight" in g.progress_text.content


def test_no_emoji_in_the_app():
    found = []
    for path in sorted((REPO / "app").rglob("*.py")):
        rel = str(path.relative_to(REPO))
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if EMOJI.search(line):
                found.append(f"{rel}:{n}: {line.strip()}")
    assert not found, "\n".join(found)


def test_a_slow_call_in_one_tab_never_delays_another_tabs(hub, lab):
    """Each tab has its own background worker: tab A's slow showcase or preview (here, a call
    held at a gate) leaves tab B's calls running at once; A's own calls keep their order; a
    closed tab's queued calls are dropped."""
    a, b = hub.connect(FakeClient(hub.server, 1)), hub.connect(FakeClient(hub.server, 2))
    gate, order = threading.Event(), []
    held = a.submit(lambda: (gate.wait(60), order.append("a1")))
    queued = a.submit(lambda: order.append("a2"))
    assert b.submit(lambda: "b").result(timeout=scaled(10)) == "b"  # while A's call is held
    assert not held.done() and not queued.done()
    gate.set()
    queued.result(timeout=scaled(10))
    assert order == ["a1", "a2"]
    gate.clear()
    a.submit(lambda: gate.wait(60))
    dropped = a.submit(lambda: order.append("never"))
    hub.disconnect(a.client)
    gate.set()
    assert dropped.cancelled() and a.closed
    assert b.submit(lambda: "still").result(timeout=scaled(10)) == "still"


def test_the_selection_survives_a_new_generation_and_a_mark_lands_on_what_was_selected(hub, lab):
    """Selected #2 of generation 0; generation 1 arrives before the click on *favour*: the
    favour is recorded on #2 of generation 0 (what the person saw), not on the new #2; the
    Selection tab keeps showing it, off the stage; the new generation's #2 is not drawn
    selected."""
    v = watching(hub, lab)
    v.select(2)
    picked = hub.live.heads[2]
    one_generation(lab)
    assert hub.live.generation == 1 and v.selected == 2 and v.selected_generation == 0
    assert "#2** of generation 0 — an earlier generation" in v.gui.selection.selected.content
    assert f"{picked.fitness:.4f}" in v.gui.selection.selected.content
    assert color_of(v.stage, 2) == tuple(tableaux.population_looks(hub.live, v.stage.tableau)[0][2])
    assert v.stage.halo_track is None  # the new generation's #2 is not outlined: it is not the one selected
    said = v.mark_selected("favour")
    assert said.startswith("favoured #2 of generation 0 (an earlier generation)"), said
    acts = lab.actions(lab.current_run_id)
    assert [(a.generation, a.index, a.action) for a in acts] == [(0, 2, "favour")]


def test_the_list_says_what_the_persons_actions_did_to_the_generation_they_shaped(hub, lab):
    """Favour 0-0 and 0-1, veto 0-3: generation 1's list says it was bred after them;
    generation 2 (no actions) says nothing of the kind."""
    v = watching(hub, lab)
    for i, action in ((0, "favour"), (1, "favour"), (3, "veto")):
        v.select(i)
        v.mark_selected(action)
    one_generation(lab)
    head = v.gui.selection.list_head.content
    assert "generation 1 was bred after you pressed favour on 0-0 and 0-1, veto on 0-3" in head, head
    labels = [b.label for b in v.gui.selection.rows]
    origins = [h.origin for h in hub.live.heads]
    assert all(" · picked · " not in x and " · human-elite · " not in x for x in labels), labels
    assert sum(" · your pick · " in x for x in labels) == origins.count("picked"), (labels, origins)
    from app.viewer.gui.selection_tab import origin_words
    assert origin_words("sample", True) == "sampled after your picks" and origin_words("sample", False) == "sample"
    assert origin_words("human-elite", False) == "copy of your elite" and origin_words("child", True) == "child"
    one_generation(lab)
    assert "bred after you" not in v.gui.selection.list_head.content
    from app.viewer.gui.selection_tab import bred_after
    acts = [SimpleNamespace(generation=4, index=k, action="favour", applied_generation=5) for k in (1, 2, 7)]
    assert bred_after(5, acts) == "generation 5 was bred after you pressed favour on 4-1, 4-2 and 4-7"
    assert bred_after(6, acts) is None


def test_your_picks_say_what_followed_them(hub, lab):
    """Favour 0-2 and veto 0-3, then sort by a style measure: "your picks"
    names the buttons pressed and generation 1's best and mean against generation 0's, and,
    sorted by a style measure, the picked individual's value against its generation's; picks
    of generation 0 applied when generation 2 was bred are compared with generation 0."""
    from app.viewer.gui import style_measures as sm
    from app.viewer.gui.selection_tab import pick_effects

    v = watching(hub, lab)
    sel = v.gui.selection
    for i, action in ((2, "favour"), (3, "veto")):
        v.select(i)
        v.mark_selected(action)
    one_generation(lab)
    gens = lab.generations(lab.current_run_id)
    text = sel.history.content
    assert "**your picks**" in text and f"- favour on 0-2, veto on 0-3 → generation 1: best {gens[1].best:.3f}" \
        f" (generation 0: {gens[0].best:.3f}), mean {gens[1].mean:.3f} (generation 0: {gens[0].mean:.3f})" in text, text
    label = next(k for k in sm.SORT_LABELS if sm.SORT_LABELS[k] == "speed_mps")
    sel.sort.value = label
    sel._sorted(None)
    picked = lab.individuals(lab.current_run_id, 0)[2].style
    want = sm.number("speed_mps", sm.value("speed_mps", picked))
    assert f"{sm.name('speed_mps')}: your picks {want}" in sel.history.content, sel.history.content
    acts = [SimpleNamespace(generation=0, index=2, action="favour", applied_generation=1)]
    assert pick_effects(acts, gens[:1], lambda g: []) == []  # the generation bred after is not complete
    one_generation(lab)
    gens = lab.generations(lab.current_run_id)
    reads = []

    def individuals(g):
        reads.append(g)
        return lab.individuals(lab.current_run_id, g)

    late = [SimpleNamespace(generation=0, index=k, action="favour", applied_generation=2) for k in (2, 4)]
    line, = pick_effects(late, gens, individuals, "speed_mps")  # picks of generation 0 applied at generation 2
    assert f"(generation 0: {gens[0].best:.3f})" in line and "generation 0's upright heads" in line, line
    assert reads == [0]  # each generation's individuals read once


def test_the_page_says_what_is_on_screen_until_dismissed_and_keeps_the_colours_in_view(hub, lab):
    """Two plain lines in the header say what the bodies are and what a person can do; *got it*
    hides them in that tab only; the colour legend stays in the header (not only in a tab)."""
    from app.viewer.style import LEGEND_ITEMS

    a = hub.connect(FakeClient(hub.server, 1))
    b = hub.connect(FakeClient(hub.server, 2))
    assert a.gui.intro.visible and "What you see" in a.gui.intro.content and "favour" in a.gui.intro.content
    click(a.gui.got_it)
    assert not a.gui.intro.visible and not a.gui.got_it.visible
    assert b.gui.intro.visible  # the other tab still has them
    for name, _ in LEGEND_ITEMS:
        assert name in a.gui.legend.content and a.gui.legend.visible


def test_show_elite_says_what_it_simulates_while_it_runs_and_then_how_long_it_took(hub, lab, monkeypatch):
    v = watching(hub, lab)
    seen = []
    real = v.showcase

    def showcase(g, run_id=None):
        seen.append(v.gui.showcase.info.content)  # what the tab says while the elite is simulated
        return real(g, run_id)

    monkeypatch.setattr(v, "showcase", showcase)
    click(v.gui.showcase.show_elite)
    wait_until(lambda: v.view == "showcase" and v.gui.showcase.info.content.endswith(" s)"), 120,
               what="the showcase and its message")
    assert seen == ["simulating generation 0's elite and the null-AI over the whole episode in DART…"]
    assert re.search(r"\(\d+\.\d s\)$", v.gui.showcase.info.content), v.gui.showcase.info.content


def test_a_row_clicked_as_the_next_generation_arrives_acts_on_the_individual_it_showed(hub, lab):
    """The rows are bound to the individual they show: a new generation brings new rows and
    hides the old ones; a click on an old row (sent before the browser had the new list)
    selects, and a mark then lands on, that row's individual of the earlier generation — not
    the new generation's individual of the same number."""
    v = watching(hub, lab)
    sel = v.gui.selection
    old_rows, old_order, first = list(sel.rows), list(sel.order), hub.live
    one_generation(lab)
    assert hub.live.generation == first.generation + 1
    assert all(not b.visible for b in old_rows) and all(b.visible for b in sel.rows)
    assert not set(map(id, old_rows)) & set(map(id, sel.rows))  # new rows, not the old ones relabelled
    k = 3
    click(old_rows[k])  # the click was on the old list's row k
    assert (v.selected, v.selected_generation) == (old_order[k], first.generation)
    assert v.selected_head.key == first.heads[old_order[k]].key
    v.mark_selected("favour")
    lab.flush_events()
    acts = lab.actions(lab.current_run_id)
    assert [(a.generation, a.index, a.action) for a in acts][-1] == (first.generation, old_order[k], "favour")
    one_generation(lab)  # the next change removes them
    kept = set(map(id, sel.rows)) | set(map(id, sel._retired))
    assert not set(map(id, old_rows)) & kept


def test_the_labels_follow_their_bodies_through_the_replay(hub, lab):
    """A population's label i stays over body i in every frame of the loop: it moves by the
    body's horizontal move since the loop's start (to within the 1 cm it may lag before it is
    sent), at its own height; the ★ label moves with the elite."""
    import numpy as np

    from app.viewer.stage import LABEL_STEP, Stage

    watching(hub, lab)
    tab = tableaux.population(hub.live, lab.physics())
    stage = Stage(hub.server.scene, hub.server.atomic, lambda *a: None)  # no animation loop: ticked here
    try:
        stage.show(tab)
        start = np.array([h.position for h in stage._labels])
        assert np.allclose(start, [p for _, p in tab.labels])
        centre = tableaux.stack_tracks(tab.frames, tab.offsets)[:, :, :, :2].mean(axis=2)  # (F, N, 2)
        drift = np.abs(centre - centre[:1]).max(axis=(1, 2))
        assert drift.max() > 0.05, "no body moved: nothing to follow"
        for k in (int(np.argmax(drift)), len(centre) // 2, len(centre) - 1, 0):
            stage.tick(stage._t0 + (k + 0.5) * stage._dt)
            now = np.array([h.position for h in stage._labels])
            assert np.allclose(now[:, :2], start[:, :2] + centre[k] - centre[0], atol=LABEL_STEP + 1e-6), k
            assert np.array_equal(now[:, 2], start[:, 2])
        elite = hub.live.elite_index
        assert stage._labels[elite].text.endswith("★")
    finally:
        stage.close()


def test_a_segment_clicked_in_the_preview_is_chosen_in_the_body_tab(hub, lab):
    """In the preview (the current body, then the edited one) a click on a segment chooses
    that segment in the Body tab's segment sizes; in the population a click selects the body."""
    from sim.body_edit import resize_segment

    v = watching(hub, lab)
    current = lab.current_body()
    from sim.parser import parse_body

    body = parse_body(resize_segment(current.source, current.order[1], (0.5, 0.5, 0.5)), "small")
    v.preview(body)
    assert v.view == "preview"
    k = len(current.order) + 2  # the edited body's third segment in tree order
    v._on_pick(0, None, k)
    assert v.gui.body.segment.value.split(" ", 1)[0] == str(body.order[2])
    v._on_pick(0, None, 1)  # the current body's second
    assert v.gui.body.segment.value.split(" ", 1)[0] == str(current.order[1])
    assert v.selected is None  # a preview click selects no individual
    v.back_to_population()
    v._on_pick(2, None, 0)
    assert v.selected == 2
