"""What the stage shows (docs/design.md §8), built from real DART output, never faked.

A :class:`Tableau` is a set of tracks (recorded poses of one body) with their offsets,
colours and labels. The builders here are pure: they take what the lab returned and give
a tableau, so the viewer builds them off every thread that matters (the event thread or
the view's worker) and the stage only swaps arrays.

* population (thesis §8, Fig. 14's runs): the current generation's heads in a grid that
  fills the canvas (:mod:`app.viewer.framing` picks the columns for the count and a 16:10
  canvas), spaced from the body's size, replaying their episodes in one loop as long as
  the longest; an episode that stopped early (dropped, rejected, stopped-late, failed)
  holds its last pose until the loop restarts. The rows stand as far apart as the
  generation's walkers walk (:func:`walk_room`: each body has a lane that long, towards the
  camera, and the camera frames the whole walk); each body keeps to its lane
  (:func:`keep_on_stage`: fallers stay on the grid's ground, which the camera frames). Labels are short (``#3 4.81``, the elite
  ``★``); the details are in the selection panel;
* waiting: the new run's body at rest until its first generation completes;
* showcase (Fig. 12/13): a generation's elite alone at full size next to the null-AI (all
  motors off), with filmstrips of both at 0.8 s intervals behind them. A fitness
  evaluation stops when the body drops below 75 % (§7.1.4); the showcase re-runs the same
  deterministic simulations to the end of the episode (``Lab.elite_full``,
  ``Lab.null_fall``) so both filmstrips cover the whole episode, and the elite's marks
  where its evaluation stopped (a label, paler poses after it). The camera frames every
  pose as recorded (:func:`posed_box`: a fall, a walk), not only the standing body;
* preview: an edited body at rest as DART builds it.

Off flat ground (:mod:`sim.terrain`) every tableau but the preview carries the terrain's
boxes under each body it shows (:func:`lay_terrain`: the ground around where the track's
poses are, moved with the track; one batched mesh on the stage). Where :func:`keep_on_stage`
moves a population track's poses (beyond its lane), the body is drawn off the ground it
walked on: there its heights are DART's over the ground it really had.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.episode import Episode
from sim.frames import FORWARD
from sim.terrain import ACROSS
from sim.world import segment_geometry, terrain_ground

from . import framing
from .style import ELITE_COLOR, NEUTRAL_COLOR, NULL_COLOR, individual_color, lighten

FILMSTRIP_DT = 0.8  # s between filmstrip poses, as in the thesis' figures


@dataclass
class Tableau:
    """Replays of one body (tracks), their colours and labels.

    ``frames[i]`` is track i's recorded poses (F_i, S, 7) (a single-frame track stands
    still), drawn translated by ``offsets[i]``."""

    kind: str  # population | showcase | preview | waiting | ancestors | pair
    geometry: list
    frames: list[np.ndarray]
    offsets: np.ndarray
    colors: np.ndarray
    labels: list[tuple[str, np.ndarray]]
    frame_dt: float
    bounds: tuple[np.ndarray, np.ndarray]  # (lo, hi) xyz of the whole layout, for grid and camera
    run_id: int | None = None
    generation: int | None = None
    info: dict = field(default_factory=dict)  # e.g. "elevation" of its camera, "label_scale", "labels_follow"
    boxes: np.ndarray | None = None  # (B, 2, 3) the rest box (lo, hi) of each body shown, where it stands: the camera frames them
    terrain: np.ndarray | None = None  # (T, 10) the ground's boxes drawn (centre, wxyz, size; sim.terrain); None: flat


def rest_box(frame: np.ndarray, geometry: list) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (lo, hi) of a rest pose (S, 7): segments axis-aligned, sized by ``geometry``."""
    sizes = np.array([np.asarray(s, float) for _, s in geometry]).reshape(-1, 3)
    p = frame[:, :3].astype(float)
    return (p - sizes / 2.0).min(axis=0), (p + sizes / 2.0).max(axis=0)


