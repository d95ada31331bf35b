"""The lab on its defaults, as a newcomer meets it (docs/design.md §8): a real ``evolab serve``
of the ``walk`` preset on the humanoid (seed 2), bred until its elite first walks the whole
10 s upright and 2 m forward, then seen in Debian's headless Chromium (Playwright). The
sixteen humanoids stand in lanes as long as the generation's walks: the walkers are seen
walking forward (not on the spot), every body stays inside the canvas left of the GUI
panel, and the labels go with them. The page is the README's first picture
(``EVOLAB_SCREENSHOTS=docs`` writes ``docs/lab.png``)."""

from __future__ import annotations

import numpy as np
import pytest

from browser_support import (HUMANOID_SEGMENTS, PANEL_LEFT, PROJECT_JS, VIEWPORT, LabServer, dismiss_notifications,
                             lab_page, open_tab, screenshot, settle, wait_until)

pytestmark = [pytest.mark.browser, pytest.mark.slow]

SEED = 2
WALK_S, WALK_M = 10.0, 2.0

TRACKS_JS = """([n, s]) => {
  // Each track's horizontal centre (mean of its segments' positions) in the page's scene.
  const node = window.__viserSceneTree.getState()['/lab/box'];
  if (!node || !node.message) return null;
  const P = node.message.props.batched_positions;
  const f = P instanceof Float32Array ? P : new Float32Array(P.buffer, P.byteOffset, P.byteLength / 4);
  if (f.length !== 3 * n * s) return null;
  const out = [];
  for (let i = 0; i < n; i++) {
    let x = 0, y = 0;
    for (let j = 0; j < s; j++) { x += f[3 * (i * s + j)]; y += f[3 * (i * s + j) + 1]; }
    out.push([x / s, y / s]);
  }
  return out;
}"""


def _walks(g: dict) -> bool:
    return (g.get("elite_upright_s") or 0.0) >= WALK_S - 1e-6 and (g.get("elite_forward_m") or 0.0) >= WALK_M


def _head_walks(h: dict) -> bool:
    return h["upright_s"] >= WALK_S - 1e-6 and h["forward_m"] >= WALK_M


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """The walk run, paused at the first generation after its elite first walked that has a
    head that walks (seed 2: deterministic, whatever the machine)."""
    with LabServer(tmp_path_factory.mktemp("walk"), body="humanoid", preset="walk",
                   extra=("--seed", str(SEED), "--paused")) as srv:
        srv.wait_healthy()
        run_id = srv.run()["id"]
        srv.post("/api/run/resume")
        wait_until(lambda: any(_walks(g) for g in srv.generations(run_id)), 900, 1.0,
                   f"an elite that walks {WALK_S:.0f} s upright and {WALK_M:.0f} m")
        srv.post("/api/run/pause")
        srv.wait_idle(300)
        for _ in range(20):  # (the generation in flight at the pause may have no walker: CMA-ES samples)
            done = srv.generations(run_id)
            if any(_head_walks(h) for h in srv.get(f"/api/runs/{run_id}/generations/{len(done) - 1}/individuals")):
                break
            srv.post("/api/run/step")
            wait_until(lambda: len(srv.generations(run_id)) > len(done), 300, 1.0, "the next generation")
            srv.wait_idle(300)
        yield srv


@pytest.fixture(scope="module")
def page(lab):
    with lab_page(lab.viser_url) as pg:
        yield pg


def test_the_walkers_walk_in_their_lanes_inside_the_canvas(lab, page, tmp_path):
    run = lab.run()
    gens = lab.generations(run["id"])
    last = gens[-1]
    n = run["settings"]["evolution"]["families"]
    heads = lab.get(f"/api/runs/{run['id']}/generations/{last['generation']}/individuals")
    walkers = [h["index"] for h in heads if _head_walks(h)]
    assert walkers, [(h["upright_s"], h["forward_m"]) for h in heads]
    loop = run["settings"]["physics"]["episode_steps"] * run["settings"]["physics"]["control_dt"]
    seen: list = []
    worst = [VIEWPORT["width"], 0.0, VIEWPORT["height"], 0.0]  # min x, max x, min y, max y of the bodies drawn

    def sample():
        centres = page.evaluate(TRACKS_JS, [n, HUMANOID_SEGMENTS])
        if centres is None:
            return False
        seen.append(np.array(centres))
        for k in range(0, n * HUMANOID_SEGMENTS, 3):  # every third segment of every body, where drawn now
            p = page.evaluate(PROJECT_JS, ["/lab/box", k])
            worst[0], worst[1] = min(worst[0], p["x"]), max(worst[1], p["x"])
            worst[2], worst[3] = min(worst[2], p["y"]), max(worst[3], p["y"])
        travel = np.ptp(np.array(seen)[:, walkers, 0], axis=0)  # how far each walker went forward while watched
        return len(seen) >= 10 and float(travel.max()) >= 0.8 * WALK_M

    wait_until(sample, 3 * loop, 0.2, f"a walker seen walking {0.8 * WALK_M:.1f} m forward in the replay loop")
    assert 0 <= worst[0] and worst[1] <= PANEL_LEFT and 0 <= worst[2] and worst[3] <= VIEWPORT["height"], worst
    dismiss_notifications(page)
    open_tab(page, "Graphs")
    settle(page)
    screenshot(page, "lab.png", tmp_path)
