"""Framing: a population of any size in a grid that fills the canvas, a
camera that shows every body large enough, short labels that never overlap. Checked with
this file's own pinhole projection (position, look_at, vertical fov, aspect; z up), the
way three.js projects viser's scene, not with the code under test."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from app.viewer import framing, tableaux
from sim.parser import parse_body
from sim.settings import PhysicsSettings
from browser_support import PANEL_LEFT, VIEWPORT
from support import REPO, box_corners

W, H = VIEWPORT["width"], VIEWPORT["height"]
VISER_FOV = math.radians(75.0)


def body(name: str):
    return parse_body((REPO / "bodies" / f"{name}.body").read_text(), name)


def live(b, n: int, elite: int = 0):
    heads = [SimpleNamespace(evaluation=None, fitness=3.0 + 0.371 * i) for i in range(n)]  # at rest (DART)
    return SimpleNamespace(body=b, heads=heads, run_id=1, generation=4, elite_index=elite, marks=[None] * n)


def pinhole(points, position, look_at, fov=VISER_FOV, width=W, height=H):
    """(N, 2) pixels (y down) of world points seen by a camera with z up."""
    p, f = np.asarray(position, float), np.asarray(look_at, float) - np.asarray(position, float)
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    q = np.asarray(points, float) - p
    z = q @ f
    assert (z > 0).all(), "a point behind the camera"
    focal = height / 2 / math.tan(fov / 2)
    return np.stack([width / 2 + focal * (q @ r) / z, height / 2 - focal * (q @ u) / z], axis=1)


def body_boxes(tab):
    """Each body's rest box corners (N, 8, 3) from its track's first pose and the segment sizes."""
    sizes = np.array([np.asarray(s, float) for _, s in tab.geometry]).reshape(-1, 3)
    out = []
    for frames, off in zip(tab.frames, tab.offsets):
        p = frames[0][:, :3] + off
        lo, hi = (p - sizes / 2).min(axis=0), (p + sizes / 2).max(axis=0)
        out.append([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return np.array(out)


def label_rects(tab, pos, look):
    """Label rectangles: 12 px em × viser's font_screen_scale, ~0.66 em per character
    (wider than DejaVu Sans' digits), 1.6 em tall, anchored bottom-centre."""
    em = 12 * framing.LABEL_SCALE
    out = []
    for text, p in tab.labels:
        x, y = pinhole([p], pos, look)[0]
        w = (0.66 * len(text) + 0.5) * em
        out.append((x - w / 2, y - 1.6 * em, x + w / 2, y))
    return out


def overlaps(rects):
    return [(i, j) for i, a in enumerate(rects) for j, b in enumerate(rects[i + 1:], i + 1)
            if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]]


@pytest.mark.parametrize("n", [1, 12, 100])
def test_the_grid_holds_every_body_apart_and_centred(n):
    b = body("humanoid")
    tab = tableaux.population(live(b, n), PhysicsSettings())
    assert len(tab.frames) == len(tab.offsets) == len(tab.labels) == n
    cols = tab.info["columns"]
    assert 1 <= cols <= n and (n == 1 or cols < n)  # a grid, not one long row
    corners = body_boxes(tab)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    for i in range(n):  # no two bodies' rest boxes intersect
        for j in range(i + 1, n):
            assert (hi[i] <= lo[j] + 1e-6).any() or (hi[j] <= lo[i] + 1e-6).any(), (i, j)
    centre = (tab.offsets.min(axis=0) + tab.offsets.max(axis=0)) / 2
    assert abs(centre[0]) < 1e-9 and abs(centre[1]) < 0.6 * np.ptp(lo[:, 1] + hi[:, 1]) / 2 + 1e-9


@pytest.mark.parametrize("name,n", [("humanoid", 1), ("humanoid", 12), ("humanoid", 100), ("small", 12),
                                    ("quadruped", 30)])