def posed_box(frames: np.ndarray, geometry: list) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (lo, hi) of every pose of ``frames`` (F, S, 7) or (S, 7): each segment's
    box turned by its recorded orientation (wxyz), sized by ``geometry`` — where a lying or
    falling body really is, unlike :func:`rest_box`."""
    lo, hi = posed_extents(frames, geometry)
    return lo.min(axis=0), hi.max(axis=0)


def posed_extents(frames: np.ndarray, geometry: list) -> tuple[np.ndarray, np.ndarray]:
    """Per pose, the bounding box (lo, hi), each (F, 3), of ``frames`` (F, S, 7) or (S, 7)."""
    fr = np.asarray(frames, float).reshape(-1, len(geometry), 7)
    half = np.array([np.asarray(s, float) for _, s in geometry]).reshape(1, -1, 3) / 2.0
    w, x, y, z = (fr[..., 3 + k] for k in range(4))
    rot = np.stack([  # the rotation matrix of each unit quaternion, (F, S, 3, 3)
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)], axis=-2)
    ext = np.einsum("fsij,fsj->fsi", np.abs(rot), np.broadcast_to(half, fr[..., :3].shape))
    return (fr[..., :3] - ext).min(axis=1), (fr[..., :3] + ext).max(axis=1)


def keep_on_stage(frames: np.ndarray, geometry: list, offset: np.ndarray, reach: float,
                  stage: np.ndarray, room: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """A population track as the grid shows it (docs/design.md §8): the recorded poses,
    each moved only horizontally and only when needed, so that (1) the body's centre (the
    mean of its segments) stays within ``reach`` of its lane — the segment from where it
    started to ``room`` = (back, forward) m along x, the room the layout keeps for the
    generation's walks — a walker that walks further walks on the spot, so its neighbours and its label
    stay its own — and (2) its box stays inside ``stage`` (a convex polygon (K, 2)
    counter-clockwise: the ground under the layout, which the camera frames), when drawn at
    ``offset``: a body falling off the edge of the grid slides back in. The poses themselves
    (joint angles, orientations, heights) are DART's, untouched; a body that keeps to its
    place is returned as recorded."""
    fr = np.array(frames, np.float32, copy=True)
    centre = fr[:, :, :2].mean(axis=1).astype(float)  # (F, 2)
    d = centre - centre[:1]
    d[:, 0] -= np.clip(d[:, 0], -room[0], room[1])  # what leaves the lane
    dist = np.linalg.norm(d, axis=1, keepdims=True)
    shift = -d * np.clip(1.0 - reach / np.maximum(dist, 1e-12), 0.0, None)  # back to the reach around the lane
    lo, hi = posed_extents(fr, geometry)
    corners = np.stack([np.stack([lo[:, 0], lo[:, 1]], 1), np.stack([hi[:, 0], lo[:, 1]], 1),
                        np.stack([hi[:, 0], hi[:, 1]], 1), np.stack([lo[:, 0], hi[:, 1]], 1)], axis=1)  # (F, 4, 2)
    corners += np.asarray(offset, float)[:2]
    edges = np.roll(stage, -1, axis=0) - stage
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1) / np.linalg.norm(edges, axis=1, keepdims=True)  # outward
    for _ in range(4):  # push back across each violated edge; a few passes settle a box in a convex polygon
        for n, p in zip(normals, stage):
            over = np.max((corners + shift[:, None, :] - p) @ n, axis=1)
            shift -= np.maximum(over, 0.0)[:, None] * n
    fr[:, :, :2] += shift[:, None, :].astype(np.float32)
    return fr


def walk_room(tracks: list[np.ndarray], height: float) -> tuple[float, float]:
    """(back, forward) m along x the population grid keeps free for its walkers (``tracks``:
    the recorded poses of the heads that stood the whole episode): the farthest their
    centres went each way, in steps of :data:`ROOM_STEP` body heights (so the layout, and the
    camera, change only when a generation walks a step further), none for less than the
    reach a body has anyway, at most :data:`MAX_ROOM` heights (beyond it a walker walks
    on the spot)."""
    back = forward = 0.0
    for f in tracks:
        x = np.asarray(f, float)[:, :, 0].mean(axis=1)
        back, forward = max(back, float(x[0] - x.min())), max(forward, float(x.max() - x[0]))
    reach, step = STAY_NEAR * height, ROOM_STEP * height

    def steps(d: float) -> float:
        return 0.0 if d <= reach else min(MAX_ROOM * height, step * math.ceil((d - 1e-9) / step))

    return steps(back), steps(forward)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """The convex hull (K, 2), counter-clockwise, of 2-D ``points`` (Andrew's monotone
    chain: a dozen lines, where scipy would be a dependency for one call)."""
    pts = sorted(set(map(tuple, np.round(np.asarray(points, float), 9))))
    if len(pts) < 3:
        return np.array(pts, float)

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]), float)


TERRAIN_MARGIN = 0.2  # m of ground drawn beside and behind a track's poses
TERRAIN_AHEAD = 1.0  # m drawn ahead of them: where a body at rest would walk onto the terrain
UNDER_MARGIN = 0.05  # m around a pose of a filmstrip (its neighbours stand close)


def lay_terrain(tab: Tableau, body, physics, ahead: float = TERRAIN_AHEAD, lane=None,
                tracks: int | None = None) -> Tableau:
    """``tab`` with the ground of ``physics.terrain`` under each of its tracks
    (:meth:`sim.terrain.Ground.patch` over the track's posed box — and ``lane``, a box (lo, hi)
    every track keeps to — widened by :data:`TERRAIN_MARGIN`, and ``ahead`` m in the walking
    direction, moved by the track's offset); the tracks from ``tracks`` on (a showcase's
    filmstrip poses) only by :data:`UNDER_MARGIN`. Flat ground: none (the grid is the world).
    One batched mesh on the stage whatever the number of boxes."""
    ground = terrain_ground(body, physics)
    if ground is None:
        tab.terrain = None
        return tab
    parts = []
    for i, (fr, off) in enumerate(zip(tab.frames, tab.offsets)):
        lo, hi = posed_box(fr, tab.geometry)
        if lane is not None:
            lo, hi = np.minimum(lo, lane[0]), np.maximum(hi, lane[1])
        corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        u, v = corners @ FORWARD[:2], corners @ ACROSS[:2]
        m, front = (TERRAIN_MARGIN, ahead) if tracks is None or i < tracks else (UNDER_MARGIN, UNDER_MARGIN)
        patch = ground.patch((float(u.min()) - m, float(u.max()) + front), (float(v.min()) - m, float(v.max()) + m))
        patch[:, :3] += np.asarray(off, float)
        parts.append(patch)
    tab.terrain = np.concatenate(parts) if parts else np.zeros((0, 10))
    return tab


def stack_tracks(frames: list[np.ndarray], offsets: np.ndarray) -> np.ndarray:
    """(F_max, N, S, 7) float32: every track padded with its last pose, translated."""
    f_max = max(f.shape[0] for f in frames)
    s = frames[0].shape[1]
    out = np.empty((f_max, len(frames), s, 7), np.float32)
    for i, f in enumerate(frames):
        k = f.shape[0]
        out[:k, i] = f
        out[k:, i] = f[-1]
        out[:, i, :, :3] += offsets[i].astype(np.float32)
    return out


def rest_pose(body, physics) -> np.ndarray:
    """The body at rest as DART builds it: (S, 7) positions + wxyz."""
    pos, quat = Episode(body, physics).pose()
    return np.concatenate([pos, quat], axis=1).astype(np.float32)


# ---- population ---------------------------------------------------------------------------
LABEL_LIFT = 0.06  # of the body's height: a label's anchor above the head
STAY_NEAR = 0.25  # of the body's height: how far a body's centre goes from its lane before it walks on the spot
ROOM_STEP = 0.5  # of the body's height: the grid's room for walks grows in these steps
MAX_ROOM = 4.0  # of the body's height: the most room the grid keeps for a walk each way
SHORT_GAIN = 1.25  # short labels (the index alone) where they let the smallest body be drawn this much larger


def label_text(index: int, fitness: float | None, elite: bool) -> str:
    """A population label: index and fitness (None: the index alone, for crowded grids), ★
    for the elite; the details are in the selection panel."""
    return f"#{index}" + ("" if fitness is None else f" {fitness:.2f}") + (" ★" if elite else "")


def spacing(lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """(least dx, dy): rows and columns of a population grid, from the body's rest box."""
    size, height = hi - lo, float(hi[2])
    return 2.0 * size[0], size[1] + max(0.08 * height, 0.08)


