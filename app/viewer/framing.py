"""Where the camera stands and how a population is laid out so that it fills the canvas.

The camera is a pinhole looking from the front (+x) towards −x, tilted down by
:data:`ELEVATION`, with viser's default vertical field of view (75°, the initial camera of
``viser/_viser.py``) and a 16:10 canvas whose right part the GUI panel covers. For a fixed
viewing direction the closest camera that keeps every point inside a window of the image
is a small linear problem with a closed-form answer (:func:`fit`): three.js and viser
frame nothing for us, so it is written here. Labels are drawn at a constant screen size
(viser's screen-space labels: an em of ``12 · font_screen_scale`` CSS px), so whether two
of them overlap depends on the camera: :func:`label_box` estimates their rectangles and
:func:`overlapping` finds the pairs that touch.

A population is a grid (:func:`grid_offsets`): ``cols`` across (+y), rows behind (−x),
every other row shifted by half a cell so that a back row's bodies stand in the front
row's gaps. :func:`choose_columns` tries every column count and keeps the one whose
smallest body is projected largest with no two labels overlapping.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

DEFAULT_FOV = math.radians(75.0)  # viser's default vertical fov (viser/_viser.py: 75.0 * pi / 180)
DEFAULT_ASPECT = 1.6  # 16:10, e.g. 1280 x 800
CANVAS_HEIGHT = 800.0  # px, the height label sizes refer to (viser's REFERENCE_VIEWPORT_HEIGHT)
PANEL_FRACTION = 0.32  # viser's floating GUI panel (control_width "large") covers the right 410 of 1280 px
ELEVATION = math.radians(24.0)  # the camera looks down this much: back rows show above front rows
MARGIN = 0.01  # of the canvas on every free side
LABEL_SCALE = 0.8  # viser's font_screen_scale of the stage's labels
LABEL_EM = 12.0 * LABEL_SCALE  # CSS px (viser/client/src/label/LabelRenderer.tsx: SCREEN_EM_CSS_PX)
LABEL_GAP = 3.0  # px kept free between two labels


def basis(elevation: float = ELEVATION) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, up) of a camera looking towards −x, tilted down by ``elevation``."""
    c, s = math.cos(elevation), math.sin(elevation)
    forward = np.array([-c, 0.0, -s])
    right = np.array([0.0, 1.0, 0.0])
    return forward, right, np.cross(right, forward)


def fit(points: np.ndarray, aspect: float = DEFAULT_ASPECT, fov: float = DEFAULT_FOV, panel: float = PANEL_FRACTION,
        elevation: float = ELEVATION, top_px: float = 0.0) -> tuple[tuple, tuple]:
    """(position, look_at) of the closest camera looking along :func:`basis` that shows every
    point of ``points`` (N, 3) inside the canvas left of the panel, with ``top_px`` px kept
    free above the highest point (for its label).

    In camera coordinates a point is (x0 − sx, y0 − sy, z0 + t) for a camera moved by sx
    right, sy up and t back; "inside the window" is a ≤ x/z ≤ b and c ≤ y/z ≤ d, linear in
    (sx, t) and (sy, t), so the least t and the centring shifts have closed forms."""
    forward, right, up = basis(elevation)
    pts = np.asarray(points, float).reshape(-1, 3)
    o = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
    q = pts - o
    x0, y0, z0 = q @ right, q @ up, q @ forward
    tv = math.tan(fov / 2.0)
    th = tv * aspect
    a, b = -th * (1.0 - 2.0 * MARGIN), th * (1.0 - 2.0 * (panel + MARGIN / 2.0))
    c = -tv * (1.0 - 2.0 * MARGIN)
    d = tv * (1.0 - 2.0 * MARGIN - 2.0 * top_px / CANVAS_HEIGHT)
    t_h = (np.max(x0 - b * z0) - np.min(x0 - a * z0)) / (b - a)
    t_v = (np.max(y0 - d * z0) - np.min(y0 - c * z0)) / (d - c)
    t = max(t_h, t_v, float(np.max(0.5 - z0)))  # every point at least 0.5 in front of the camera
    sx = (np.max(x0 - b * (z0 + t)) + np.min(x0 - a * (z0 + t))) / 2.0
    sy = (np.max(y0 - d * (z0 + t)) + np.min(y0 - c * (z0 + t))) / 2.0
    look = o + sx * right + sy * up
    pos = look - t * forward
    return tuple(float(v) for v in pos), tuple(float(v) for v in look)


