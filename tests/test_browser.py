"""End-to-end: a real ``evolab serve`` (smoke preset, small body) driven through Debian's
headless Chromium (Playwright). The browser tests run in file order on one server and one
page: the population renders, the graphs hold every completed generation, a click on a
body plus *favour* reaches the store, a broken body shows its line and column while the
run advances, an uploaded file lands in the editor, a valid edit restarts with the new
body, the showcase and the preview replace the view and come back; the last takes a
screenshot of the whole page (the README's pictures are taken by tests/test_browser_frame.py)
and checks the comparison graph. Two in-process tests
at the end (no browser, not marked) cover the token gate and a body with spheres and
capsules."""

from __future__ import annotations

import re

import pytest

from app.viewer.style import MARK_COLORS
from browser_support import (COLOR_JS, HUMANOID_SEGMENTS, INSTANCES_JS, LABELS_JS, PANEL_LEFT, PROJECT_JS, REPO,
                             SMALL_SEGMENTS, VIEWPORT, chart, chromium, click_button, dismiss_notifications, field,
                             open_lab, open_tab, outlined, region_stats, serve_small, wait_until)
from support import scaled

browser = pytest.mark.browser



@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with serve_small(tmp_path_factory.mktemp("lab")) as srv:
        yield srv


@pytest.fixture(scope="module")
def page(lab):
    with chromium() as browser:
        yield open_lab(browser, lab.viser_url)


def _rendered(page, box=(0, 60, PANEL_LEFT, VIEWPORT["height"])):
    stats = region_stats(page.screenshot(), box)
    return stats if stats["distinct"] > 40 and stats["non_background"] > 0.01 else None


def _body_text(page, text: str) -> None:
    box = field(page, "body file")
    box.fill(text)
    page.get_by_text("not validated yet").first.wait_for(timeout=scaled(10) * 1000)  # the edit reached the server


@browser
def test_population_renders(lab, page):
    run = lab.wait_idle()
    assert lab.generations(run["id"]), "no generation completed"
    n = run["settings"]["evolution"]["families"]
    wait_until(lambda: page.evaluate(INSTANCES_JS, "/lab/box") == n * SMALL_SEGMENTS, 30, what="the batched mesh")
    labels = wait_until(lambda: [t for t in page.evaluate(LABELS_JS) if t.startswith("#")], 20, what="labels")
    assert len(labels) == n and sum(t.endswith(" ★") for t in labels) == 1  # short: "#3 4.81", the elite ★
    dismiss_notifications(page)
    stats = wait_until(lambda: _rendered(page), 30, 0.5, "a non-blank canvas")
    assert stats["distinct"] > 40, stats
    assert not page.errors, page.errors


@browser
def test_graphs_hold_every_completed_generation(lab, page):
    run = lab.wait_idle()
    gens = lab.generations(run["id"])
    open_tab(page, "Graphs")
    fit = wait_until(lambda: (lambda c: c if c and len(c["data"][0]) == len(gens) else None)(
        chart(page, "best of the generation")), 20, what=f"the fitness chart to hold {len(gens)} generations")
    assert fit["data"][0] == [g["generation"] for g in gens]
    best = fit["data"][fit["series"].index("best of the generation")]
    so_far = fit["data"][fit["series"].index("best so far")]
    assert so_far == pytest.approx([max(g["best"] for g in gens[:k + 1]) for k in range(len(gens))])
    mean = fit["data"][fit["series"].index("mean")]
    null = fit["data"][fit["series"].index("null-AI")]
    assert best == pytest.approx([g["best"] for g in gens])
    assert mean == pytest.approx([g["mean"] for g in gens])
    assert null == pytest.approx([run["null_fitness"]] * len(gens))
    for label, key in (("dropped", "dropped"), ("rejected", "rejected"), ("learned by mimicking",
                                                                          "learned_by_mimicking"),
                       ("seconds", "seconds")):
        c = chart(page, label)
        assert c is not None, label
        assert c["data"][c["series"].index(label)] == pytest.approx([g[key] for g in gens]), label