def population(live, physics) -> Tableau:
    """The heads of ``live`` (a LiveGeneration) in a grid, coloured and labelled."""
    geometry = segment_geometry(live.body, physics)
    recorded = [h.evaluation.frames if h.evaluation is not None else None for h in live.heads]
    recorded = [f if f is not None and len(f) else None for f in recorded]
    first = next((f for f in recorded if f is not None), None)
    rest = first[:1] if first is not None else rest_pose(live.body, physics)[None]
    frames = [f if f is not None else rest for f in recorded]  # unrecorded: at rest
    lo, hi = rest_box(rest[0], geometry)
    n = len(frames)
    height = float(hi[2])
    room = walk_room([f for f, h in zip(recorded, live.heads) if f is not None and h.evaluation is not None
                      and h.evaluation.outcome.value == "completed"], height)
    reach = STAY_NEAR * height
    swing = reach if room[0] or room[1] else 0.0  # a walker's limbs swing out of its rest box
    lane = np.array([-room[0] - swing, 0.0, 0.0]), np.array([room[1] + swing, 0.0, 0.0])  # the box grows by the walk
    min_dx, dy = spacing(lo, hi)
    min_dx += room[0] + room[1] + 2 * swing  # a row walks up to where the next row started, not into it
    widest = label_text(max(n - 1, 0), 88.88, True)  # the layout does not change with the fitness values
    lift = LABEL_LIFT * height
    lanes = (room[0] + swing, room[1] + swing)
    grid, clashes, size = framing.choose_grid(n, lo, hi, dy, [widest] * n, lift, min_dx, lanes)
    short_grid, _, short_size = framing.choose_grid(n, lo, hi, dy, [label_text(n - 1, None, True)] * n, lift,
                                                    min_dx, lanes)
    short = clashes > 0 or short_size > SHORT_GAIN * size  # index and fitness do not fit, or only on small
    # bodies: the index alone (the fitness is in the panel)
    cols, dx, elevation, stagger = short_grid if short else grid
    offsets = framing.grid_offsets(n, cols, dx, dy, stagger)
    w_lo, w_hi = lo + lane[0], hi + lane[1]
    stage = convex_hull(np.concatenate([offsets[:, :2] + w_lo[:2], offsets[:, :2] + w_hi[:2],
                                        offsets[:, :2] + [w_lo[0], w_hi[1]], offsets[:, :2] + [w_hi[0], w_lo[1]]]))
    frames = [keep_on_stage(f, geometry, offsets[i], reach, stage, room) for i, f in enumerate(frames)]
    dt = next((h.evaluation.frame_dt for h in live.heads if h.evaluation is not None and h.evaluation.frame_dt),
              0.02)
    tab = Tableau("population", geometry, frames, offsets, np.zeros((n, 3), np.uint8), [], dt,
                  (offsets.min(axis=0) + w_lo, offsets.max(axis=0) + w_hi), live.run_id, live.generation,
                  {"top": float(hi[2]), "center": (lo + hi) / 2.0, "columns": cols, "elevation": elevation,
                   "short_labels": short, "labels_follow": True, "room": room},
                  np.stack([offsets + w_lo, offsets + w_hi], axis=1))
    tab.colors, tab.labels = population_looks(live, tab)
    return lay_terrain(tab, live.body, physics, ahead=TERRAIN_MARGIN, lane=(w_lo, w_hi))  # the lanes, not beyond