def project(points: np.ndarray, position, look_at, fov: float = DEFAULT_FOV, aspect: float = DEFAULT_ASPECT,
            height_px: float = CANVAS_HEIGHT, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection: (N, 2) pixel coordinates (x right, y down, origin top left) of a
    ``height_px`` tall canvas, and the depths (N,) along the view direction."""
    p = np.asarray(position, float)
    f = np.asarray(look_at, float) - p
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, float))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    q = np.asarray(points, float).reshape(-1, 3) - p
    z = q @ f
    tv = math.tan(fov / 2.0)
    w = height_px * aspect
    x = w / 2.0 * (1.0 + (q @ r) / (z * tv * aspect))
    y = height_px / 2.0 * (1.0 - (q @ u) / (z * tv))
    return np.stack([x, y], axis=1), z


def label_box(text: str, anchor_px) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) px of a label anchored bottom-centre at ``anchor_px``: a generous
    estimate of viser's glyph layout (digits ~0.6 em wide, line 1.2 em, 0.2-line padding)."""
    w = (0.66 * len(text) + 0.5) * LABEL_EM
    h = 1.6 * LABEL_EM
    x, y = float(anchor_px[0]), float(anchor_px[1])
    return x - w / 2.0, y - h, x + w / 2.0, y


def overlapping(boxes) -> list[tuple[int, int]]:
    """Pairs (i, j) of rectangles (x0, y0, x1, y1) closer than :data:`LABEL_GAP` px."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    g = LABEL_GAP / 2.0
    sep_x = (b[:, None, 2] + g <= b[None, :, 0] - g) | (b[None, :, 2] + g <= b[:, None, 0] - g)
    sep_y = (b[:, None, 3] + g <= b[None, :, 1] - g) | (b[None, :, 3] + g <= b[:, None, 1] - g)
    hit = ~(sep_x | sep_y)
    i, j = np.nonzero(np.triu(hit, 1))
    return list(zip(i.tolist(), j.tolist()))


def grid_offsets(n: int, cols: int, dx: float, dy: float, stagger: bool = True) -> np.ndarray:
    """``n`` offsets in rows of ``cols`` along y (index 0 leftmost seen from the front, +x),
    further rows behind (−x), with ``stagger`` every odd row shifted right by half a cell;
    centred on (0, 0) in y and x."""
    cols = max(1, min(cols, n))
    rows = -(-n // cols)
    shift = 0.5 if rows > 1 and stagger else 0.0
    out = np.zeros((n, 3))
    for i in range(n):
        r, c = divmod(i, cols)
        in_row = min(cols, n - r * cols)
        out[i, 0] = ((rows - 1) / 2.0 - r) * dx
        out[i, 1] = (c - (in_row - 1) / 2.0 + (shift / 2.0 if r % 2 else -shift / 2.0)) * dy
    return out


def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of an axis-aligned box."""
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], float)


def layout_points(boxes: np.ndarray) -> np.ndarray:
    """Every corner (N·8, 3) of per-body boxes (N, 2, 3)."""
    return np.concatenate([box_corners(lo, hi) for lo, hi in boxes])


def projected_heights(boxes: np.ndarray, position, look_at, fov: float = DEFAULT_FOV,
                      aspect: float = DEFAULT_ASPECT) -> np.ndarray:
    """Each box's (N, 2, 3) projected height in px on a :data:`CANVAS_HEIGHT` tall canvas."""
    px, _ = project(layout_points(boxes), position, look_at, fov, aspect)
    y = px[:, 1].reshape(len(boxes), 8)
    return y.max(axis=1) - y.min(axis=1)


