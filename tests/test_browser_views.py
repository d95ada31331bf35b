"""The viewer's per-tab views and the selection list end to end: a real ``evolab serve`` (smoke preset, small body) and
two browser tabs (Debian's headless Chromium through Playwright). A row of the list of
individuals selects its body, a click on a body on the canvas selects its row and a click
on empty ground deselects; a preview in tab A leaves tab B's scene as it was; the
"applies when generation N is bred" of a favour is the ``applied_generation`` the API
reports once it is bred; *breed from picks* without a pick says so and changes nothing;
marks are idempotent through the API; *download elite replay* is one click."""

from __future__ import annotations

import re
import zipfile

import pytest

from browser_support import (COLOR_JS, HALO_JS, INSTANCES_JS, LABELS_JS, PANEL_LEFT, PROJECT_JS, SMALL_SEGMENTS,
                             VIEWPORT, chromium, click_button, open_lab, open_tab, outlined, scaled, serve_small,
                             wait_until)

pytestmark = pytest.mark.browser


ROW_COLOR_JS = """(prefix) => {
  const b = [...document.querySelectorAll('button')].find(x => x.innerText.trim().startsWith(prefix));
  return b ? getComputedStyle(b).backgroundColor : null;
}"""


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with serve_small(tmp_path_factory.mktemp("views"), "--paused") as srv:
        yield srv


@pytest.fixture(scope="module")
def browser(lab):
    with chromium() as b:
        yield b


def _open(browser, lab):
    return open_lab(browser, lab.viser_url, timeout_ms=90_000)  # generous: the machine may be busy


@pytest.fixture(scope="module")
def page(browser, lab):
    return _open(browser, lab)


@pytest.fixture(scope="module")
def other(browser, lab):
    return _open(browser, lab)


def _population(page, n: int) -> None:
    wait_until(lambda: page.evaluate(INSTANCES_JS, "/lab/box") == n * SMALL_SEGMENTS, 30, what="the population")


def _row(page, i: int):
    return page.get_by_role("button", name=re.compile(rf"^#{i} · family {i} · ")).first


def _selected_text(page, i: int, g: int):
    return page.get_by_text(re.compile(rf"selected: #{i} of generation {g}\b")).first


def test_a_row_selects_the_body_and_a_body_selects_the_row(lab, page):
    run = lab.wait_idle()
    g = run["generation"] - 1
    n = run["settings"]["evolution"]["families"]
    _population(page, n)
    open_tab(page, "Selection")
    color = lambda i: page.evaluate(COLOR_JS, ["/lab/box", i * SMALL_SEGMENTS])  # noqa: E731
    plain_body = [color(i) for i in range(n)]
    _row(page, 2).click()
    _selected_text(page, 2, g).wait_for(timeout=scaled(10) * 1000)
    wait_until(lambda: outlined(page, 2), 10,
               what="body 2 outlined as selected")
    assert color(2) == plain_body[2]  # in its own colour
    plain = page.evaluate(ROW_COLOR_JS, "#0 · family 0 ")
    wait_until(lambda: page.evaluate(ROW_COLOR_JS, "#2 · family 2 ") != plain, 10,
               what="the selected row in its colour")

    k = 1

    def click_body():  # a real click on the canvas, at body k's base segment as the page's camera projects it
        pos = page.evaluate(PROJECT_JS, ["/lab/box", k * SMALL_SEGMENTS])
        assert pos is not None and 0 < pos["x"] < PANEL_LEFT and 0 < pos["y"] < VIEWPORT["height"], pos
        page.mouse.click(pos["x"], pos["y"])
        try:
            _selected_text(page, k, g).wait_for(timeout=scaled(1.5) * 1000)
            return True
        except Exception:
            return False

    wait_until(click_body, 30, 0.2, f"a canvas click to select #{k}")
    wait_until(lambda: outlined(page, k), 10, what=f"body {k} outlined")
    wait_until(lambda: page.evaluate(ROW_COLOR_JS, f"#{k} · family {k} ") != page.evaluate(
        ROW_COLOR_JS, "#0 · family 0 "), 10, what=f"row {k} coloured")
    wait_until(lambda: page.evaluate(ROW_COLOR_JS, "#2 · family 2 ") == plain, 10, what="the old row plain again")

    def click_ground():  # empty ground in front of the bodies (the bottom of the canvas)
        page.mouse.click(420, VIEWPORT["height"] - 80)
        try:
            page.get_by_text("nothing selected: click a body").first.wait_for(timeout=scaled(1.5) * 1000)
            return True
        except Exception:
            return False

    wait_until(click_ground, 20, 0.2, "a click on empty space to deselect")
    wait_until(lambda: page.evaluate(HALO_JS, ["/lab/box", 0]) is None, 10, what="no body outlined")
    assert [color(i) for i in range(n)] == plain_body
    assert not page.errors, page.errors