def test_every_body_is_in_the_free_canvas_and_no_labels_overlap(name, n):
    tab = tableaux.population(live(body(name), n), PhysicsSettings())
    pos, look = tableaux.camera_for(tab)
    px = pinhole(body_boxes(tab).reshape(-1, 3), pos, look)
    assert px[:, 0].min() >= 0 and px[:, 0].max() <= PANEL_LEFT and px[:, 1].min() >= 0 and px[:, 1].max() <= H
    rects = label_rects(tab, pos, look)
    assert all(r[0] >= 0 and r[2] <= PANEL_LEFT and r[1] >= 0 for r in rects), rects
    assert overlaps(rects) == []
    # the layout fills the free canvas: left to right, and more than half of its height
    assert px[:, 0].min() < 0.05 * W and px[:, 0].max() > PANEL_LEFT - 0.05 * W or np.ptp(px[:, 1]) > 0.8 * H
    assert np.ptp(px[:, 1]) > 0.35 * H


def test_twelve_humanoids_are_each_a_sixth_of_the_canvas_tall():
    tab = tableaux.population(live(body("humanoid"), 12, elite=5), PhysicsSettings())
    pos, look = tableaux.camera_for(tab, aspect=W / H, fov=VISER_FOV)
    y = pinhole(body_boxes(tab).reshape(-1, 3), pos, look)[:, 1].reshape(12, 8)
    heights = y.max(axis=1) - y.min(axis=1)
    assert heights.min() >= H / 6, heights
    assert overlaps(label_rects(tab, pos, look)) == []
    texts = [t for t, _ in tab.labels]
    assert texts[0] == "#0 3.00" and texts[5] == "#5 4.86 ★" and max(map(len, texts)) <= 10


def test_the_fit_is_tight():
    """Moving the camera 10 % closer along its view puts a point outside the free canvas."""
    tab = tableaux.population(live(body("humanoid"), 12), PhysicsSettings())
    pos, look = np.array(tableaux.camera_for(tab)[0]), np.array(tableaux.camera_for(tab)[1])
    closer = look + 0.9 * (pos - look)
    px = pinhole(body_boxes(tab).reshape(-1, 3), closer, look)
    out = (px[:, 0] < 0.02 * W) | (px[:, 0] > PANEL_LEFT) | (px[:, 1] < 0) | (px[:, 1] > H)
    assert out.any()


def test_a_wider_canvas_frames_closer():
    tab = tableaux.population(live(body("humanoid"), 12), PhysicsSettings())
    (p1, l1), (p2, l2) = tableaux.camera_for(tab, aspect=1.6), tableaux.camera_for(tab, aspect=2.2)
    assert np.linalg.norm(np.subtract(p2, l2)) < np.linalg.norm(np.subtract(p1, l1))


def test_showcase_frames_the_elite_large_and_marks_the_stop():
    from app.lab import Trajectory

    b = body("humanoid")
    physics = PhysicsSettings()
    rest = tableaux.rest_pose(b, physics)
    frames = np.repeat(rest[None], 251, axis=0)  # 5 s at 0.02 s: stands still (shapes only matter here)
    stats = SimpleNamespace(best=4.5)
    tab = tableaux.showcase(3, 7, Trajectory(2, 0.02, frames), stats, b, physics, frames.copy(), stopped_at=1.62)
    texts = [t for t, _ in tab.labels]
    assert texts[0].startswith("elite #2, generation 7: 4.500") and "evaluation stopped at 1.6 s" in texts[0]
    assert "2.4 s: after the stop" in texts  # the first filmstrip pose after the stop
    assert sum(t.startswith("elite t = 0.0 s") or t.startswith("null-AI t = 0.0 s") for t in texts) == 2
    strip = [i for i in range(len(tab.frames)) if len(tab.frames[i]) == 1]
    assert len(strip) == 2 * 7  # both filmstrips cover the whole 5 s episode: 0, 0.8, ..., 4.8 s
    elite_strip = strip[:7]
    pale = [tuple(tab.colors[i]) for i in elite_strip]
    assert len(set(pale[:3])) == 1 and pale[3] != pale[0] and len(set(pale[3:])) == 1  # paler after 1.62 s
    pos, look = tableaux.camera_for(tab)
    y = pinhole(body_boxes(tab).reshape(-1, 3), pos, look)[:, 1].reshape(len(tab.frames), 8)
    heights = y.max(axis=1) - y.min(axis=1)
    assert heights[0] >= 0.2 * H and heights[1] >= 0.2 * H  # the elite and the null-AI, large in front
    assert heights[2:].min() >= 0.08 * H and heights[2:].max() < 0.7 * heights[0]  # the filmstrips behind
    assert overlaps(label_rects(tab, pos, look)) == []
    px = pinhole(body_boxes(tab).reshape(-1, 3), pos, look)
    assert px[:, 0].max() <= PANEL_LEFT and px[:, 1].min() >= 0