def population_looks(live, tab: Tableau) -> tuple[np.ndarray, list]:
    """Colours (outcome, elite, human mark) and short labels."""
    elite = live.elite_index
    colors, labels = [], []
    c = tab.info["center"]
    lift = tab.info["top"] * (1.0 + LABEL_LIFT)
    for i, h in enumerate(live.heads):
        ev = h.evaluation
        mark = live.marks[i] if i < len(live.marks) else None
        outcome = ev.outcome.value if ev is not None else "failed"
        colors.append(individual_color(outcome, i == elite, mark))
        fitness = None if tab.info.get("short_labels") else h.fitness
        labels.append((label_text(i, fitness, i == elite), tab.offsets[i] + np.array([c[0], c[1], lift])))
    return np.array(colors, np.uint8), labels


# ---- waiting, preview -------------------------------------------------------------------------
def waiting(run_id: int, body, physics, null_evaluation) -> Tableau | None:
    """A new run's body standing still (the first pose of its null-AI replay) until its
    first generation completes; None without a recorded null-AI."""
    ev = null_evaluation
    if ev is None or ev.frames is None or not len(ev.frames):
        return None
    geometry = segment_geometry(body, physics)
    still = ev.frames[:1]
    lo, hi = rest_box(still[0], geometry)
    tab = Tableau("waiting", geometry, [still], np.zeros((1, 3)), np.array([NEUTRAL_COLOR], np.uint8),
                  [(f"run {run_id}: generation 0 in flight", np.array([0.0, 0.0, hi[2] + 0.1]))],
                  ev.frame_dt or 0.02, (lo, hi), run_id)
    return lay_terrain(tab, body, physics)