def hidden(boxes: np.ndarray, position, look_at, fov: float = DEFAULT_FOV, aspect: float = DEFAULT_ASPECT,
           head: float = 0.35) -> float:
    """The largest share of a body's head (the top ``head`` of its projected box) that the
    projected box of a body nearer the camera covers (conservative: boxes, not segments)."""
    px, depth = project(layout_points(boxes), position, look_at, fov, aspect)
    px = px.reshape(len(boxes), 8, 2)
    x0, x1 = px[..., 0].min(axis=1), px[..., 0].max(axis=1)
    y0, y1 = px[..., 1].min(axis=1), px[..., 1].max(axis=1)
    d = depth.reshape(len(boxes), 8).mean(axis=1)
    hy1 = y0 + head * (y1 - y0)  # image y grows downwards: the head is at the top (y0)
    w = np.clip(np.minimum(x1[:, None], x1[None, :]) - np.maximum(x0[:, None], x0[None, :]), 0, None)
    h = np.clip(np.minimum(hy1[:, None], y1[None, :]) - np.maximum(y0[:, None], y0[None, :]), 0, None)
    share = w * h / np.maximum((x1 - x0) * (hy1 - y0), 1e-9)[:, None]
    share[~(d[None, :] < d[:, None] - 1e-6)] = 0.0  # only bodies nearer the camera hide
    return float(share.max()) if len(boxes) > 1 else 0.0


def label_boxes(labels, position, look_at, fov: float = DEFAULT_FOV, aspect: float = DEFAULT_ASPECT) -> list:
    """The estimated pixel rectangles of ``labels`` [(text, xyz)] seen from this camera."""
    if not labels:
        return []
    px, _ = project(np.array([p for _, p in labels]), position, look_at, fov, aspect)
    return [label_box(text, xy) for (text, _), xy in zip(labels, px)]


ELEVATIONS = (0.35, 0.55, 0.75, 0.95)  # rad: the camera tilts tried for a grid
ROW_SPACINGS = (0.3, 0.45, 0.65, 0.9, 1.3)  # body heights between rows, tried for a grid
FINE_ELEVATIONS = (0.35, 0.5, 0.6, 0.7, 0.8, 0.95)  # tried instead for populations up to FINE_UP_TO
FINE_ROW_SPACINGS = (0.45, 0.55, 0.65, 0.8, 1.0, 1.3)
FINE_UP_TO = 30  # (the search costs ~ n² per grid: a large population gets the coarse sets)
MAX_HIDDEN = 0.15  # of a body's head a nearer body may cover


def _score(boxes: np.ndarray, tops: np.ndarray, widths: np.ndarray, pos, look, fov: float, aspect: float):
    """(label pairs overlapping, excess head cover, smallest projected height) of one grid
    seen from one camera: the checks of :func:`overlapping`, :func:`hidden` and
    :func:`projected_heights` on one projection."""
    n = len(boxes)
    px, depth = project(np.concatenate([layout_points(boxes), tops]), pos, look, fov, aspect)
    corners, anchors = px[:8 * n].reshape(n, 8, 2), px[8 * n:]
    x0, x1 = corners[..., 0].min(axis=1), corners[..., 0].max(axis=1)
    y0, y1 = corners[..., 1].min(axis=1), corners[..., 1].max(axis=1)
    h = 1.6 * LABEL_EM
    labels = np.stack([anchors[:, 0] - widths / 2, anchors[:, 1] - h, anchors[:, 0] + widths / 2, anchors[:, 1]], 1)
    clashes = len(overlapping(labels))
    cover = 0.0
    if n > 1:
        d = depth[:8 * n].reshape(n, 8).mean(axis=1)
        hy1 = y0 + 0.35 * (y1 - y0)
        w = np.clip(np.minimum(x1[:, None], x1[None, :]) - np.maximum(x0[:, None], x0[None, :]), 0, None)
        hh = np.clip(np.minimum(hy1[:, None], y1[None, :]) - np.maximum(y0[:, None], y0[None, :]), 0, None)
        share = w * hh / np.maximum((x1 - x0) * (hy1 - y0), 1e-9)[:, None]
        share[~(d[None, :] < d[:, None] - 1e-6)] = 0.0
        cover = float(share.max())
    return clashes, max(0.0, cover - MAX_HIDDEN), float((y1 - y0).min())