def test_a_preview_in_one_tab_leaves_the_other_tabs_scene_unchanged(lab, page, other):
    run = lab.wait_idle()
    n = run["settings"]["evolution"]["families"]
    _population(page, n)
    _population(other, n)
    before = sorted(other.evaluate(LABELS_JS))
    assert any(t.startswith("#0 ") for t in before)
    open_tab(page, "Body")
    click_button(page, "preview")
    wait_until(lambda: any(t.startswith("edited: ") for t in page.evaluate(LABELS_JS)), 60, what="A's preview")
    wait_until(lambda: page.evaluate(INSTANCES_JS, "/lab/box") == 2 * SMALL_SEGMENTS, 10,
               what="A's edited body next to the current one")
    assert other.evaluate(INSTANCES_JS, "/lab/box") == n * SMALL_SEGMENTS
    assert sorted(other.evaluate(LABELS_JS)) == before
    click_button(page, "back to the population")
    _population(page, n)


def test_applies_when_generation_n_is_bred_is_what_the_api_applies(lab, page):
    run = lab.wait_idle()
    g = run["generation"] - 1
    open_tab(page, "Selection")
    _row(page, 3).click()
    _selected_text(page, 3, g).wait_for(timeout=scaled(10) * 1000)
    click_button(page, "favour")
    said = page.get_by_text(re.compile(rf"favoured #3 of generation {g}; applies when generation \d+ is bred")).first
    said.wait_for(timeout=scaled(10) * 1000)
    n = int(re.search(r"applies when generation (\d+) is bred", said.inner_text())[1])
    acts = [a for a in lab.get(f"/api/runs/{run['id']}/actions") if a["index"] == 3 and a["generation"] == g]
    assert len(acts) == 1 and acts[0]["applied_generation"] is None
    while lab.run()["generation"] <= n:  # breed up to generation n
        done = lab.run()["generation"]
        lab.post("/api/run/step")
        wait_until(lambda: lab.run()["generation"] > done, 60, what=f"generation {done}")
        lab.wait_idle()
    act = next(a for a in lab.get(f"/api/runs/{run['id']}/actions") if a["id"] == acts[0]["id"])
    assert act["applied_generation"] == n


def test_breed_from_picks_without_picks_says_so_and_changes_nothing(lab, page):
    lab.wait_idle()
    lab.post("/api/run/mode", {"mode": "aesthetic"})
    try:
        before = lab.run()
        open_tab(page, "Selection")
        click_button(page, "breed from picks")
        page.get_by_text("pick at least one individual first").first.wait_for(timeout=scaled(10) * 1000)
        page.wait_for_timeout(scaled(1) * 1000)  # the runner polls every 0.5 s: a step would have started by now
        after = lab.run()
        assert {k: after[k] for k in ("id", "status", "paused", "generation", "in_flight", "pausing_after")} == \
            {k: before[k] for k in ("id", "status", "paused", "generation", "in_flight", "pausing_after")}
        assert len(lab.generations(before["id"])) == before["generation"]
    finally:
        lab.post("/api/run/mode", {"mode": "fitness"})