def test_preview_stands_next_to_the_current_body():
    physics = PhysicsSettings()
    cur, new = body("humanoid"), body("small")
    tab, text = tableaux.preview(new, physics, current=cur)
    assert len(tab.frames) == 1 and tab.frames[0].shape[1] == len(cur.segments) + len(new.segments)
    assert [t.split(":")[0] for t, _ in tab.labels] == ["current", "edited"]
    (lo_c, hi_c), (lo_n, hi_n) = tab.boxes
    assert hi_c[1] < lo_n[1]  # side by side, the edited one on the right
    assert "next to the current body" in text
    pos, look = tableaux.camera_for(tab)
    assert overlaps(label_rects(tab, pos, look)) == []


def test_a_ten_second_filmstrip_wraps_and_its_labels_stay_apart():
    from app.lab import Trajectory

    b = body("humanoid")
    physics = PhysicsSettings()
    frames = np.repeat(tableaux.rest_pose(b, physics)[None], 501, axis=0)
    tab = tableaux.showcase(3, 7, Trajectory(2, 0.02, frames), SimpleNamespace(best=4.5), b, physics, frames.copy())
    strip = [i for i in range(len(tab.frames)) if len(tab.frames[i]) == 1]
    assert len(strip) == 2 * 13  # 0 .. 9.6 s
    assert len({round(float(tab.offsets[i][0]), 3) for i in strip}) == 4  # two lines per filmstrip
    pos, look = tableaux.camera_for(tab)
    assert overlaps(label_rects(tab, pos, look)) == []
    y = pinhole(body_boxes(tab).reshape(-1, 3), pos, look)[:, 1].reshape(len(tab.frames), 8)
    assert (y.max(axis=1) - y.min(axis=1))[0] >= 0.2 * H


@pytest.mark.parametrize("replay", ["fall", "walker"])
def test_a_showcase_of_real_motion_keeps_every_pose_in_view_and_its_captions_apart(replay):
    """Real DART episodes: the null-AI's whole fall as both replays (with a stop mark), and
    the bundled walker's 10 s, 5 m walk next to the null-AI: every pose of the two replays
    and of the filmstrips — lying or walking, not only standing — is inside the canvas left
    of the panel (each segment's box corners as its recorded orientation turns them), and no
    two labels overlap; the titles, each row's first caption and the stop's mark stay."""
    from app.lab import Trajectory
    from app.runs.bodies import BUNDLED_WALKER
    from app.runs import probe
    from app.runs.genome_file import read_genome_file

    physics = PhysicsSettings()
    if replay == "fall":
        b = body("humanoid")
        fall = probe.null_fall(b.source, b.name, physics, 0.02)
        assert len(fall) > 200 and np.ptp(fall[:, :, 2]) > 1.0  # a real fall, the whole episode
        tab = tableaux.showcase(3, 7, Trajectory(2, 0.02, fall), SimpleNamespace(best=1.0), b, physics,
                                fall.copy(), stopped_at=1.62)
    else:
        gf = read_genome_file(str(BUNDLED_WALKER))
        walk, fall, summary = probe.genome_replay(gf.config, gf.genome, 0.02, None, 120.0)
        assert summary["forward_m"] > 4.0  # it walks
        b, physics = parse_body(gf.config.body_text, gf.config.body_name), gf.config.physics
        tab = tableaux.showcase(None, None, Trajectory(0, 0.02, walk), None, b, physics, fall,
                                title="the bundled walker: 10.0 s upright · 5.0 m")
    pos, look = tableaux.camera_for(tab)
    sizes = np.array([np.asarray(s, float) for _, s in tab.geometry])
    for frames, off in zip(tab.frames, tab.offsets):
        f = np.asarray(frames, float)
        px = pinhole(box_corners(f[..., :3] + off, f[..., 3:], sizes).reshape(-1, 3), pos, look)
        assert px[:, 0].min() >= 0 and px[:, 0].max() <= PANEL_LEFT, (px[:, 0].min(), px[:, 0].max())
        assert px[:, 1].min() >= 0 and px[:, 1].max() <= H, (px[:, 1].min(), px[:, 1].max())
    assert overlaps(label_rects(tab, pos, look)) == []
    texts = [t for t, _ in tab.labels]
    assert texts[1] == "null-AI (motors off)" and "elite t = 0.0 s" in texts and "null-AI t = 0.0 s" in texts
    if replay == "fall":
        assert texts[0].startswith("elite #2, generation 7") and "2.4 s: after the stop" in texts