def preview(body, physics, current=None) -> tuple[Tableau, str]:
    """The edited body at rest as DART builds it (real ``Episode(body).pose()``), and its
    caption; with ``current`` (the run's body) the two stand side by side, the edited one
    on the right. (A tableau's tracks share one geometry, so the pair is one track whose
    segments are both bodies'.)"""
    rest = rest_pose(body, physics)
    geometry = segment_geometry(body, physics)
    lo, hi = rest_box(rest, geometry)
    text = (f"preview: {body.name} — {len(body.segments)} segments, {len(body.joints)} joints,"
            f" {body.dof} DOF, {hi[2]:.2f} m tall")
    if current is None:
        tab = Tableau("preview", geometry, [rest[None]], np.zeros((1, 3)), np.array([NEUTRAL_COLOR], np.uint8),
                      [(text, np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2] * (1 + LABEL_LIFT)]))],
                      0.02, (lo, hi), info={"bodies": [list(body.order)]})
        return tab, text
    c_rest = rest_pose(current, physics)
    c_geometry = segment_geometry(current, physics)
    c_lo, c_hi = rest_box(c_rest, c_geometry)
    gap = 0.3 * max(hi[2], c_hi[2]) + 0.2
    shift = np.array([0.0, c_hi[1] - lo[1] + gap, 0.0])  # the edited body right of the current one
    moved = rest.copy()
    moved[:, :3] += shift.astype(np.float32)
    frame = np.concatenate([c_rest, moved])[None]
    all_lo, all_hi = np.minimum(c_lo, lo + shift), np.maximum(c_hi, hi + shift)
    labels = [(f"current: {current.name}, {len(current.segments)} segments, {c_hi[2]:.2f} m",
               np.array([(c_lo[0] + c_hi[0]) / 2, (c_lo[1] + c_hi[1]) / 2, c_hi[2] * (1 + LABEL_LIFT)])),
              (f"edited: {body.name}, {len(body.segments)} segments, {hi[2]:.2f} m",
               np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2] * (1 + LABEL_LIFT)]) + shift)]
    tab = Tableau("preview", c_geometry + geometry, [frame], np.zeros((1, 3)), np.array([NEUTRAL_COLOR], np.uint8),
                  labels, 0.02, (all_lo, all_hi), info={"segments": (len(c_geometry), len(geometry)),
                                                        "bodies": [list(current.order), list(body.order)]},
                  boxes=np.array([(c_lo, c_hi), (lo + shift, hi + shift)]))
    return tab, text + f", next to the current body ({current.name})"


