"""The first minutes on a *live* run (docs/design.md §7, §8): a real ``evolab serve`` (smoke
preset, small body) breeding new generations while Debian's headless Chromium (Playwright)
uses the page — each test has a generation bred (``POST /api/run/step``, which goes on past
the preset's end) at the moment it checks that what the person holds survives it. The page says what is on
screen and what to do, with the colours' legend and the header in plain words, until *got
it*; the labels follow their bodies in every frame; a selection survives new generations
and a favour given to it lands on the individual selected; the generation bred after a pick
says so, with "your picks" and what followed; a row under the pointer is not replaced by
another individual's; one click on a moving body selects it; and the body editor's segment
sliders (length, mass) edit the text while generations arrive. Every wait is a condition
with a generous deadline (software WebGL on a loaded machine), none a fixed sleep."""

from __future__ import annotations

import re

import numpy as np
import pytest

from app.viewer.style import LEGEND_ITEMS
from browser_support import (INSTANCES_JS, LABELS_JS, SMALL_SEGMENTS, click_button, field, lab_page, open_tab, scaled,
                             serve_small, wait_until)

pytestmark = pytest.mark.browser

SLOW = 60  # s: a deadline for anything the page has to draw or the run has to breed

TRACKS_JS = """([n, s]) => {
  // Each label's text and position, and each track's horizontal centre (the mean of its
  // segments' positions in the batched mesh), read in one go from the page's scene.
  const tree = window.__viserSceneTree.getState();
  const node = tree['/lab/box'];
  if (!node || !node.message) return null;
  const P = node.message.props.batched_positions;
  const f = P instanceof Float32Array ? P : new Float32Array(P.buffer, P.byteOffset, P.byteLength / 4);
  if (f.length !== 3 * n * s) return null;
  const out = [];
  for (let i = 0; i < n; i++) {
    const l = tree['/lab/labels/' + i];
    if (!l || !l.message) return null;
    let x = 0, y = 0;
    for (let j = 0; j < s; j++) { x += f[3 * (i * s + j)]; y += f[3 * (i * s + j) + 1]; }
    const pose = (window.__viserMutable.nodePoseData || {})['/lab/labels/' + i];
    const p = pose && pose.position;
    if (!p) return null;
    out.push({text: l.message.props.text, label: [p[0], p[1]], centre: [x / s, y / s]});
  }
  return out;
}"""


UNDER_JS = """([name, track, s]) => {
  // A point (CSS px) where track `track` of the batched mesh `name` is the first thing the
  // pointer would hit as drawn now: the screen position of one of its segments (the three.js
  // instance matrices, what a click's raycast meets) where a ray from the camera meets that
  // segment before any other; null when every segment is hidden behind another body.
  const m = window.__viserMutable, obj = m.nodeRefFromName[name];
  const root = m.scene && m.scene.__r3f && m.scene.__r3f.root;
  if (!obj || !root) return null;
  const raycaster = root.getState().raycaster;
  let mesh = null;
  obj.traverse(o => { if (!mesh && o.isInstancedMesh2) mesh = o; });
  if (!mesh) return null;
  const cam = m.camera, r = m.canvas.getBoundingClientRect();
  cam.updateMatrixWorld();
  for (let j = 0; j < s; j++) {
    const M = mesh.getMatrixAt(track * s + j).clone().premultiply(mesh.matrixWorld);
    const v = cam.position.clone().setFromMatrixPosition(M).project(cam);
    const ndc = {x: v.x, y: v.y};
    raycaster.setFromCamera(ndc, cam);
    const hits = [];
    mesh.raycast(raycaster, hits);
    hits.sort((a, b) => a.distance - b.distance);
    if (hits.length && Math.floor(hits[0].instanceId / s) === track)
      return {x: r.left + (v.x + 1) / 2 * r.width, y: r.top + (1 - v.y) / 2 * r.height, segment: j};
  }
  return null;
}"""


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with serve_small(tmp_path_factory.mktemp("live"), "--paused") as srv:
        yield srv


@pytest.fixture(scope="module")
def page(lab):
    with lab_page(lab.viser_url) as pg:
        yield pg


def _shown(page) -> int:
    """The generation the Selection list shows (its heading: "generation G: N individuals …")."""
    text = page.get_by_text(re.compile(r"^generation \d+: \d+ individuals")).first.inner_text(timeout=scaled(SLOW) * 1000)
    return int(re.match(r"generation (\d+)", text).group(1))


def _next_generation_shown(page, after: int) -> int:
    return wait_until(lambda: (lambda g: g if g > after else None)(_shown(page)), SLOW,
                      what=f"a generation after {after} on the page")


