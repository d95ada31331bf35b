"""The stage: the batched meshes, labels and ground of one scene, and the arrays they replay.

Drawing: all boxes of all individuals are ONE batched mesh (per-instance position,
orientation, per-axis scale and colour); spheres are another; capped cylinders one
batched mesh per distinct size (their caps must not be squashed). Per tableau the poses
are precomputed into arrays (F_max, N·S_group, 3|4), so an animation tick is one slice
assignment per batched mesh. Clicking a body reports it (viser 1.1.1 gives the batched
mesh's ``instance_index``; instance // segments-in-that-mesh is the track).

Each browser tab has its own stage on its own ``client.scene``: the
tableau it shows is shared (built once per generation), its colours, labels and the
selection's outline are the stage's own. The outline (:meth:`Stage.set_halo`) is the
selected track's segments drawn again, each grown by :data:`HALO_MARGIN` on every side,
back faces only, in :data:`~app.viewer.style.HALO_COLOR`: a rim around the body that keeps
its own colour, replayed with it. In a population (``info["labels_follow"]``) label i
follows track i: every tick moves it by the track's horizontal move since the loop's start
(its height stays), so the ★ and the fitness stay over their walker. :meth:`Stage.hit`
tells which track a ray from the camera meets, so a click on empty ground can be told from
a click on a body. Off flat ground the tableau's terrain (``tab.terrain``, :mod:`sim.terrain`)
is one more batched mesh of boxes, under every body's lane; the grid then lies just below its
lowest box.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from .meshes import ShapeGroup, add_terrain, shape_groups, signature, terrain_floor
from .framing import LABEL_SCALE
from .tableaux import Tableau, stack_tracks
from .style import GROUND_COLOR, HALO_COLOR, TERRAIN_COLOR

HALO_MARGIN = 0.025  # m the selection's outline stands out of each segment's surface
LABEL_STEP = 0.01  # m a following label moves before its new place is sent


class Stage:
    """The batched meshes, the labels and the ground of the scene, and the arrays they replay.

    :meth:`show` swaps in a tableau (meshes are rebuilt only when the shapes or the number
    of instances change); :meth:`tick` writes the poses of the frame due at a wall time."""

    def __init__(self, scene, atomic, on_pick):
        self.scene = scene  # viser's SceneApi: one browser tab's client.scene
        self.atomic = atomic  # the matching server.atomic / client.atomic
        self.on_pick = on_pick  # fn(track_index, client, segment: tree-order index in the geometry)
        self._lock = threading.RLock()
        self._meshes: list[tuple[ShapeGroup, object]] = []
        self._halo: list[tuple[ShapeGroup, object]] = []  # the selected track's outline, one mesh per group
        self._halo_track: int | None = None
        self._labels: list = []
        self._label_scale = LABEL_SCALE  # viser's font_screen_scale of the tableau's labels
        self._label_at: np.ndarray | None = None  # (N, 3) where each label stands at the loop's start
        self._label_drift: np.ndarray | None = None  # (F, N, 2) each track's horizontal move since frame 0
        self._label_sent: np.ndarray | None = None  # (N, 3) the positions last sent
        self._sig = None
        self._pos: list[np.ndarray] = []
        self._quat: list[np.ndarray] = []
        self._n_frames = 1
        self._stacked: np.ndarray | None = None  # (F, N, S, 7) of the tableau shown
        self._radii = np.zeros(0)  # (S,) bounding-sphere radius of each segment
        self._dt = 0.02
        self._t0 = time.perf_counter()
        self._last_k = -1
        self.tableau: Tableau | None = None
        self.instances = 0
        self._terrain = None  # the batched mesh of the terrain's boxes, or None (flat ground)
        self._terrain_shown: np.ndarray | None = None
        self.ground = scene.add_grid("/ground", width=10.0, height=10.0, plane="xy", cell_size=0.25,
                                            section_size=1.0, plane_color=GROUND_COLOR, plane_opacity=0.6)

    # ---- building ---------------------------------------------------------------------
    def _rebuild(self, groups: list[ShapeGroup], n: int, stacked: np.ndarray, colors: np.ndarray) -> None:
        for _, h in self._meshes:
            h.remove()
        self._meshes = []
        for g in groups:
            pos, quat = self._slices(stacked, g)
            scales = None if g.scales is None else np.tile(g.scales, (n, 1))
            h = self.scene.add_batched_meshes_simple(
                f"/lab/{g.key}", g.vertices, g.faces, batched_wxyzs=quat[0], batched_positions=pos[0],
                batched_scales=scales, batched_colors=np.repeat(colors, len(g.segments), axis=0),
                flat_shading=g.flat_shading, lod="off", cast_shadow=True, receive_shadow=True)
            h.on_click(self._click_handler(g))
            self._meshes.append((g, h))

    def _click_handler(self, g: ShapeGroup):
        """A click on instance i of this mesh: track i // segments-per-track, and the segment
        (its tree-order index in the tableau's geometry) that was clicked."""
        per_individual = len(g.segments)

        def handler(event) -> None:
            idx = event.instance_index
            if idx is None:
                return
            self.on_pick(int(idx) // per_individual, event.client, g.segments[int(idx) % per_individual])

        return handler

    @staticmethod
    def _slices(stacked: np.ndarray, g: ShapeGroup) -> tuple[np.ndarray, np.ndarray]:
        sub = stacked[:, :, g.segments]  # (F, N, Sb, 7)
        f = sub.shape[0]
        pos = np.ascontiguousarray(sub[..., :3].reshape(f, -1, 3))
        quat = np.ascontiguousarray(sub[..., 3:].reshape(f, -1, 4))
        return pos, quat

    def show(self, tab: Tableau, colors: np.ndarray | None = None, labels: list | None = None,
             halo: int | None = None) -> None:
        """Put ``tab`` on the stage with its own colours and labels, or the given ones, and
        track ``halo`` outlined (a tableau may be shown by several stages: it is never
        modified here)."""
        groups = shape_groups(tab.geometry)
        n = len(tab.frames)
        stacked = stack_tracks(tab.frames, tab.offsets)
        arrays = [self._slices(stacked, g) for g in groups]
        sig = signature(groups, n)
        with self._lock:
            if sig != self._sig:
                self._rebuild(groups, n, stacked, tab.colors)
                self._sig = sig
            self._pos = [a[0] for a in arrays]
            self._quat = [a[1] for a in arrays]
            self._n_frames = stacked.shape[0]
            self._stacked = stacked
            self._radii = np.array([np.linalg.norm(np.asarray(sz, float)) / 2.0 for _, sz in tab.geometry])
            self._dt = tab.frame_dt or 0.02
            self._t0 = time.perf_counter()
            self._last_k = -1
            self.tableau = tab
            self.instances = n * sum(len(g.segments) for g in groups)
            self._set_colors(tab.colors if colors is None else colors)
            self._label_scale = float(tab.info.get("label_scale", LABEL_SCALE))
            centre = stacked[:, :, :, :2].mean(axis=2)  # (F, N, 2): each track's horizontal centre
            self._label_drift = (centre - centre[:1]) if tab.info.get("labels_follow") else None
            self._set_labels(tab.labels if labels is None else labels)
            self.set_halo(halo)
            lo, hi = tab.bounds
            c = (lo + hi) / 2.0
            floor = self._set_terrain(tab.terrain)
            self.ground.position = (float(c[0]), float(c[1]), floor)
            self.ground.width = float(max(4.0, hi[0] - lo[0] + 3.0))
            self.ground.height = float(max(4.0, hi[1] - lo[1] + 3.0))
            self.tick(time.perf_counter())

    def _set_terrain(self, terrain: np.ndarray | None) -> float:
        """Draw the terrain's boxes ((T, 10): centre, wxyz, size) as one batched mesh (kept
        when unchanged); the grid's height: 0, or just below the lowest box."""
        if terrain is None or not len(terrain):
            if self._terrain is not None:
                self._terrain.remove()
            self._terrain, self._terrain_shown = None, None
            return 0.0
        t = np.asarray(terrain, np.float32)
        if self._terrain_shown is None or not np.array_equal(t, self._terrain_shown):
            if self._terrain is not None:
                self._terrain.remove()
            self._terrain = add_terrain(self.scene, t, TERRAIN_COLOR)
            self._terrain_shown = t
        return terrain_floor(t)

    @property
    def terrain_boxes(self) -> int:
        """How many terrain boxes the stage draws (0 on flat ground)."""
        return 0 if self._terrain_shown is None else len(self._terrain_shown)

    def _set_colors(self, colors: np.ndarray) -> None:
        for g, h in self._meshes:
            h.batched_colors = np.repeat(np.asarray(colors, np.uint8), len(g.segments), axis=0)

    def set_colors(self, colors: np.ndarray) -> None:
        with self._lock:
            self._set_colors(colors)

    @property
    def halo_track(self) -> int | None:
        """The track outlined as selected, or None."""
        return self._halo_track

    def set_halo(self, track: int | None) -> None:
        """Outline track ``track`` of the tableau shown (None: no outline)."""
        with self._lock:
            for _, h in self._halo:
                h.remove()
            self._halo, self._halo_track = [], None
            if track is None or not self._meshes or not 0 <= track < len(self.tableau.frames):
                return
            self._halo_track = track
            k = max(self._last_k, 0)
            for (g, _), pos, quat in zip(self._meshes, self._pos, self._quat):
                n = len(g.segments)
                if g.scales is not None:  # unit meshes scaled to each segment: the margin adds to its size
                    grow = np.asarray(g.scales, np.float32) + 2 * HALO_MARGIN
                else:  # meshes at their own size (capsules): scaled by the margin's share of their extent
                    extent = np.ptp(g.vertices, axis=0)
                    grow = np.tile((extent + 2 * HALO_MARGIN) / np.maximum(extent, 1e-6), (n, 1))
                sl = slice(track * n, (track + 1) * n)
                h = self.scene.add_batched_meshes_simple(
                    f"/lab/halo/{g.key}", g.vertices, g.faces, batched_wxyzs=quat[k % len(quat)][sl],
                    batched_positions=pos[k % len(pos)][sl], batched_scales=grow.astype(np.float32),
                    batched_colors=HALO_COLOR, flat_shading=True, side="back", lod="off",
                    cast_shadow=False, receive_shadow=False)
                self._halo.append((g, h))

    def _set_labels(self, labels: list[tuple[str, np.ndarray]]) -> None:
        """Labels at their places of the loop's start; with a tableau whose labels follow
        their tracks (label i over track i), where track i is in the frame on screen."""
        while len(self._labels) > len(labels):
            self._labels.pop().remove()
        self._label_at = np.array([np.asarray(pos, float) for _, pos in labels]).reshape(-1, 3)
        follow = self._label_drift is not None and self._label_drift.shape[1] == len(labels)
        shown = self._label_at.copy()
        if follow and self._last_k >= 0:
            shown[:, :2] += self._label_drift[self._last_k % len(self._label_drift)]
        self._label_sent = shown
        for i, (text, _) in enumerate(labels):
            p = tuple(float(v) for v in shown[i])
            if i < len(self._labels):
                h = self._labels[i]
                h.text = text
                h.position = p
                if h.font_screen_scale != self._label_scale:
                    h.font_screen_scale = self._label_scale
            else:
                self._labels.append(self.scene.add_label(f"/lab/labels/{i}", text, position=p, anchor="bottom-center",
                                                         font_screen_scale=self._label_scale))

    def set_labels(self, labels: list[tuple[str, np.ndarray]]) -> None:
        with self._lock:
            self._set_labels(labels)

    def hit(self, origin, direction) -> int | None:
        """The track whose segments (as bounding spheres, in the pose on screen) a ray
        meets first, or None: empty ground. viser's scene click carries only the ray."""
        with self._lock:
            if self._stacked is None or not len(self._radii):
                return None
            k = max(self._last_k, 0) % self._stacked.shape[0]
            centres = self._stacked[k, :, :, :3].astype(float)  # (N, S, 3)
        o = np.asarray(origin, float)
        d = np.asarray(direction, float)
        d = d / (np.linalg.norm(d) or 1.0)
        rel = centres - o
        t = rel @ d  # distance along the ray to the closest approach
        miss2 = (rel * rel).sum(axis=-1) - t * t
        inside = (miss2 <= self._radii[None, :] ** 2) & (t > 0)
        if not inside.any():
            return None
        t = np.where(inside, t, np.inf)
        return int(np.unravel_index(np.argmin(t), t.shape)[0])

    # ---- animation ------------------------------------------------------------------------
    def tick(self, now: float) -> bool:
        """Write the poses of the frame due at wall time ``now``; False if nothing to do."""
        with self._lock:
            if not self._meshes:
                return False
            k = int((now - self._t0) / self._dt) % self._n_frames
            if k == self._last_k:
                return True
            self._last_k = k
            with self.atomic():
                for (g, h), pos, quat in zip(self._meshes, self._pos, self._quat):
                    h.batched_positions = pos[k]
                    h.batched_wxyzs = quat[k]
                if self._halo_track is not None:
                    for ((g, h), pos, quat) in zip(self._halo, self._pos, self._quat):
                        sl = slice(self._halo_track * len(g.segments), (self._halo_track + 1) * len(g.segments))
                        h.batched_positions = pos[k][sl]
                        h.batched_wxyzs = quat[k][sl]
                self._move_labels(k)
            return True

    def _move_labels(self, k: int) -> None:
        """Each label over its track in frame ``k`` (a tableau whose labels follow), sent only
        for a label that moved more than :data:`LABEL_STEP` since it was last sent."""
        drift = self._label_drift
        if drift is None or self._label_at is None or drift.shape[1] != len(self._labels):
            return
        want = self._label_at.copy()
        want[:, :2] += drift[k % len(drift)]
        moved = np.abs(want - self._label_sent).max(axis=1) > LABEL_STEP
        for i in np.flatnonzero(moved):
            self._labels[i].position = tuple(float(v) for v in want[i])
        self._label_sent[moved] = want[moved]

    @property
    def loop_seconds(self) -> float:
        return self._n_frames * self._dt

    def close(self) -> None:
        with self._lock:
            for _, h in self._meshes:
                h.remove()
            for h in self._labels:
                h.remove()
            for _, h in self._halo:
                h.remove()
            self._meshes, self._labels, self._sig, self._halo, self._halo_track = [], [], None, [], None
            self._set_terrain(None)
            self.ground.remove()
