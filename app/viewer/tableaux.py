"""What the stage shows (SPEC §8), built from real DART output, never faked.

A :class:`Tableau` is a set of tracks (recorded poses of one body) with their offsets,
colours and labels. The builders here are pure: they take what the lab returned and give
a tableau, so the viewer builds them off every thread that matters (the event thread or
the view's worker) and the stage only swaps arrays.

* population (thesis §8, Fig. 14's runs): the current generation's heads side by side in
  rows of up to ten along y, spaced from the body's size, replaying their episodes in one
  loop as long as the longest; an episode that stopped early (dropped, rejected,
  stopped-late, failed) holds its last pose until the loop restarts;
* waiting: the new run's body at rest until its first generation completes;
* showcase (Fig. 12/13): a generation's elite alone next to the null-AI (all motors off),
  with filmstrips of both at 0.8 s intervals behind them. The null-AI's fitness evaluation
  stops when it drops below 75 % (§7.1.4); the showcase re-runs the same deterministic
  passive simulation to the end of the episode so the whole fall is shown;
* preview: an edited body at rest as DART builds it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.episode import Episode
from sim.world import segment_geometry

from .style import ELITE_COLOR, MARK_WORDS, NEUTRAL_COLOR, NULL_COLOR, individual_color, lighten

PER_ROW = 10
FILMSTRIP_DT = 0.8  # s between filmstrip poses, as in the thesis' figures


@dataclass
class Tableau:
    """Replays of one body (tracks), their colours and labels.

    ``frames[i]`` is track i's recorded poses (F_i, S, 7) (a single-frame track stands
    still), drawn translated by ``offsets[i]``."""

    kind: str  # population | showcase | preview | waiting
    geometry: list
    frames: list[np.ndarray]
    offsets: np.ndarray
    colors: np.ndarray
    labels: list[tuple[str, np.ndarray]]
    frame_dt: float
    bounds: tuple[np.ndarray, np.ndarray]  # (lo, hi) xyz of the whole layout, for grid and camera
    run_id: int | None = None
    generation: int | None = None
    info: dict = field(default_factory=dict)


def rest_box(frame: np.ndarray, geometry: list) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (lo, hi) of a rest pose (S, 7): segments axis-aligned, sized by ``geometry``."""
    sizes = np.array([np.asarray(s, float) for _, s in geometry]).reshape(-1, 3)
    p = frame[:, :3].astype(float)
    return (p - sizes / 2.0).min(axis=0), (p + sizes / 2.0).max(axis=0)


def grid_offsets(n: int, dx: float, dy: float) -> np.ndarray:
    """Rows of up to ``PER_ROW`` along y (index 0 leftmost seen from the front, +x), further
    rows behind (−x); centred on y = 0."""
    cols = min(n, PER_ROW)
    out = np.zeros((n, 3))
    for i in range(n):
        r, c = divmod(i, PER_ROW)
        out[i] = (-r * dx, (c - (cols - 1) / 2.0) * dy, 0.0)
    return out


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
def population(live, physics, selected: int | None = None) -> Tableau:
    """The heads of ``live`` (a LiveGeneration) side by side, coloured and labelled."""
    geometry = segment_geometry(live.body, physics)
    recorded = [h.evaluation.frames if h.evaluation is not None else None for h in live.heads]
    recorded = [f if f is not None and len(f) else None for f in recorded]
    first = next((f for f in recorded if f is not None), None)
    rest = first[:1] if first is not None else rest_pose(live.body, physics)[None]
    frames = [f if f is not None else rest for f in recorded]  # unrecorded: at rest
    lo, hi = rest_box(rest[0], geometry)
    size = hi - lo
    height = float(hi[2])
    dy = max(size[1], 0.5 * height, 0.4) * 1.25 + 0.25
    dx = max(size[0], 0.5 * height) + 1.2 * height + 0.5
    offsets = grid_offsets(len(frames), dx, dy)
    dt = next((h.evaluation.frame_dt for h in live.heads if h.evaluation is not None and h.evaluation.frame_dt),
              0.02)
    tab = Tableau("population", geometry, frames, offsets, np.zeros((len(frames), 3), np.uint8), [], dt,
                  (offsets.min(axis=0) + lo, offsets.max(axis=0) + hi), live.run_id, live.generation,
                  {"top": height, "center": (lo + hi) / 2.0})
    tab.colors, tab.labels = population_looks(live, tab, selected)
    return tab