def _turn_over(lab, page) -> int:
    """Breed one generation now and wait until the page shows it; its number."""
    g = _shown(page)
    lab.wait_idle(SLOW)
    lab.post("/api/run/step")
    return _next_generation_shown(page, g)


def _families(lab) -> int:
    return lab.run()["settings"]["evolution"]["families"]


def test_the_first_lines_say_what_is_on_screen_until_got_it(lab, page):
    for text in ("What you see:", "What you can do:", "fitness of a body that does nothing"):
        page.get_by_text(text).first.wait_for(timeout=scaled(SLOW) * 1000)
    for name, _ in LEGEND_ITEMS:  # the colours' legend, beside the canvas in every tab
        page.get_by_text(name).first.wait_for(timeout=scaled(SLOW) * 1000)
    open_tab(page, "Selection")
    _turn_over(lab, page)  # still there after a new generation
    page.get_by_text("What you see:").first.wait_for(timeout=scaled(10) * 1000)
    click_button(page, "got it")
    page.get_by_text("What you see:").first.wait_for(state="hidden", timeout=scaled(SLOW) * 1000)
    page.get_by_text("fitness of a body that does nothing").first.wait_for(timeout=scaled(10) * 1000)


def test_the_labels_follow_their_bodies_while_generations_turn_over(lab, page):
    """Between a label and its body's horizontal centre the offset stays what it was at the
    loop's start (up to the label's 1 cm step and a frame's motion), in every sample, across
    a new generation, while the bodies move."""
    n = _families(lab)
    open_tab(page, "Selection")
    samples: dict[int, list] = {}  # generation shown -> samples

    def sample(g):
        tracks = page.evaluate(TRACKS_JS, [n, SMALL_SEGMENTS])
        if tracks is not None and _shown(page) == g:
            samples.setdefault(g, []).append(tracks)
        got = samples.get(g, ())
        centres = np.array([[t["centre"] for t in s] for s in got])
        return len(got) >= 12 and float(np.ptp(centres, axis=0).max()) > 0.05  # and a body moved meanwhile

    for turn in (False, True):
        g = _turn_over(lab, page) if turn else _shown(page)
        wait_until(lambda: sample(g), SLOW, 0.05, f"a dozen samples of generation {g}, a body moving")
    moved = 0.0
    for gen, snaps in samples.items():
        if len(snaps) < 12:
            continue
        texts = [t["text"] for t in snaps[-1]]
        for i in range(n):
            same = [s[i] for s in snaps if s[i]["text"] == texts[i]]  # (a new generation's labels may arrive mid-sample)
            off = np.array([np.subtract(t["label"], t["centre"]) for t in same])
            centre = np.array([t["centre"] for t in same])
            moved = max(moved, float(np.ptp(centre, axis=0).max()))
            assert np.ptp(off, axis=0).max() < 0.12, (gen, i, texts[i], off.round(3).tolist())
    assert moved > 0.05, moved  # the bodies did move while sampled: the labels moved with them


def test_a_selection_survives_new_generations_and_its_favour_lands_on_it(lab, page):
    run_id = lab.run()["id"]
    open_tab(page, "Selection")
    k = 2
    g = _shown(page)
    row = page.get_by_role("button", name=re.compile(rf"^#{k} · ")).first
    row.click()
    page.get_by_text(re.compile(rf"selected: #{k} of generation {g}\b")).first.wait_for(timeout=scaled(SLOW) * 1000)
    _turn_over(lab, page)
    page.get_by_text(re.compile(rf"selected: #{k} of generation {g} — an earlier generation")).first.wait_for(
        timeout=scaled(SLOW) * 1000)  # still selected, off the stage
    click_button(page, "favour")

    def stored():
        ind = lab.get(f"/api/runs/{run_id}/generations/{g}/individuals")[k]
        return ind["mark"] == "favour" and "favour" in ind["actions"]

    wait_until(stored, SLOW, what=f"the favour on {g}-{k} in the API")
    applied = _turn_over(lab, page)  # the breeding after the favour applies it
    act, = [a for a in lab.get(f"/api/runs/{run_id}/actions") if a["generation"] == g and a["index"] == k]
    assert act["action"] == "favour" and act["applied_generation"] == applied, act
    # the generation bred after it says so, and "your picks" says what followed
    page.get_by_text(f"generation {applied} was bred after you pressed favour on {g}-{k}").first.wait_for(
        timeout=scaled(SLOW) * 1000)
    page.get_by_text(f"favour on {g}-{k} → generation {applied}").first.wait_for(timeout=scaled(SLOW) * 1000)


