"""Framing in a real browser: a real ``evolab serve`` with twelve humanoids
(the ``interactive`` preset: 12 families), Debian's headless Chromium at 1280×800. The
page's own camera (three.js: position, view direction, fov, aspect; in viser's z-up world)
and the bodies' boxes as drawn (every instance's position, orientation and size) are read
from the page and projected here with a pinhole: every body stays inside the canvas left
of the GUI panel, each is at least 1/6 of the canvas tall as it stands at the loop's start
(its rest pose at its place in the layout, which the page is checked to show), and no two
labels overlap."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from browser_support import (HUMANOID_SEGMENTS as SEGMENTS, screenshot, settle, PANEL_LEFT, REPO, VIEWPORT, chromium, dismiss_notifications,
                             LabServer, open_lab, scaled, wait_until)
from support import box_corners

pytestmark = pytest.mark.browser

N = 12

CAMERA_JS = """() => {
  // the page's camera in viser's world (the scene root maps z-up into three's y-up)
  const m = window.__viserMutable, cam = m.camera;
  if (!cam) return null;
  const tree = window.__viserSceneTree.getState();
  const w = tree[''].wxyz;
  const Q = cam.quaternion.constructor, V = cam.position.constructor;
  const inv = new Q(w[1], w[2], w[3], w[0]).invert();
  cam.updateMatrixWorld();
  const dir = new V(); cam.getWorldDirection(dir);
  const up = new V(0, 1, 0).applyQuaternion(cam.quaternion);
  const r = m.canvas.getBoundingClientRect();
  return {position: cam.position.clone().applyQuaternion(inv).toArray(),
          direction: dir.applyQuaternion(inv).toArray(), up: up.applyQuaternion(inv).toArray(),
          fov: cam.fov, aspect: cam.aspect, canvas: [r.left, r.top, r.width, r.height]};
}"""

PROBE_JS = """(p) => {
  // three.js' own projection of one viser-world point, to check the pinhole below
  const m = window.__viserMutable, cam = m.camera;
  const w = window.__viserSceneTree.getState()[''].wxyz;
  const v = new cam.position.constructor(p[0], p[1], p[2]);
  v.applyQuaternion(new cam.quaternion.constructor(w[1], w[2], w[3], w[0]));
  cam.updateMatrixWorld();
  v.project(cam);
  const r = m.canvas.getBoundingClientRect();
  return [(v.x + 1) / 2 * r.width, (1 - v.y) / 2 * r.height];
}"""

BOXES_JS = """() => {
  const node = window.__viserSceneTree.getState()['/lab/box'];
  if (!node || !node.message) return null;
  const f32 = (P) => Array.from(P instanceof Float32Array ? P : new Float32Array(P.buffer, P.byteOffset, P.byteLength / 4));
  const pr = node.message.props;
  return {positions: f32(pr.batched_positions), wxyzs: f32(pr.batched_wxyzs),
          scales: pr.batched_scales ? f32(pr.batched_scales) : null};
}"""

SNAPSHOTS_JS = """async (ms) => {
  // what the page draws, every 40 ms for `ms`: the boxes' positions and orientations
  const f32 = (P) => Array.from(P instanceof Float32Array ? P : new Float32Array(P.buffer, P.byteOffset, P.byteLength / 4));
  const out = [];
  const t0 = performance.now();
  while (performance.now() - t0 < ms) {
    const node = window.__viserSceneTree.getState()['/lab/box'];
    const pr = node && node.message && node.message.props;
    if (pr) {
      out.push({positions: f32(pr.batched_positions), wxyzs: f32(pr.batched_wxyzs)});
    }
    await new Promise((r) => setTimeout(r, 40));
  }
  return out;
}"""

LABELS_JS = """() => {
  const tree = window.__viserSceneTree.getState();
  return Object.keys(tree).filter(k => k.startsWith('/lab/labels/') && tree[k].message).map(k => ({
    text: tree[k].message.props.text,
    position: (window.__viserMutable.nodePoseData[k] || {}).position || null}));
}"""


def pinhole(points, cam):
    """(N, 2) CSS px on the canvas of world points, from the camera's position, view
    direction, vertical fov (degrees, three.js) and aspect."""
    p = np.asarray(cam["position"], float)
    f = np.asarray(cam["direction"], float)
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(cam["up"], float))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    q = np.asarray(points, float).reshape(-1, 3) - p
    z = q @ f
    assert (z > 0).all()
    width, height = cam["canvas"][2], cam["canvas"][3]
    focal = height / 2 / math.tan(math.radians(cam["fov"]) / 2)
    return np.stack([width / 2 + focal * (q @ r) / z, height / 2 - focal * (q @ u) / z], axis=1)


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with LabServer(tmp_path_factory.mktemp("frame"), body="humanoid", preset="interactive",
                   extra=("--workers", "2")) as srv:
        srv.wait_healthy()
        wait_until(lambda: (lambda r: r if r["generation"] >= 1 else None)(srv.run()), 240, 0.5,
                   "generation 0 of twelve humanoids")
        srv.post("/api/run/pause")
        yield srv


@pytest.fixture(scope="module")
def page(lab):
    with chromium() as browser:
        yield open_lab(browser, lab.viser_url)


def test_twelve_humanoids_fill_the_canvas_and_their_labels_stay_apart(lab, page):
    from app.viewer import tableaux
    from sim.parser import parse_body
    from sim.settings import PhysicsSettings
    from sim.world import segment_geometry

    run = lab.run()
    assert run["settings"]["evolution"]["families"] == N
    wait_until(lambda: (lambda d: d and len(d["positions"]) == 3 * N * SEGMENTS)(page.evaluate(BOXES_JS)), 60, 0.2,
               "twelve humanoids on the stage")
    dismiss_notifications(page)
    body = parse_body((REPO / "bodies" / "humanoid.body").read_text(), "humanoid")
    geometry = segment_geometry(body, PhysicsSettings())
    assert all(kind.name == "CUBOID" for kind, _ in geometry) and len(geometry) == SEGMENTS
    sizes = np.array([np.asarray(s, float) for _, s in geometry])

    # the layout is a pure function of the body and the count: rebuilt here, with the camera
    # the lab points at it; the page's camera gets there (a slow machine renders a few frames
    # a second, so the move shows some frames after the boxes)
    from types import SimpleNamespace

    rest = tableaux.rest_pose(body, PhysicsSettings())
    heads = [SimpleNamespace(evaluation=None, fitness=0.0) for _ in range(N)]
    layout = tableaux.population(SimpleNamespace(body=body, heads=heads, run_id=0, generation=0, elite_index=0,
                                                 marks=[None] * N), PhysicsSettings())
    want_pos, want_look = (np.asarray(v, float) for v in tableaux.camera_for(layout))
    want_dir = (want_look - want_pos) / np.linalg.norm(want_look - want_pos)
    seen = []

    def framed():
        c = page.evaluate(CAMERA_JS)
        seen[:] = [c]
        ok = c and np.abs(np.asarray(c["position"]) - want_pos).max() < 0.02 \
            and np.abs(np.asarray(c["direction"]) - want_dir).max() < 0.002
        return c if ok else None

    try:
        cam = wait_until(framed, 60, 0.2, "the page's camera where the lab frames twelve humanoids")
    except AssertionError as e:
        raise AssertionError(f"{e}: the page's camera {seen}, the lab's {want_pos.tolist()} looking {want_dir.tolist()}")
    assert cam["canvas"][2:] == [VIEWPORT["width"], VIEWPORT["height"]]
    assert cam["aspect"] == pytest.approx(1.6) and cam["fov"] == pytest.approx(75.0)
    probe = np.array([0.3, -0.7, 1.1])  # this file's pinhole is three.js' projection
    assert pinhole(probe, cam)[0] == pytest.approx(page.evaluate(PROBE_JS, probe.tolist()), abs=0.5)

    # what the page draws, every 40 ms for 7 s: each body stands where the lab's layout puts
    # it, and is inside the free canvas all along
    start = rest[:, :3][None, :, :] + layout.offsets[:, None, :]  # (N, S, 3): every body at the loop's start
    nearest = np.full(N, np.inf)
    checked = 0
    deadline = time.monotonic() + scaled(120)
    # a loaded machine may lag a loop, and its page may run its timers a few times a second:
    # the draws are gathered until there are enough of them, not counted per 7 s
    while (nearest.max() >= 0.15 or checked <= 20) and time.monotonic() < deadline:
        snaps = page.evaluate(SNAPSHOTS_JS, 7000)
        checked += len(snaps)
        for data in snaps:
            pos = np.array(data["positions"]).reshape(N, SEGMENTS, 3)
            nearest = np.minimum(nearest, np.median(np.linalg.norm(pos - start, axis=2), axis=1))
            px = pinhole(box_corners(data["positions"], data["wxyzs"], sizes).reshape(-1, 3), cam)
            assert px[:, 0].min() >= 0 and px[:, 0].max() <= PANEL_LEFT, (px[:, 0].min(), px[:, 0].max())
            assert px[:, 1].min() >= 0 and px[:, 1].max() <= VIEWPORT["height"]
    assert checked > 20, f"only {checked} draws read in {scaled(120):.0f} s"
    # body i was seen at place i (the places are >= 0.8 m apart) in nearly its rest pose (arms swing)
    assert nearest.max() < 0.15, nearest
    # each body as it stands at the loop's start (its rest pose, as DART builds it), projected
    standing = {"positions": start.ravel().tolist(), "wxyzs": np.tile(rest[:, 3:], (N, 1)).ravel().tolist()}
    y = pinhole(box_corners(standing["positions"], standing["wxyzs"], sizes).reshape(-1, 3), cam)[:, 1].reshape(N, SEGMENTS * 8)
    tallest = y.max(axis=1) - y.min(axis=1)
    print(f"projected heights (px, canvas {VIEWPORT['height']} px tall): {np.round(tallest).astype(int).tolist()}")
    assert tallest.min() >= VIEWPORT["height"] / 6, tallest

    labels = page.evaluate(LABELS_JS)
    assert len(labels) == N and all(lb["position"] is not None for lb in labels)
    assert len({tuple(np.round(lb["position"], 3)) for lb in labels}) == N  # placed, not at the origin
    texts = [lb["text"] for lb in labels]
    assert all(t.startswith("#") and len(t) <= 10 for t in texts) and sum(t.endswith(" ★") for t in texts) == 1
    # the labels follow their bodies through the loop (two may meet when their bodies fall towards
    # each other): the layout keeps them apart where each stands at the loop's start
    anchors = pinhole(np.array([pos for _, pos in layout.labels], float), cam)
    em = 12 * tableaux.framing.LABEL_SCALE  # viser's screen-space em, CSS px
    rects = [(x - (0.66 * len(t) + 0.5) * em / 2, y - 1.6 * em, x + (0.66 * len(t) + 0.5) * em / 2, y)
             for t, (x, y) in zip(texts, anchors)]
    clash = [(a, b) for i, a in enumerate(rects) for b in rects[i + 1:]
             if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]]
    assert clash == []
    assert all(0 <= r[0] and r[2] <= PANEL_LEFT and 0 <= r[1] for r in rects)
    page.screenshot(path=str(lab.data / "frame.png"))


def test_docs_show_the_endpoint_list_with_no_internet(lab, page):
    """Swagger UI's assets come from this server (fastapi-offline): with every request
    that leaves 127.0.0.1 aborted, /docs still lists the endpoints."""
    ctx = page.context.browser.new_context(viewport=VIEWPORT)
    try:
        left: list[str] = []

        def only_local(route):
            if route.request.url.startswith(lab.api) or route.request.url.startswith("data:"):
                route.continue_()
            else:
                left.append(route.request.url)
                route.abort()

        docs = ctx.new_page()
        docs.route("**/*", only_local)
        docs.goto(lab.api + "/docs")
        docs.locator(".opblock-summary-path", has_text="/api/run").first.wait_for(timeout=scaled(30) * 1000)
        paths = set(docs.locator(".opblock-summary-path").all_inner_texts())
        api = lab.get("/openapi.json")["paths"]
        assert {p.replace("\u200b", "") for p in paths} == set(api), (paths, set(api))
        assert left == [], left  # nothing was fetched from elsewhere
    finally:
        ctx.close()


# ---- the showcase, the body editor, and the README's screenshots --------------------------------
def _labels(page):
    return [lb["text"] for lb in page.evaluate(LABELS_JS)]


def test_screenshot_of_the_lab(lab, page, tmp_path):
    from browser_support import open_tab

    wait_until(lambda: len([t for t in _labels(page) if t.startswith("#")]) == N, 30, what="the population")
    dismiss_notifications(page)
    open_tab(page, "Graphs")
    settle(page)
    screenshot(page, "lab-interactive.png", tmp_path)
    names = page.get_by_role("tab").all_inner_texts()
    if any(n.strip() == "Runs" for n in names):  # the run browser, where this branch has it
        open_tab(page, "Runs")
        settle(page)
        screenshot(page, "runs.png", tmp_path)


def test_the_showcase_covers_the_whole_episode_and_is_photographed(lab, page, tmp_path):
    from browser_support import click_button, open_tab

    run = lab.run()
    physics = run["settings"]["physics"]
    episode = physics["episode_steps"] * physics["control_dt"]
    open_tab(page, "Showcase")
    click_button(page, "show elite")
    labels = wait_until(lambda: (lambda t: t if any(x.startswith("null-AI (motors off)") for x in t) else None)(
        _labels(page)), 120, 0.5, "the showcase")
    elite = next(x for x in labels if x.startswith("elite #"))
    poses = int(episode / 0.8 + 1e-9) + 1  # 0, 0.8, ... to the episode's end
    drawn = wait_until(lambda: (lambda d: d and len(d["positions"]) // 3 // SEGMENTS)(page.evaluate(BOXES_JS)), 10,
                       what="the showcase's bodies")
    assert drawn == 2 + 2 * poses  # the two replays and both filmstrips over the whole episode
    gens = lab.generations(run["id"])
    ind = lab.get(f"/api/runs/{run['id']}/generations/0/individuals")[gens[0]["elite_index"]]
    stopped = ind["steps"] * physics["control_dt"] < episode - 1e-9
    assert ("evaluation stopped at" in elite) == stopped  # the stop is marked where there was one
    assert any(x.endswith(": after the stop") for x in labels) == (stopped and ind["steps"] * physics["control_dt"]
                                                                     < 0.8 * int(episode / 0.8 + 1e-9))
    dismiss_notifications(page)
    settle(page, 3.0)
    screenshot(page, "showcase.png", tmp_path)
    click_button(page, "back to the population")
    wait_until(lambda: any(t.startswith("#0 ") for t in _labels(page)), 20, what="the population")


def test_the_body_editor_shows_the_error_in_place_and_previews_beside_the_current_body(lab, page, tmp_path):
    from browser_support import click_button, field, open_tab
    from sim.errors import BodyFileError
    from sim.parser import parse_body

    original = lab.get("/api/body")["text"]
    broken = original.replace("segmentDimension", "segmentDimensoin", 7)
    broken = broken.replace("segmentDimensoin", "segmentDimension", 6)  # only the 7th is misspelt
    assert broken != original
    with pytest.raises(BodyFileError) as err:
        parse_body(broken, "humanoid")
    e = err.value
    open_tab(page, "Body")
    box = field(page, "body file")
    assert box.bounding_box()["height"] >= 300  # a tall editor, not viser's six rows
    box.fill(broken)
    page.get_by_text("not validated yet").first.wait_for(timeout=scaled(10) * 1000)
    click_button(page, "validate")
    page.get_by_text(f"{e.line}:{e.column}: {e.message}").first.wait_for(timeout=scaled(10) * 1000)
    code = page.locator("pre", has_text=f"^ {e.message}").first
    code.wait_for(timeout=scaled(10) * 1000)
    rows = code.inner_text().splitlines()
    marked = [r for r in rows if r.startswith(">")]
    assert len(marked) == 1 and marked[0].split("|")[0].strip() == f"> {e.line}"
    assert marked[0].split("|", 1)[1].strip() == broken.split("\n")[e.line - 1].strip()
    dismiss_notifications(page)
    code.scroll_into_view_if_needed()
    settle(page, 0.5)
    screenshot(page, "body-error.png", tmp_path)

    box.fill(original.replace("segmentDimension 1.0, 1.0, 1.0", "segmentDimension 1.4, 1.4, 1.4", 1))
    page.get_by_text("not validated yet").first.wait_for(timeout=scaled(10) * 1000)
    click_button(page, "preview")
    wait_until(lambda: (lambda t: any(x.startswith("current: humanoid") for x in t)
                        and any(x.startswith("edited: humanoid") for x in t))(_labels(page)), 60,
               what="the edited body next to the current one")
    assert lab.get("/api/body")["text"] == original  # a preview changes nothing
    click_button(page, "back to the population")
    box.fill(original)