@browser
def test_click_an_individual_and_favour_it(lab, page):
    run = lab.wait_idle()
    g = run["generation"] - 1
    k = 1
    open_tab(page, "Selection")
    shown = page.get_by_text(re.compile(rf"selected: #{k} of generation {g}\b"))

    def click_base_segment():
        pos = page.evaluate(PROJECT_JS, ["/lab/box", k * SMALL_SEGMENTS])  # tree order: the base comes first
        assert pos is not None and 0 < pos["x"] < PANEL_LEFT and 0 < pos["y"] < VIEWPORT["height"], pos
        page.mouse.click(pos["x"], pos["y"])
        try:
            shown.first.wait_for(timeout=scaled(1.5) * 1000)
            return True
        except Exception:
            return False

    wait_until(click_base_segment, 30, 0.2, f"a click to select individual #{k}")
    click_button(page, "favour")

    def stored():
        ind = lab.get(f"/api/runs/{run['id']}/generations/{g}/individuals")[k]
        return ind if ind["mark"] == "favour" and "favour" in ind["actions"] else None

    wait_until(stored, 15, what="the favour mark in the API")
    favoured = list(MARK_COLORS["favour"])  # favoured, in its own colour, and outlined: it is selected
    wait_until(lambda: page.evaluate(COLOR_JS, ["/lab/box", k * SMALL_SEGMENTS]) == favoured, 10,
               what="the favoured colour in the scene")
    wait_until(lambda: outlined(page, k), 10,
               what=f"the selection's outline around body {k}")
    page.get_by_text(f"generation {g}, #{k}: favour").first.wait_for(timeout=scaled(10) * 1000)  # the history


@browser
def test_broken_body_shows_line_and_column_while_the_run_advances(lab, page):
    from sim.errors import BodyFileError
    from sim.parser import parse_body

    run = lab.wait_idle()
    if run["status"] == "finished":  # keep something to advance
        lab.post("/api/run/restart")
        run = wait_until(lambda: (lambda r: r if r["id"] != run["id"] else None)(lab.run()), 60, what="a new run")
        lab.post("/api/run/pause")
        run = lab.wait_idle()
    before = len(lab.generations(run["id"]))
    original = lab.get("/api/body")["text"]
    broken = original.replace("segmentDimension 0.6, 2.0, 0.6", "segmentDimension 0.6, x, 0.6", 1)
    assert broken != original
    with pytest.raises(BodyFileError) as err:
        parse_body(broken, "small.body")
    expected = f"{err.value.line}:{err.value.column}: {err.value.message}"

    open_tab(page, "Body")
    _body_text(page, broken)
    click_button(page, "validate")
    page.get_by_text(expected).first.wait_for(timeout=scaled(10) * 1000)

    lab.post("/api/run/resume")
    wait_until(lambda: len(lab.generations(run["id"])) > before, 60, what="the run to advance")
    now = lab.run()
    assert now["id"] == run["id"] and lab.get("/api/body")["text"] == original
    acts = lab.get(f"/api/runs/{run['id']}/actions")
    assert all(a["applied_generation"] is not None for a in acts if a["generation"] < before)
    lab.post("/api/run/pause")
    lab.wait_idle()


@browser
def test_upload_loads_a_body_file_into_the_editor(lab, page):
    from sim.errors import BodyFileError
    from sim.parser import parse_body

    text = lab.get("/api/body")["text"].replace("jointType      1", "jointType      7", 1)
    with pytest.raises(BodyFileError) as err:
        parse_body(text, "hopper.body")
    open_tab(page, "Body")
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "hopper.body", "mimeType": "text/plain", "buffer": text.encode()}])
    page.get_by_text(f"{err.value.line}:{err.value.column}: {err.value.message}").first.wait_for(timeout=scaled(10) * 1000)
    assert field(page, "body file").input_value() == text
    assert field(page, "body name", "input").input_value() == "hopper"


@browser
def test_valid_edit_restarts_with_the_new_body(lab, page):
    old = lab.run()["id"]
    original = lab.get("/api/body")["text"]
    edited = original.replace("segmentDimension 1.5, 1.6, 1.0", "segmentDimension 1.5, 1.2, 1.0", 1)
    assert edited != original
    open_tab(page, "Body")
    _body_text(page, edited)
    click_button(page, "apply & restart")
    new = wait_until(lambda: (lambda r: r if r["id"] != old else None)(lab.run()), 60, what="the restarted run")
    assert new["parent_run"] == old
    assert lab.get("/api/body")["text"] == edited
    assert old in [r["id"] for r in lab.get("/api/runs")]
    page.get_by_text(f"applied: run {new['id']}").first.wait_for(timeout=scaled(10) * 1000)