def test_a_population_of_real_falls_and_walks_stays_on_its_stage():
    """Twelve humanoids in the grid, each replaying a real DART episode — the null-AI's fall
    (every body falls the same way: the grid's edge bodies fall off its side) or the bundled
    walker's 5 m walk — as the grid shows them (``tableaux.keep_on_stage``): every pose of
    every body inside the canvas left of the panel (a lying body longer than the grid is
    deep slides as far as the stage needs), a walker's centre never further than its reach
    from its place, and a body that keeps to its place untouched."""
    from app.runs import probe
    from app.runs.bodies import BUNDLED_WALKER
    from app.runs.genome_file import read_genome_file

    physics = PhysicsSettings()
    b = body("humanoid")
    fall = probe.null_fall(b.source, b.name, physics, 0.02)
    gf = read_genome_file(str(BUNDLED_WALKER))
    walk, _, summary = probe.genome_replay(gf.config, gf.genome, 0.02, None, 120.0)
    assert summary["forward_m"] > 4.0
    turned = fall.copy()  # the same fall mirrored: towards the other side of the grid
    turned[..., 1] *= -1
    turned[..., [4, 6]] *= -1  # wxyz mirrored in y: x and z components change sign
    tracks = [fall, turned, walk] * 4
    heads = [SimpleNamespace(evaluation=SimpleNamespace(frames=f, frame_dt=0.02, outcome=SimpleNamespace(value="ok")),
                             fitness=1.0) for f in tracks]
    tab = tableaux.population(SimpleNamespace(body=b, heads=heads, run_id=1, generation=0, elite_index=0,
                                              marks=[None] * 12), physics)
    pos, look = tableaux.camera_for(tab)
    sizes = np.array([np.asarray(s, float) for _, s in tab.geometry])
    reach = tableaux.STAY_NEAR * float(tab.info["top"])
    for i, (frames, off) in enumerate(zip(tab.frames, tab.offsets)):
        f = np.asarray(frames, float)
        px = pinhole(box_corners(f[..., :3] + off, f[..., 3:], sizes).reshape(-1, 3), pos, look)
        assert px[:, 0].min() >= 0 and px[:, 0].max() <= PANEL_LEFT, (i, px[:, 0].min(), px[:, 0].max())
        assert px[:, 1].min() >= 0 and px[:, 1].max() <= H, (i, px[:, 1].min(), px[:, 1].max())
        np.testing.assert_array_equal(f[..., 2:], np.asarray(tracks[i], float)[..., 2:])  # heights, orientations: DART's
        if tracks[i] is walk:
            centre = f[:, :, :2].mean(axis=1)
            assert np.linalg.norm(centre - centre[0], axis=1).max() <= reach + 0.01  # (+ the stage edge's nudges)
    recorded = np.asarray(walk, float)
    assert np.linalg.norm(recorded[-1, :, :2].mean(axis=0) - recorded[0, :, :2].mean(axis=0)) > 4.0  # it did walk away
    still = np.repeat(fall[:1], 5, axis=0)
    np.testing.assert_array_equal(tableaux.keep_on_stage(still, tab.geometry, tab.offsets[5], reach,
                                                         np.array([[-9, -9], [9, -9], [9, 9], [-9, 9]], float)), still)