def choose_grid(n: int, lo: np.ndarray, hi: np.ndarray, dy: float, label_texts, label_lift: float,
                min_dx: float = 0.0, room: tuple[float, float] = (0.0, 0.0), aspect: float = DEFAULT_ASPECT,
                fov: float = DEFAULT_FOV, panel: float = PANEL_FRACTION) -> tuple[tuple[int, float, float, bool], int, float]:
    """Memoised :func:`search_grid` (a pure function of its arguments; every generation of
    a run has the same body and count, so only its first pays the search, and a walking
    run's room grows in a few steps)."""
    return _search_cached(n, tuple(map(float, lo)), tuple(map(float, hi)), float(dy), tuple(label_texts),
                          float(label_lift), float(min_dx), tuple(map(float, room)), float(aspect), float(fov),
                          float(panel))


@lru_cache(maxsize=16)
def _search_cached(n, lo, hi, dy, label_texts, label_lift, min_dx, room, aspect, fov, panel):
    return search_grid(n, np.array(lo), np.array(hi), dy, label_texts, label_lift, min_dx, room, aspect, fov, panel)


def search_grid(n: int, lo: np.ndarray, hi: np.ndarray, dy: float, label_texts, label_lift: float,
                min_dx: float = 0.0, room: tuple[float, float] = (0.0, 0.0), aspect: float = DEFAULT_ASPECT,
                fov: float = DEFAULT_FOV, panel: float = PANEL_FRACTION) -> tuple[tuple[int, float, float, bool], int, float]:
    """((columns, row spacing, camera elevation, staggered), label pairs overlapping, the
    smallest body's projected height in px) of the
    grid of ``n`` bodies (rest box lo, hi; columns ``dy`` apart) that, framed by
    :func:`fit`, shows its smallest body largest with no two labels overlapping and no
    head hidden (:func:`hidden`) — or, if every grid fails, the one that fails least.
    ``room`` = (back, forward) m along x is each body's lane for its walk: the camera
    frames the lanes, the bodies are judged where they start.
    Tried: column counts from half to twice √n (and 1..4), rows :data:`ROW_SPACINGS` body
    heights apart (at least ``min_dx``), staggered or not, the camera tilted by
    :data:`ELEVATIONS` (the finer sets up to :data:`FINE_UP_TO` bodies)."""
    fine = n <= FINE_UP_TO
    spacings, elevations = (FINE_ROW_SPACINGS, FINE_ELEVATIONS) if fine else (ROW_SPACINGS, ELEVATIONS)
    height = float(hi[2] - lo[2])
    root = math.sqrt(n)
    best, best_key = (1, max(min_dx, height), ELEVATION, True), None
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2] + label_lift])
    widths = np.array([label_box(t, (0.0, 0.0))[2] * 2 for t in label_texts])
    narrow = set(range(1, min(n, 4) + 1)) if n <= 16 else set()
    columns = sorted(narrow | set(range(max(1, int(root / 2)), min(n, int(2 * root + 1)) + 1)))
    for cols in columns:
        for stagger in ((True, False) if n > cols else (False,)):
            for k in spacings if n > cols else spacings[:1]:
                dx = max(min_dx, k * height)
                off = grid_offsets(n, cols, dx, dy, stagger)
                boxes = np.stack([off + lo, off + hi], axis=1)
                points = layout_points(boxes)
                if room[0] or room[1]:
                    points = np.concatenate([points - [room[0], 0.0, 0.0], points + [room[1], 0.0, 0.0]])
                for elevation in elevations:
                    pos, look = fit(points, aspect, fov, panel, elevation, top_px=1.6 * LABEL_EM)
                    clashes, cover, size = _score(boxes, off + centre, widths, pos, look, fov, aspect)
                    key = (-clashes, -cover, size)
                    if best_key is None or key > best_key:
                        best, best_key = (cols, dx, elevation, stagger), key
    return best, -best_key[0], best_key[2]