@browser
def test_showcase_and_preview_replace_the_view_and_come_back(lab, page):
    run = lab.run()
    wait_until(lambda: lab.generations(run["id"]), 60, what="a generation of the new run")
    open_tab(page, "Showcase")
    click_button(page, "show elite")
    labels = wait_until(lambda: (lambda t: t if any(x.startswith("null-AI (motors off)") for x in t) else None)(
        page.evaluate(LABELS_JS)), 30, what="the showcase")
    assert any(x.startswith("elite #") for x in labels) and any(x.startswith("elite t = 0.0 s") for x in labels)
    click_button(page, "back to the population")
    wait_until(lambda: any(t.startswith("#0 ") for t in page.evaluate(LABELS_JS)), 20, what="the population")

    open_tab(page, "Body")
    click_button(page, "preview")
    wait_until(lambda: any(t.startswith("edited: ") for t in page.evaluate(LABELS_JS)), 30, what="the preview")
    wait_until(lambda: page.evaluate(INSTANCES_JS, "/lab/box") == 2 * SMALL_SEGMENTS, 10,
               what="the edited body next to the current one")  # (labels and boxes are separate messages)
    click_button(page, "back to the population")
    wait_until(lambda: any(t.startswith("#0 ") for t in page.evaluate(LABELS_JS)), 20, what="the population")


@browser
def test_a_segment_slider_rewrites_the_text_and_the_preview_follows(lab, page):
    """Body tab → segment sizes: four steps of the length slider (keyboard, 5 mm each) make
    the first segment 2 cm longer in the editor's text, its joints moved with it
    (sim/body_edit.py), and the preview shows the edited body."""
    from sim.body_edit import resize_segment, segment_dims
    from sim.parser import parse_body
    from sim.settings import PhysicsSettings

    open_tab(page, "Body")
    before = field(page, "body file").input_value()
    first = next(iter(segment_dims(before)))
    old = segment_dims(before)[first]
    unit = PhysicsSettings().unit_length
    row = page.locator("div.mantine-Flex-root").filter(has=page.locator("label:text-is('length (y, m)')"))
    thumb = row.get_by_role("slider").first
    thumb.focus()
    for _ in range(4):
        page.keyboard.press("ArrowRight")

    def grown():
        text = field(page, "body file").input_value()
        dims = segment_dims(text)[first]
        return (text, dims) if dims[1] > old[1] + 0.015 / (2 * unit) else None  # at least three steps arrived

    text, dims = wait_until(grown, 30, what="the text rewritten by the slider")
    assert dims[0] == old[0] and dims[2] == old[2] and dims[1] <= old[1] + 0.0251 / (2 * unit)
    # the position and the child joints moved with it, as resize_segment moves them
    got, ref = (parse_body(t, "small") for t in (text, resize_segment(before, first, dims)))
    for a, b in zip(got.segments + got.joints, ref.segments + ref.joints):
        assert a.position == pytest.approx(b.position, abs=2e-4)
    wait_until(lambda: any(t.startswith("edited: ") for t in page.evaluate(LABELS_JS)), 30, what="the preview")
    click_button(page, "back to the population")


@browser
def test_humanoid_screenshot_for_the_readme(lab, page, tmp_path):
    old = lab.run()["id"]
    text = (REPO / "bodies" / "humanoid.body").read_text()
    lab.put("/api/body", {"name": "humanoid", "text": text})
    run = wait_until(lambda: (lambda r: r if r["id"] != old and r["generation"] >= 2 else None)(lab.run()), 120,
                     0.5, "two humanoid generations")
    lab.post("/api/run/pause")
    run = lab.wait_idle()
    n = run["settings"]["evolution"]["families"]
    wait_until(lambda: page.evaluate(INSTANCES_JS, "/lab/box") == n * HUMANOID_SEGMENTS, 30, what="humanoids")
    open_tab(page, "Graphs")
    wait_until(lambda: (lambda c: c and len(c["data"][0]) == len(lab.generations(run["id"])))(
        chart(page, "best of the generation")), 20, what="the graphs")
    dismiss_notifications(page)
    stats = wait_until(lambda: _rendered(page), 30, 0.5, "the humanoids on the canvas")
    assert stats["distinct"] > 40
    out = tmp_path / "lab.png"
    page.screenshot(path=str(out))
    saved = region_stats(out.read_bytes(), (0, 60, PANEL_LEFT, VIEWPORT["height"]))
    assert saved["size"] == (VIEWPORT["width"], VIEWPORT["height"])  # the whole page, as a PNG
    assert saved["distinct"] > 40 and saved["non_background"] > 0.01, saved  # the humanoids are in it

    # the comparison (Fig. 25): tick two runs in the Runs tab
    runs = sorted(r["id"] for r in lab.get("/api/runs"))
    runs_in = lambda c: sorted(int(x.split()[1]) for x in c["series"][1:]) if c else None  # noqa: E731
    open_tab(page, "Runs")
    for rid in (runs[0], run["id"]):
        page.get_by_label(f"compare run {rid}", exact=True).check()
    c = wait_until(lambda: (lambda c: c if runs_in(c) == [runs[0], run["id"]] else None)(
        chart(page, f"run {run['id']} (humanoid, sin)")), 20, 0.3, "the two ticked runs compared")
    best = [g["best"] for g in lab.generations(run["id"])]
    assert c["data"][c["series"].index(f"run {run['id']} (humanoid, sin)")][:len(best)] == pytest.approx(best)