def population_looks(live, tab: Tableau, selected: int | None) -> tuple[np.ndarray, list]:
    """Colours and labels of a population: outcome, elite ★, human mark, selection ▶."""
    elite = live.elite_index
    colors, labels = [], []
    c = tab.info["center"]
    for i, h in enumerate(live.heads):
        ev = h.evaluation
        mark = live.marks[i] if i < len(live.marks) else None
        outcome = ev.outcome.value if ev is not None else "failed"
        colors.append(individual_color(outcome, i == elite, mark, i == selected))
        text = f"#{i} {h.fitness:.3f}"
        if ev is not None and ev.outcome.value != "failed":  # how long it stayed up, how far it went
            text += f" · {ev.upright_s:.1f} s · {ev.forward_m:.1f} m"
        if i == elite:
            text += " ★ elite"
        if mark:
            text += f" · {MARK_WORDS.get(mark, mark)}"
        if i == selected:
            text = "▶ " + text
        labels.append((text, tab.offsets[i] + np.array([c[0], c[1], tab.info["top"] + 0.08])))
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
    return Tableau("waiting", geometry, [still], np.zeros((1, 3)), np.array([NEUTRAL_COLOR], np.uint8),
                   [(f"run {run_id}: generation 0 in flight", np.array([0.0, 0.0, hi[2] + 0.1]))],
                   ev.frame_dt or 0.02, (lo, hi), run_id)


def preview(body, physics) -> tuple[Tableau, str]:
    """The edited body at rest as DART builds it (real ``Episode(body).pose()``), and its caption."""
    rest = rest_pose(body, physics)
    geometry = segment_geometry(body, physics)
    lo, hi = rest_box(rest, geometry)
    text = (f"preview: {body.name} — {len(body.segments)} segments, {len(body.joints)} joints,"
            f" {body.dof} DOF, {hi[2]:.2f} m tall")
    tab = Tableau("preview", geometry, [rest[None]], np.zeros((1, 3)), np.array([NEUTRAL_COLOR], np.uint8),
                  [(text, np.array([0.0, 0.0, hi[2] + 0.1]))], 0.02, (lo, hi))
    return tab, text


# ---- showcase ----------------------------------------------------------------------------------
def showcase(run_id: int | None, generation: int | None, elite, stats, body, physics, null_frames,
             title: str | None = None) -> Tableau:
    """The elite of ``generation`` (``elite``: its Trajectory) replaying alone next to the
    null-AI's fall, with filmstrips of both at 0.8 s intervals (Fig. 12/13). ``title``
    replaces the elite's label (e.g. the bundled walker, ``stats`` then unused)."""
    idx, dt, frames = elite.index, elite.frame_dt, elite.frames
    geometry = segment_geometry(body, physics)
    lo, hi = rest_box(frames[0], geometry)
    size = hi - lo
    height = float(hi[2])
    w = max(size[1], 0.5 * height, 0.4) * 1.3 + 0.3
    tracks, offsets, colors, labels = [], [], [], []
    top = height + 0.1

    def add(fr, off, color, label=None):
        tracks.append(fr)
        offsets.append(np.asarray(off, float))
        colors.append(color)
        if label:
            labels.append((label, np.asarray(off, float) + np.array([0.0, 0.0, top])))

    add(frames, (0.0, -w * 0.6, 0.0), ELITE_COLOR,
        title or f"elite #{idx} of generation {generation}: fitness {stats.best:.3f}")
    if null_frames is not None:
        add(null_frames, (0.0, w * 0.6, 0.0), NULL_COLOR, "null-AI (motors off)")
    step = max(1, int(round(FILMSTRIP_DT / dt)))
    rows = [("elite", frames, ELITE_COLOR)] + ([("null-AI", null_frames, NULL_COLOR)] if null_frames is not None
                                               else [])
    row_dx = max(size[0], 0.5 * height) + 1.3 * height + 0.8
    strip = max(0.8 * size[1], 0.45 * height, 0.4) + 0.15  # filmstrip poses may overlap a little
    for r, (name, fr, color) in enumerate(rows):
        picks = list(range(0, len(fr), step))
        for j, k in enumerate(picks):
            y = (j - (len(picks) - 1) / 2.0) * strip
            add(fr[k:k + 1], (-(r + 1) * row_dx, y, 0.0), lighten(color, 0.15),
                f"{name} t = {k * dt:.1f} s" if j == 0 else f"{k * dt:.1f} s")
    offsets = np.array(offsets)
    return Tableau("showcase", geometry, tracks, offsets, np.array(colors, np.uint8), labels, dt,
                   (offsets.min(axis=0) + lo, offsets.max(axis=0) + hi), run_id, generation)


def camera_for(tab: Tableau) -> tuple[tuple, tuple]:
    """(position, look_at) that frames a tableau."""
    lo, hi = tab.bounds
    c = (lo + hi) / 2.0
    width = max(hi[1] - lo[1], 1.0)
    depth = max(hi[0] - lo[0], 0.5)
    height = max(hi[2], 0.5)
    # the showcase's rows stand behind each other: look at them more from above
    up, reach = (1.05, 0.55) if tab.kind == "showcase" else (0.45, 0.9)
    d = max(width * 0.75, min(depth * reach, width * 0.9), height * 2.2) + 1.0
    # look a little right of the centre: the GUI panel covers the right of the canvas
    look = (float(c[0]), float(c[1] + 0.22 * d), float(height * 0.4))
    pos = (float(c[0] + depth / 2 + d * 0.9), float(c[1] - d * 0.2), float(height * 0.5 + d * up))
    return pos, look