def test_the_row_under_the_pointer_shows_the_same_individual_after_a_new_generation(lab, page):
    open_tab(page, "Selection")
    k = 3
    row = page.get_by_role("button", name=re.compile(rf"^#{k} · ")).first
    row.scroll_into_view_if_needed()
    box = row.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    _turn_over(lab, page)
    under = page.evaluate("([x, y]) => { const e = document.elementFromPoint(x, y);"
                          " const b = e && e.closest('button'); return b ? b.innerText : null; }", [x, y])
    assert under is not None and under.strip().startswith(f"#{k} · "), under


def test_one_click_on_a_moving_body_selects_it(lab, page):
    """Clicked where a body is drawn, in front of the others, at the moment of the click
    (the bodies replay their episodes: they move), each body is selected by that one click,
    in a generation that has just arrived."""
    open_tab(page, "Selection")
    n = _families(lab)
    g = _turn_over(lab, page)
    wait_until(lambda: page.evaluate(INSTANCES_JS, "/lab/box") == n * SMALL_SEGMENTS, SLOW, what="the population")
    clicked = 0
    for k in range(n):
        pos = page.evaluate(UNDER_JS, ["/lab/box", k, SMALL_SEGMENTS])
        if pos is None:
            continue  # hidden behind another body just now
        page.mouse.click(pos["x"], pos["y"])
        page.get_by_text(re.compile(rf"selected: #{k} of generation {g}\b")).first.wait_for(timeout=scaled(SLOW) * 1000)
        clicked += 1
    assert clicked >= n - 1, clicked


def test_the_segment_sliders_edit_the_text_while_the_run_goes_on(lab, page):
    """Body tab → segment sizes while generations arrive: three steps of the length slider
    and of the mass slider (keyboard) rewrite the first segment's ``segmentDimension`` and
    give it a ``segmentMass``; a new generation leaves the edit alone (the text is the one
    truth until applied), and the preview shows the edited body."""
    from sim.body_edit import explicit_mass, segment_dims

    open_tab(page, "Body")
    box = page.locator("div.mantine-Flex-root").filter(has=page.locator("label:text-is('body file')")).locator(
        "textarea").first
    before = box.input_value()
    first = next(iter(segment_dims(before)))
    assert explicit_mass(before, first) is None
    for label in ("length (y, m)", "mass (kg)"):
        row = page.locator("div.mantine-Flex-root").filter(has=page.locator(f"label:text-is('{label}')"))
        row.get_by_role("slider").first.focus()
        for _ in range(3):
            page.keyboard.press("ArrowRight")
    edited = wait_until(lambda: (lambda t: t if explicit_mass(t, first) is not None
                                 and segment_dims(t)[first][1] > segment_dims(before)[first][1] else None)(
        box.input_value()), SLOW, what="the length and the mass in the text")
    _turn_over(lab, page)
    assert box.input_value() == edited  # a new generation does not touch the edit
    wait_until(lambda: any(t.startswith("edited: ") for t in page.evaluate(LABELS_JS)), SLOW, what="the preview")
    click_button(page, "back to the population")


def test_push_it_replays_the_selected_body_pushed_with_the_arrow_while_the_run_goes_on(lab, page):
    """Showcase → *push it* on the body selected in the Selection tab: its episode comes back
    re-simulated with a push (direction, size and time from the folder's controls), the title
    and the note say what followed, the arrow is on this page's scene, and a new generation
    meanwhile leaves the pushed replay on screen until *back to the population*."""
    run_id = lab.run()["id"]
    open_tab(page, "Selection")
    g, k = _shown(page), 1
    page.get_by_role("button", name=re.compile(rf"^#{k} · ")).first.click()
    page.get_by_text(re.compile(rf"selected: #{k} of generation {g}\b")).first.wait_for(timeout=scaled(SLOW) * 1000)
    open_tab(page, "Showcase")
    t = field(page, "push time (s)", "input")
    t.fill("0.5")
    t.press("Enter")
    click_button(page, "push it")
    said = re.compile(r"pushed 1\.0 m/s back at 0\.5 s: (stayed up|fell at) ")
    note = page.get_by_text(said).first
    note.wait_for(timeout=scaled(SLOW) * 1000)
    wait_until(lambda: page.evaluate("() => !!(window.__viserSceneTree.getState()['/lab/push'] || {}).message"),
               SLOW, what="the push arrow on the scene")
    # the same push through the API tells the same outcome
    out = lab.post(f"/api/runs/{run_id}/individuals/{g}-{k}/push", {"time_s": 0.5, "dv_mps": 1.0,
                                                                   "direction": "back"})["outcome"]
    assert out["text"] in note.inner_text(), (out["text"], note.inner_text())
    _turn_over(lab, page)
    assert page.get_by_text(said).count() >= 1  # the pushed replay stays until the person leaves it
    click_button(page, "back to the population")
    wait_until(lambda: any(x.startswith(f"#{k} ") for x in page.evaluate(LABELS_JS)), SLOW, what="the population")