# ---- in process, no browser: the token gate and the shapes of a non-humanoid body -----------------
def _view(tmp_path, body: str, token: str | None = None):
    import viser

    from app.lab import Lab, LabOptions
    from app.runs.store import Store
    from app.viewer.view import LabView
    from browser_support import free_port
    from support import FakeClient

    text = (REPO / "bodies" / f"{body}.body").read_text()
    store = Store(tmp_path)
    lab = Lab(store, LabOptions(body_name=body, body_text=text, preset="smoke"))
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    hub = LabView(server, lab, token=token)
    return lab, server, hub, hub.connect(FakeClient(server)), store


def test_token_gates_state_changing_controls(tmp_path):
    from types import SimpleNamespace

    lab, server, hub, view, store = _view(tmp_path, "small", token="s3cret")
    try:
        called = []
        control = view.gui.control(lambda e: called.append(e.client_id) or "done")
        control(SimpleNamespace(client_id=7, client=None))
        assert called == [] and not view.allowed()
        view._token_field = SimpleNamespace(value="wrong")
        control(SimpleNamespace(client_id=7, client=None))
        assert called == []
        view._token_field = SimpleNamespace(value="s3cret")
        control(SimpleNamespace(client_id=7, client=None))
        assert called == [7] and view.gui.message.content == "done"
    finally:
        lab.shutdown()
        hub.close()
        server.stop()
        store.close()


def test_quadruped_population_uses_sphere_and_capsule_meshes(tmp_path):
    import numpy as np

    from app.lab import GenerationCompleted, GenerationStats, LiveGeneration
    from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
    from evolution.individual import Individual
    from sim.settings import PhysicsSettings

    lab, server, hub, view, store = _view(tmp_path, "quadruped")
    try:
        ev = EpisodeEvaluator(EvalContext((REPO / "bodies" / "quadruped.body").read_text(), "quadruped",
                                          physics=PhysicsSettings(episode_steps=60)))
        rng = np.random.default_rng(1)
        evals = [ev.attach_frames(ev.evaluate(rng.standard_normal(ev.genome_length))) for _ in range(3)]
        heads = tuple(Individual(np.zeros(1), e) for e in evals)
        stats = GenerationStats(generation=0, best=evals[2].fitness, mean=0.0, median=0.0, dropped=0.0,
                                rejected=0.0, learned_by_mimicking=0.0, evaluations=3, seconds=0.0, elite_index=2)
        live = LiveGeneration(1, 0, heads, stats, ev.body, (None, "favour", None))
        hub._on_event(GenerationCompleted(live))
        tab = view.stage.tableau
        assert tab.kind == "population" and len(tab.frames) == 3
        keys = {g.key for g, _ in view.stage._meshes}
        assert "box" in keys and "sphere" in keys and any(k.startswith("capsule") for k in keys)
        assert view.stage.instances == 3 * len(ev.body.segments)
        assert view.stage.loop_seconds == pytest.approx(max(len(e.frames) for e in evals) * evals[0].frame_dt)
        texts = [t for t, _ in tab.labels]
        assert texts[2].endswith(" ★") and tuple(tab.colors[1]) == MARK_COLORS["favour"]
        before = tuple(tab.colors[0])
        view._on_pick(0)
        mesh = view.stage._meshes[0][1]
        assert view.selected == 0 and tuple(mesh.batched_colors[0]) == before and view.stage.halo_track == 0
        for (g, h), (_, outline) in zip(view.stage._meshes, view.stage._halo):  # it replays with body 0
            np.testing.assert_array_equal(outline.batched_positions, h.batched_positions[:len(g.segments)])
        assert tuple(tab.colors[0]) == before  # the shared tableau is not changed by one viewer's selection
    finally:
        lab.shutdown()
        hub.close()
        server.stop()
        store.close()


def test_the_colours_cover_every_outcome_and_mark():
    from app.viewer.gui.selection_tab import MARK_BUTTONS
    from app.viewer.style import MARK_COLORS, MARK_WORDS, OUTCOME_COLORS
    from evolution.strategies.marks import ACTIONS, MARKS
    from evolution.evaluation.fitness import Outcome

    assert set(OUTCOME_COLORS) == {o.value for o in Outcome}
    assert set(MARK_COLORS) == set(MARK_WORDS) == set(MARKS)
    assert [action for _, action, _, _ in MARK_BUTTONS] == list(ACTIONS)