def test_marks_are_idempotent_through_the_api(lab):
    run = lab.wait_idle()
    g = run["generation"] - 1
    body = {"generation": g, "index": 0, "action": "veto"}
    first, again = lab.post("/api/selection", body), lab.post("/api/selection", body)
    assert first["recorded"] and not again["recorded"] and again["action_id"] == first["action_id"]
    vetoes = [a for a in lab.get(f"/api/runs/{run['id']}/actions") if (a["generation"], a["index"], a["action"])
              == (g, 0, "veto")]
    assert len(vetoes) == 1
    assert first["applies_at"] == run["generation"]  # nothing in flight: the next generation takes it


def test_download_elite_replay_is_one_click(lab, page):
    """*download elite replay* saves the zip at once: the click alone starts the browser's
    download (no link in a notification to click again), and the file is the playable replay."""
    open_tab(page, "Tree")
    with page.expect_download(timeout=scaled(120) * 1000) as got:
        click_button(page, "download elite replay")
    d = got.value
    run = lab.run()["id"]
    assert d.suggested_filename == f"evolab-run{run}-gen0-elite.zip"
    names = zipfile.ZipFile(d.path()).namelist()
    assert "index.html" in names and any(n.endswith(".viser") for n in names), names


def test_the_camera_follows_new_generations_until_the_viewer_moves_it(browser, page, other, tmp_path):
    """In process (the hub's client views are read directly): our own camera moves are not
    taken for the user's; a drag on the canvas is; then a new generation leaves the camera
    where the user put it, and *back to the population* frames it again. (The last test of
    the file: it closes the other tabs first, software WebGL shares one GPU process.)"""
    import numpy as np
    import viser

    from app.lab import Lab, LabOptions
    from app.runs.store import Store
    from app.viewer import tableaux
    from app.viewer.view import LabView
    from browser_support import REPO, free_port

    text = (REPO / "bodies" / "small.body").read_text()
    store = Store(tmp_path)
    lab = Lab(store, LabOptions(body_name="small", body_text=text, preset="smoke", backend="serial",
                                start_paused=True))
    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    hub = LabView(server, lab)
    pg = None
    page.close()
    other.close()
    try:
        run_id = lab.start()

        def generation(n):
            lab.step()
            wait_until(lambda: len(store.generations(run_id)) == n + 1 and lab.snapshot().status in (
                "paused", "finished"), 60, what=f"generation {n}")
            lab.flush_events()

        generation(0)
        pg = open_lab(browser, f"http://127.0.0.1:{port}/", timeout_ms=90_000)
        cv = wait_until(lambda: next(iter(hub.clients.values()), None), 30, what="the tab's view")
        _population(pg, lab.snapshot().settings["evolution"]["families"])
        framed = tableaux.camera_for(hub.population)
        wait_until(lambda: np.allclose(cv.client.camera.position, framed[0], atol=0.02), 20,
                   what="the browser at our framing")
        pg.wait_for_timeout(scaled(1.5) * 1000)  # its reports of our move have come back
        assert not cv.camera_moved

        pg.mouse.move(300, 600)
        pg.mouse.down()
        pg.mouse.move(450, 560, steps=8)
        pg.mouse.up()
        wait_until(lambda: cv.camera_moved, 20, what="the drag to count as the user's move")

        def settled():  # the orbit controls glide on a little after the mouse is released
            a = np.array(cv.client.camera.position)
            pg.wait_for_timeout(scaled(0.7) * 1000)
            return np.allclose(a, cv.client.camera.position, atol=1e-3)

        wait_until(settled, 20, 0.0, "the camera to come to rest")
        where = np.array(cv.client.camera.position)
        generation(1)
        pg.wait_for_timeout(scaled(1) * 1000)
        assert np.allclose(cv.client.camera.position, where, atol=0.05)  # left where the user put it

        cv.back_to_population()  # what the button does (it shows only away from the population)
        framed = tableaux.camera_for(hub.population)
        wait_until(lambda: np.allclose(cv.client.camera.position, framed[0], atol=0.02), 20, what="framed again")
        assert not cv.camera_moved
    finally:
        if pg is not None:
            pg.close()
        lab.shutdown()
        hub.close()
        server.stop()
        store.close()