# ---- showcase ----------------------------------------------------------------------------------
SHOWCASE_ELEVATION = 0.62  # rad (~35°): the filmstrips behind show above the two replays in front
STRIP_BEHIND = 3.0  # the filmstrips stand this many body heights behind the replays
ROW_BEHIND = 2.0  # and this many apart
STRIP_LINE = 7  # filmstrip poses in a line at most (a 10 s episode's 13 poses make two lines)


def showcase(run_id: int | None, generation: int | None, elite, stats, body, physics, null_frames,
             title: str | None = None, stopped_at: float | None = None) -> Tableau:
    """The elite of ``generation`` (``elite``: its Trajectory, re-simulated over the whole
    episode when possible) replaying alone at full size next to the null-AI's fall, with
    filmstrips of both at 0.8 s intervals behind them (Fig. 12/13). ``stopped_at`` (s) is
    where the elite's fitness evaluation stopped (§7.1.4): its filmstrip's poses after it
    are paler and the first of them says so. ``title`` replaces the elite's label (e.g. the
    bundled walker; ``stats`` then unused)."""
    idx, dt, frames = elite.index, elite.frame_dt, elite.frames
    geometry = segment_geometry(body, physics)
    lo, hi = rest_box(frames[0], geometry)
    size = hi - lo
    height = float(hi[2])
    tracks, offsets, colors, labels, boxes = [], [], [], [], []
    lift = np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, height * (1.0 + LABEL_LIFT)])

    def add(fr, off, color, label=None):
        off = np.asarray(off, float)
        tracks.append(fr)
        offsets.append(off)
        colors.append(color)
        b_lo, b_hi = posed_box(fr, geometry)  # where its poses really are (a walk, a fall): the camera frames them
        boxes.append((off + np.minimum(lo, b_lo), off + np.maximum(hi, b_hi)))
        if label:
            labels.append((label, off + lift))

    pair = size[1] / 2.0 + max(0.3 * height, 0.2)
    if title is None:
        title = f"elite #{idx}, generation {generation}: {stats.best:.3f}"
    if stopped_at is not None and stopped_at < (len(frames) - 1) * dt - 1e-9:
        title += f" · evaluation stopped at {stopped_at:.1f} s"
    add(frames, (0.0, -pair if null_frames is not None else 0.0, 0.0), ELITE_COLOR, title)
    if null_frames is not None:
        add(null_frames, (0.0, pair, 0.0), NULL_COLOR, "null-AI (motors off)")
    step = max(1, int(round(FILMSTRIP_DT / dt)))
    rows = [("elite", frames, ELITE_COLOR, stopped_at)]
    if null_frames is not None:
        rows.append(("null-AI", null_frames, NULL_COLOR, None))
    behind = STRIP_BEHIND * height + size[0]
    row_dx = max(2.0 * size[0], ROW_BEHIND * height)
    strip = max(0.8 * size[1], 0.5 * height, 0.4) + 0.15  # filmstrip poses may overlap a little
    line = 0
    for r, (name, fr, color, stop) in enumerate(rows):
        picks = list(range(0, len(fr), step))
        per = -(-len(picks) // -(-len(picks) // STRIP_LINE))  # lines of at most STRIP_LINE poses, evenly filled
        marked = False
        for j, k in enumerate(picks):
            if j and j % per == 0:
                line += 1
            y = (j % per - (per - 1) / 2.0) * strip
            after = stop is not None and k * dt > stop + 1e-9
            text = f"{name} t = {k * dt:.1f} s" if j == 0 else f"{k * dt:.1f} s" if r == 0 else None
            if after and not marked:  # (the times are the elite row's; the null-AI's row has the same)
                text, marked = f"{k * dt:.1f} s: after the stop", True
            add(fr[k:k + 1], (-behind - line * row_dx, y, 0.0), lighten(color, 0.6 if after else 0.15), text)
        line += 1
    offsets = np.array(offsets)
    tab = Tableau("showcase", geometry, tracks, offsets, np.array(colors, np.uint8), labels, dt,
                  (offsets.min(axis=0) + lo, offsets.max(axis=0) + hi), run_id, generation,
                  {"elevation": SHOWCASE_ELEVATION, "stopped_at": stopped_at}, np.array(boxes))
    replays = 2 if null_frames is not None else 1
    return lay_terrain(_declutter(tab, replays), body, physics, tracks=replays)


def _declutter(tab: Tableau, titles: int) -> Tableau:
    """Labels are drawn at a constant screen size, so the farther the camera (a long walk, a
    wide fall) the closer they crowd: the two replays move apart until their titles do not
    overlap (at most a few times: each move frames the camera anew). Then the filmstrips'
    captions: each row's first and the stop's mark are always kept; the elite's last pose
    (the episode's end) and then the others in time order are kept as long as none
    overlaps a caption already kept."""
    focal = framing.CANVAS_HEIGHT / 2.0 / np.tan(framing.DEFAULT_FOV / 2.0)
    for _ in range(4 if titles == 2 else 0):
        pos, look = camera_for(tab)
        (ta, pa), (tb, pb) = tab.labels[0], tab.labels[1]
        (a, b), depth = framing.project(np.array([pa, pb]), pos, look)
        ra, rb = framing.label_box(ta, a), framing.label_box(tb, b)
        over = ra[2] + framing.LABEL_GAP - rb[0]  # px the elite's title reaches into the null-AI's
        if over <= 0.0:
            break
        d = (over + 2.0) * float(depth.max()) / focal / 2.0  # m each way, at the titles' depth
        shift = np.array([[0.0, -d, 0.0], [0.0, d, 0.0]])
        tab.offsets[:2] += shift
        tab.boxes[:2] += shift[:, None, :]
        tab.labels[:2] = [(ta, pa + shift[0]), (tb, pb + shift[1])]
        tab.bounds = (np.minimum(tab.bounds[0], tab.boxes[:2, 0].min(axis=0)),
                      np.maximum(tab.bounds[1], tab.boxes[:2, 1].max(axis=0)))
    pos, look = camera_for(tab)
    texts = [t for t, _ in tab.labels]
    px = framing.project(np.array([p for _, p in tab.labels], float), pos, look)[0]
    rects = [framing.label_box(t, xy) for t, xy in zip(texts, px)]
    last = max(range(titles, len(texts)), key=lambda i: float(texts[i].split()[-2]) if " t = " not in texts[i]
               and texts[i].endswith(" s") else -1.0, default=None)  # the elite's last pose: the episode's end
    worth = sorted(range(titles, len(texts)), key=lambda i: (
        0 if " t = " in texts[i] else 1 if "after the stop" in texts[i] else 2 if i == last else 3, i))
    kept = list(range(titles)) + [i for i in worth if " t = " in texts[i] or "after the stop" in texts[i]]
    for i in worth[len(kept) - titles:]:  # (overlapping() gives pairs (earlier, later): the candidate is last)
        if all(j != len(kept) for _, j in framing.overlapping([rects[k] for k in kept] + [rects[i]])):
            kept.append(i)
    tab.labels = [tab.labels[i] for i in sorted(kept)]
    return tab


def camera_for(tab: Tableau, aspect: float = framing.DEFAULT_ASPECT, fov: float = framing.DEFAULT_FOV,
               panel: float = framing.PANEL_FRACTION) -> tuple[tuple, tuple]:
    """(position, look_at) of the closest camera that shows the whole tableau (every body's
    box and room for its label) left of the GUI panel of a canvas ``aspect`` wide with a
    vertical field of view ``fov`` (rad; viser's default 75°), looking from the front and
    above (:func:`app.viewer.framing.fit`)."""
    if tab.boxes is not None and len(tab.boxes):
        points = framing.layout_points(tab.boxes)
    else:
        points = framing.box_corners(*tab.bounds)
    if tab.labels:
        points = np.concatenate([points, np.array([p for _, p in tab.labels], float)])
    em = framing.LABEL_EM * tab.info.get("label_scale", framing.LABEL_SCALE) / framing.LABEL_SCALE
    return framing.fit(points, aspect, fov, panel, tab.info.get("elevation", framing.ELEVATION), top_px=1.6 * em)