def test_walkers_walk_their_whole_walk_in_lanes_the_camera_frames():
    """Heads that stood the whole episode (outcome ``completed``) and walked: the grid gives
    every body a lane as long as the farthest walk (``tableaux.walk_room``), so the
    bundled walker's 5 m walk is shown whole — its forward coordinate as DART recorded it,
    to the millimetre (its sideways drift is kept within reach of its lane) — and ends before the row in front of it started; every pose of every
    body is inside the canvas left of the panel, and the labels at the start do not overlap."""
    from app.runs import probe
    from app.runs.bodies import BUNDLED_WALKER
    from app.runs.genome_file import read_genome_file

    physics = PhysicsSettings()
    b = body("humanoid")
    fall = probe.null_fall(b.source, b.name, physics, 0.02)
    gf = read_genome_file(str(BUNDLED_WALKER))
    walk, _, summary = probe.genome_replay(gf.config, gf.genome, 0.02, None, 120.0)
    walked = float(walk[-1, :, 0].mean() - walk[0, :, 0].mean())
    assert walked > 4.0
    tracks = [walk, fall, walk] * 4
    outcomes = ["completed", "dropped", "completed"] * 4
    heads = [SimpleNamespace(evaluation=SimpleNamespace(frames=f, frame_dt=0.02, outcome=SimpleNamespace(value=o)),
                             fitness=1.0) for f, o in zip(tracks, outcomes)]
    tab = tableaux.population(SimpleNamespace(body=b, heads=heads, run_id=1, generation=0, elite_index=0,
                                              marks=[None] * 12), physics)
    back, forward = tab.info["room"]
    height = float(tab.info["top"])
    assert back == 0.0 and walked <= forward < walked + tableaux.ROOM_STEP * height  # a lane as long as the walk
    xs = sorted(set(np.round(tab.offsets[:, 0], 6)))
    assert len(xs) > 1 and min(np.diff(xs)) >= forward  # a row walks up to where the row in front started
    pos, look = tableaux.camera_for(tab)
    sizes = np.array([np.asarray(s, float) for _, s in tab.geometry])
    for i, (frames, off) in enumerate(zip(tab.frames, tab.offsets)):
        f = np.asarray(frames, float)
        px = pinhole(box_corners(f[..., :3] + off, f[..., 3:], sizes).reshape(-1, 3), pos, look)
        assert px[:, 0].min() >= 0 and px[:, 0].max() <= PANEL_LEFT, (i, px[:, 0].min(), px[:, 0].max())
        assert px[:, 1].min() >= 0 and px[:, 1].max() <= H, (i, px[:, 1].min(), px[:, 1].max())
        if tracks[i] is walk:
            np.testing.assert_allclose(f[..., 0], np.asarray(walk, float)[..., 0], atol=1e-3)  # the whole walk, to the mm
    assert overlaps(label_rects(tab, pos, look)) == []
    standing = [SimpleNamespace(evaluation=SimpleNamespace(frames=walk[:1].repeat(3, 0), frame_dt=0.02,
                                                           outcome=SimpleNamespace(value="completed")), fitness=1.0)] * 12
    still = tableaux.population(SimpleNamespace(body=b, heads=standing, run_id=1, generation=0, elite_index=0,
                                                marks=[None] * 12), physics)
    assert still.info["room"] == (0.0, 0.0)  # nobody walked: the grid as before
