"""The lab's 3-D view (SPEC §8): the family heads replaying their real episodes, the elite
of any past generation, a filmstrip like the thesis' figures, the null-AI's fall, and
the body editor's preview — all DART output, never faked.

:class:`LabView` is what ``evolab serve`` builds: ``LabView(server, lab, token)``. It
subscribes to the :class:`~app.lab.service.Lab`, builds the GUI panels (:mod:`app.viewer.gui`) and runs
one animation thread.

Population (thesis §8, Fig. 14's runs): the current generation's heads stand side by
side on the ground in rows of up to ten along y, spaced from the body's size, and replay
their recorded episodes in one synchronised loop at real time. The loop lasts as long as
the longest episode; an individual whose episode stopped early (dropped, rejected,
stopped-late, failed) stays at its last recorded pose until the loop restarts.

Drawing: all boxes of all individuals are ONE batched mesh (per-instance position,
orientation, per-axis scale and colour); spheres are another; capped cylinders one
batched mesh per distinct size (their caps must not be squashed). Per generation the
poses are precomputed into arrays (F_max, N·S_group, 3|4), so an animation tick is one
slice assignment per batched mesh. The tick rate is measured server-side
(:attr:`LabView.tick_hz`, also shown in the Run panel).

Colour = outcome (completed blue, dropped slate, rejected red, stopped-late orange,
failed black); the elite (best fitness, ``stats["elite_index"]``) gold with a ★ in its
label; a human mark overrides both (favoured green, made elite purple, vetoed white);
the selected individual is lightened and its label marked ▶. A label per individual
gives its family index, fitness and mark.

Clicking a body selects it (viser 1.1.1 reports the batched mesh's ``instance_index``;
instance // segments-in-that-mesh is the individual). A selection belongs to the
generation on screen and is cleared when the next generation arrives.

Showcase (Fig. 12/13): the elite of a chosen generation alone at full size, replaying,
next to the null-AI (all motors off), with filmstrips of both at 0.8 s intervals behind
them. The null-AI's fitness evaluation stops when it drops below 75 % (§7.1.4); the
showcase re-runs the same deterministic passive simulation (sim.rollout, motors off) to
the end of the episode so the whole fall is shown.

Threads: lab events arrive on the evolution thread and only swap precomputed arrays and
assign handles; every slow lab call from the GUI (restart, preview, showcase loading)
runs on one background worker; the animation thread only slices arrays.
"""

from __future__ import annotations

import secrets
import threading
import time
import traceback
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .meshes import ShapeGroup, shape_groups, signature
from .style import ELITE_COLOR, MARK_COLORS, MARK_WORDS, NEUTRAL_COLOR, NULL_COLOR, OUTCOME_COLORS

PER_ROW = 10
FILMSTRIP_DT = 0.8  # s between filmstrip poses, as in the thesis' figures


def _lighten(c, amount: float = 0.5) -> tuple[int, int, int]:
    return tuple(int(round(v + (255 - v) * amount)) for v in c)


def individual_color(outcome: str, elite: bool, mark: str | None, selected: bool) -> tuple[int, int, int]:
    """Outcome as base colour, the elite gold, a human mark overriding both."""
    c = OUTCOME_COLORS.get(outcome, NEUTRAL_COLOR)
    if elite:
        c = ELITE_COLOR
    if mark in MARK_COLORS:
        c = MARK_COLORS[mark]
    return _lighten(c) if selected else c


@dataclass
class Tableau:
    """What the stage shows: replays of one body (tracks), their colours and labels.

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


def grid_offsets(n: int, dx: float, dy: float, per_row: int = PER_ROW) -> np.ndarray:
    """Rows of up to ``per_row`` along y (index 0 leftmost seen from the front, +x), further
    rows behind (−x); centred on y = 0."""
    cols = min(n, per_row)
    out = np.zeros((n, 3))
    for i in range(n):
        r, c = divmod(i, per_row)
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


class Stage:
    """The batched meshes, the labels and the ground of the scene, and the arrays they replay.

    :meth:`show` swaps in a tableau (meshes are rebuilt only when the shapes or the number
    of instances change); :meth:`tick` writes the poses of the frame due at a wall time."""

    def __init__(self, server, on_pick):
        self.server = server
        self.on_pick = on_pick  # fn(track_index, client)
        self._lock = threading.RLock()
        self._meshes: list[tuple[ShapeGroup, object]] = []
        self._labels: list = []
        self._sig = None
        self._pos: list[np.ndarray] = []
        self._quat: list[np.ndarray] = []
        self._n_frames = 1
        self._dt = 0.02
        self._t0 = time.perf_counter()
        self._last_k = -1
        self.tableau: Tableau | None = None
        self.instances = 0
        self.ground = server.scene.add_grid("/ground", width=10.0, height=10.0, plane="xy", cell_size=0.25,
                                            section_size=1.0, plane_color=(236, 239, 241), plane_opacity=0.6)

    # ---- building ---------------------------------------------------------------------
    def _rebuild(self, groups: list[ShapeGroup], n: int, stacked: np.ndarray, colors: np.ndarray) -> None:
        for _, h in self._meshes:
            h.remove()
        self._meshes = []
        for g in groups:
            pos, quat = self._slices(stacked, g)
            scales = None if g.scales is None else np.tile(g.scales, (n, 1))
            h = self.server.scene.add_batched_meshes_simple(
                f"/lab/{g.key}", g.vertices, g.faces, batched_wxyzs=quat[0], batched_positions=pos[0],
                batched_scales=scales, batched_colors=np.repeat(colors, len(g.segments), axis=0),
                flat_shading=g.flat_shading, lod="off", cast_shadow=True, receive_shadow=True)
            h.on_click(self._click_handler(len(g.segments)))
            self._meshes.append((g, h))

    def _click_handler(self, per_individual: int):
        def handler(event) -> None:
            idx = event.instance_index
            if idx is None:
                return
            self.on_pick(int(idx) // per_individual, event.client)

        return handler

    @staticmethod
    def _slices(stacked: np.ndarray, g: ShapeGroup) -> tuple[np.ndarray, np.ndarray]:
        sub = stacked[:, :, g.segments]  # (F, N, Sb, 7)
        f = sub.shape[0]
        pos = np.ascontiguousarray(sub[..., :3].reshape(f, -1, 3))
        quat = np.ascontiguousarray(sub[..., 3:].reshape(f, -1, 4))
        return pos, quat

    def show(self, tab: Tableau) -> None:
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
            self._dt = tab.frame_dt or 0.02
            self._t0 = time.perf_counter()
            self._last_k = -1
            self.tableau = tab
            self.instances = n * sum(len(g.segments) for g in groups)
            self._set_colors(tab.colors)
            self._set_labels(tab.labels)
            lo, hi = tab.bounds
            c = (lo + hi) / 2.0
            self.ground.position = (float(c[0]), float(c[1]), 0.0)
            self.ground.width = float(max(4.0, hi[0] - lo[0] + 3.0))
            self.ground.height = float(max(4.0, hi[1] - lo[1] + 3.0))
            self.tick(time.perf_counter())

    def _set_colors(self, colors: np.ndarray) -> None:
        for g, h in self._meshes:
            h.batched_colors = np.repeat(np.asarray(colors, np.uint8), len(g.segments), axis=0)

    def set_colors(self, colors: np.ndarray) -> None:
        with self._lock:
            if self.tableau is not None:
                self.tableau.colors = colors
            self._set_colors(colors)

    def _set_labels(self, labels: list[tuple[str, np.ndarray]]) -> None:
        while len(self._labels) > len(labels):
            self._labels.pop().remove()
        for i, (text, pos) in enumerate(labels):
            p = tuple(float(v) for v in pos)
            if i < len(self._labels):
                self._labels[i].text = text
                self._labels[i].position = p
            else:
                self._labels.append(self.server.scene.add_label(f"/lab/labels/{i}", text, position=p,
                                                                anchor="bottom-center", font_screen_scale=0.8))

    def set_labels(self, labels: list[tuple[str, np.ndarray]]) -> None:
        with self._lock:
            if self.tableau is not None:
                self.tableau.labels = labels
            self._set_labels(labels)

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
            with self.server.atomic():
                for (g, h), pos, quat in zip(self._meshes, self._pos, self._quat):
                    h.batched_positions = pos[k]
                    h.batched_wxyzs = quat[k]
            return True

    @property
    def loop_seconds(self) -> float:
        return self._n_frames * self._dt

    def close(self) -> None:
        with self._lock:
            for _, h in self._meshes:
                h.remove()
            for h in self._labels:
                h.remove()
            self._meshes, self._labels, self._sig = [], [], None


class LabView:
    """The Viser lab on a :class:`~app.lab.service.Lab`: scene, animation and GUI (SPEC §8).

    Attributes tests and tools may read: ``selected`` (index in the shown generation, or
    None), ``selected_generation``, ``tick_hz`` (measured animation rate), ``view``
    (population | showcase | preview | waiting), ``stage`` (its ``tableau`` and
    ``instances``), ``gui`` (the :class:`~app.viewer.gui.LabGui` handles)."""

    def __init__(self, server, lab, token: str | None = None, fps: float = 40.0):
        from .gui import LabGui

        self.server = server
        self.lab = lab
        self.token = token
        self.fps = float(fps)
        self.selected: int | None = None
        self.selected_generation: int | None = None
        self.tick_hz = 0.0
        self.view = "waiting"
        self.live = None
        self.population: Tableau | None = None
        self._closed = False
        self._stop = threading.Event()
        self._lock = threading.RLock()
        self._work = ThreadPoolExecutor(max_workers=1, thread_name_prefix="evolab-view")
        self._tokens: dict[int, object] = {}
        self._last_progress = 0.0
        self._camera_key = None
        server.scene.set_up_direction("+z")
        server.scene.configure_environment_map("warehouse", environment_intensity=0.45)
        self.stage = Stage(server, self._on_pick)
        self.gui = LabGui(server, self)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(lambda client: self._tokens.pop(client.client_id, None))
        lab.subscribe(self._on_event)
        self._thread = threading.Thread(target=self._animate, name="evolab-animation", daemon=True)
        self._thread.start()

    # ---- lifecycle -----------------------------------------------------------------------
    def close(self) -> None:
        """Stop the animation thread and the background worker (the lab keeps running)."""
        self._closed = True
        self._stop.set()
        self._thread.join(2.0)
        self._work.shutdown(wait=False, cancel_futures=True)

    def _on_connect(self, client) -> None:
        if self.token is not None:
            self._tokens[client.client_id] = client.gui.add_text(
                "token", "", hint="this lab is reachable from the network: type its token to make changes",
                order=-100)
        tab = self.stage.tableau
        if tab is not None:
            pos, look = self._camera_for(tab)
            client.camera.position = pos
            client.camera.look_at = look

    # ---- the animation thread ----------------------------------------------------------------
    def _animate(self) -> None:
        period = 1.0 / self.fps
        stamps: deque[float] = deque()
        shown = 0.0
        nxt = time.perf_counter()
        while not self._stop.is_set():
            now = time.perf_counter()
            try:
                if self.stage.tick(now):
                    stamps.append(now)
            except Exception:  # never let a bad frame stop the animation
                traceback.print_exc()
            while stamps and now - stamps[0] > 2.0:
                stamps.popleft()
            if len(stamps) > 1 and stamps[-1] > stamps[0]:
                self.tick_hz = (len(stamps) - 1) / (stamps[-1] - stamps[0])
            if now - shown > 1.0:
                shown = now
                self.gui.show_rate(self.tick_hz, self.stage.instances, self.stage.loop_seconds)
            nxt += period
            delay = nxt - time.perf_counter()
            if delay < -period:  # fell behind (a long pause): don't burst to catch up
                nxt = time.perf_counter()
                delay = 0.0
            if delay > 0:
                self._stop.wait(delay)

    # ---- lab events (evolution thread) ------------------------------------------------------------
    def _on_event(self, event: str, *args) -> None:
        if self._closed:
            return
        if event == "generation":
            self._on_generation(args[0])
        elif event == "marks":
            self._on_marks(*args)
        elif event == "progress":
            self._on_progress(*args)
        elif event == "status":
            self.gui.show_status(self.lab.run_info())
        elif event == "run":
            self._on_run(args[0])

    def _on_run(self, run_id: int) -> None:
        """A new (or resumed) run: until its first generation, its body stands at rest."""
        with self._lock:
            self.live = None
            self.population = None
            self.selected = self.selected_generation = None
            ev = getattr(self.lab.runner, "null_evaluation", None)
            if ev is not None and ev.frames is not None and len(ev.frames):
                geometry = self._geometry(self.lab.body)
                still = ev.frames[:1]
                lo, hi = rest_box(still[0], geometry)
                self.population = Tableau(
                    "waiting", geometry, [still], np.zeros((1, 3)), np.array([NEUTRAL_COLOR], np.uint8),
                    [(f"run {run_id}: generation 0 in flight", np.array([0.0, 0.0, hi[2] + 0.1]))],
                    ev.frame_dt or 0.02, (lo, hi), run_id)
                if self.view in ("population", "waiting"):
                    self.view = "waiting"
                    self._show(self.population)
        self.gui.on_run(run_id)

    def _on_generation(self, live) -> None:
        with self._lock:
            self.live = live
            self.selected = self.selected_generation = None
            tab = self.population_tableau(live)
            self.population = tab
            if self.view in ("population", "waiting"):
                self.view = "population"
                self._show(tab)
        self.gui.on_generation(live)

    def _on_marks(self, generation: int, index: int, action: str) -> None:
        with self._lock:
            live = self.live
            if live is None or live.generation != generation:
                return
            self._recolor()
        self.gui.show_history()
        self.gui.show_selected()

    def _on_progress(self, generation: int, done: int, total: int, elapsed: float) -> None:
        now = time.perf_counter()
        if done < total and now - self._last_progress < 0.25:
            return
        self._last_progress = now
        self.gui.show_progress(generation, done, total, elapsed)

    # ---- tableaux ------------------------------------------------------------------------------------
    def _physics(self):
        from sim.settings import PhysicsSettings

        runner = self.lab.runner
        return runner.config.physics if runner is not None else PhysicsSettings()

    def _geometry(self, body, physics=None):
        from sim.world import segment_geometry

        return segment_geometry(body, physics or self._physics())

    def population_tableau(self, live) -> Tableau:
        """The heads of ``live`` side by side (rows of up to ten), coloured and labelled."""
        geometry = self._geometry(live.body)
        recorded = [h.evaluation.frames if h.evaluation is not None else None for h in live.heads]
        recorded = [f if f is not None and len(f) else None for f in recorded]
        first = next((f for f in recorded if f is not None), None)
        rest = first[:1] if first is not None else self._rest_pose(live.body)[None]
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
        tab.colors, tab.labels = self._population_looks(live, tab)
        return tab

    def _population_looks(self, live, tab: Tableau):
        elite = live.stats.get("elite_index") if live.stats else None
        if elite is None and live.heads:
            elite = int(np.argmax([h.fitness for h in live.heads]))
        colors, labels = [], []
        selected = self.selected if self.selected_generation == live.generation else None
        c = tab.info["center"]
        for i, h in enumerate(live.heads):
            ev = h.evaluation
            mark = live.marks[i] if i < len(live.marks) else None
            outcome = ev.outcome.value if ev is not None else "failed"
            colors.append(individual_color(outcome, i == elite, mark, i == selected))
            text = f"#{i} {h.fitness:.3f}"
            if i == elite:
                text += " ★ elite"
            if mark:
                text += f" · {MARK_WORDS.get(mark, mark)}"
            if i == selected:
                text = "▶ " + text
            labels.append((text, tab.offsets[i] + np.array([c[0], c[1], tab.info["top"] + 0.08])))
        return np.array(colors, np.uint8), labels

    def _recolor(self) -> None:
        live, tab = self.live, self.population
        if live is None or tab is None:
            return
        tab.colors, tab.labels = self._population_looks(live, tab)
        if self.stage.tableau is tab:
            self.stage.set_colors(tab.colors)
            self.stage.set_labels(tab.labels)

    def _rest_pose(self, body) -> np.ndarray:
        """The body at rest as DART builds it: (S, 7) positions + wxyz."""
        from sim.episode import Episode

        pos, quat = Episode(body, self._physics()).pose()
        return np.concatenate([pos, quat], axis=1).astype(np.float32)

    def _camera_for(self, tab: Tableau) -> tuple[tuple, tuple]:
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

    def _show(self, tab: Tableau, move_camera: bool = False) -> None:
        """Put ``tab`` on the stage. Cameras are moved only when the layout changes (a new
        run or body, the showcase, the preview), never between generations of one run."""
        self.stage.show(tab)
        key = (tab.kind, len(tab.frames), tuple(np.round(np.concatenate(tab.bounds), 1)))
        if key != self._camera_key or move_camera:
            self._camera_key = key
            pos, look = self._camera_for(tab)
            self.server.initial_camera.position = pos
            self.server.initial_camera.look_at = look
            for cl in list(self.server.get_clients().values()):
                cl.camera.position = pos
                cl.camera.look_at = look
        self.gui.show_view(self.view)

    # ---- selection ------------------------------------------------------------------------------------
    def _on_pick(self, index: int, client=None) -> None:
        with self._lock:
            if self.view != "population" or self.live is None or not 0 <= index < len(self.live.heads):
                return
            self.selected, self.selected_generation = index, self.live.generation
            self._recolor()
        self.gui.show_selected()

    def select(self, index: int | None) -> None:
        """Select individual ``index`` of the shown generation (None: clear), as a click does."""
        if index is None:
            with self._lock:
                self.selected = self.selected_generation = None
                self._recolor()
            self.gui.show_selected()
        else:
            self._on_pick(index)

    def mark_selected(self, action: str) -> str:
        """Apply a human action (favour / elite / veto / clear) to the selected individual."""
        with self._lock:
            live, index, gen = self.live, self.selected, self.selected_generation
        if live is None or index is None or gen != live.generation:
            return "select an individual first: click one in the scene"
        self.lab.select(live.run_id, live.generation, index, action)
        if action == "clear":
            return f"cleared the mark of #{index} (generation {live.generation})"
        return (f"{MARK_WORDS[action]} #{index} of generation {live.generation}; "
                f"applies when generation {live.generation + 1} is bred")

    # ---- views ---------------------------------------------------------------------------------------
    def back_to_population(self) -> None:
        with self._lock:
            tab = self.population
            self.view = "waiting" if tab is None or tab.kind == "waiting" else "population"
            if tab is not None:
                self._show(tab, move_camera=True)
            else:
                self.gui.show_view(self.view)
        self.gui.message.content = ""

    def showcase(self, generation: int) -> str:
        """The elite of ``generation`` (current run) replaying alone next to the null-AI's
        fall, with filmstrips of both at 0.8 s intervals (Fig. 12/13). Slow: call it off the
        GUI thread."""
        lab = self.lab
        runner = lab.runner
        if runner is None:
            return "the lab is starting"
        run_id = runner.run_id
        gens = lab.store.generations(run_id)
        if not gens:
            return "no generation is complete yet"
        if not 0 <= generation < len(gens):
            return f"run {run_id} has generations 0..{len(gens) - 1}"
        traj = lab.store.trajectory(run_id, generation, kind="elite")
        if traj is None:
            return f"generation {generation} has no recorded elite trajectory"
        idx, dt, frames = traj
        body = lab.body
        physics = self._physics()
        geometry = self._geometry(body, physics)
        null = self.null_fall(body, physics, dt)
        lo, hi = rest_box(frames[0], geometry)
        size = hi - lo
        height = float(hi[2])
        w = max(size[1], 0.5 * height, 0.4) * 1.3 + 0.3
        tracks, offsets, colors, labels = [], [], [], []
        st = gens[generation]
        top = height + 0.1

        def add(fr, off, color, label=None):
            tracks.append(fr)
            offsets.append(np.asarray(off, float))
            colors.append(color)
            if label:
                labels.append((label, np.asarray(off, float) + np.array([0.0, 0.0, top])))

        add(frames, (0.0, -w * 0.6, 0.0), ELITE_COLOR,
            f"elite #{idx} of generation {generation}: fitness {st['best']:.3f}")
        if null is not None:
            add(null, (0.0, w * 0.6, 0.0), NULL_COLOR, "null-AI (motors off)")
        step = max(1, int(round(FILMSTRIP_DT / dt)))
        rows = [("elite", frames, ELITE_COLOR)] + ([("null-AI", null, NULL_COLOR)] if null is not None else [])
        row_dx = max(size[0], 0.5 * height) + 1.3 * height + 0.8
        strip = max(0.8 * size[1], 0.45 * height, 0.4) + 0.15  # filmstrip poses may overlap a little
        for r, (name, fr, color) in enumerate(rows):
            picks = list(range(0, len(fr), step))
            for j, k in enumerate(picks):
                y = (j - (len(picks) - 1) / 2.0) * strip
                add(fr[k:k + 1], (-(r + 1) * row_dx, y, 0.0), _lighten(color, 0.15),
                    f"{name} t = {k * dt:.1f} s" if j == 0 else f"{k * dt:.1f} s")
        offsets = np.array(offsets)
        tab = Tableau("showcase", geometry, tracks, offsets, np.array(colors, np.uint8), labels, dt,
                      (offsets.min(axis=0) + lo, offsets.max(axis=0) + hi), run_id, generation)
        with self._lock:
            self.view = "showcase"
            self._show(tab, move_camera=True)
        return (f"elite #{idx} of generation {generation} (fitness {st['best']:.3f}) next to the null-AI;"
                f" filmstrips every {FILMSTRIP_DT} s behind them")

    def null_fall(self, body, physics, frame_dt: float) -> np.ndarray | None:
        """The null-AI (all motors off) simulated for the whole episode, poses every
        ``frame_dt`` — the same deterministic simulation as its fitness evaluation, which
        stops at the drop (§7.1.4)."""
        from sim.controllers import NoneController
        from sim.episode import Episode
        from sim.rollout import run

        try:
            every = max(1, int(round(frame_dt / physics.control_dt)))
            ep = Episode(body, physics)
            r = run(ep, NoneController(), record_every=every)
            return ep.poses_from_positions(r.positions)
        except Exception:  # show what was recorded rather than nothing
            traceback.print_exc()
            ev = getattr(self.lab.runner, "null_evaluation", None)
            return None if ev is None else ev.frames

    def preview(self, body) -> str:
        """The edited body at rest as DART builds it (real ``Episode(body).pose()``)."""
        physics = self._physics()
        rest = self._rest_pose(body)
        geometry = self._geometry(body, physics)
        lo, hi = rest_box(rest, geometry)
        text = (f"preview: {body.name} — {len(body.segments)} segments, {len(body.joints)} joints,"
                f" {body.dof} DOF, {hi[2]:.2f} m tall")
        tab = Tableau("preview", geometry, [rest[None]], np.zeros((1, 3)), np.array([NEUTRAL_COLOR], np.uint8),
                      [(text, np.array([0.0, 0.0, hi[2] + 0.1]))], 0.02, (lo, hi))
        with self._lock:
            self.view = "preview"
            self._show(tab, move_camera=True)
        return text

    # ---- token ---------------------------------------------------------------------------------------
    def allowed(self, client_id: int | None) -> bool:
        """True if state-changing controls may act for this client (no token, or it typed it)."""
        if self.token is None:
            return True
        h = self._tokens.get(client_id) if client_id is not None else None
        given = h.value if h is not None else ""
        return secrets.compare_digest(given.encode("utf-8"), self.token.encode("utf-8"))

    def submit(self, fn, *args):
        """Run ``fn(*args)`` on the view's background worker (slow lab calls)."""
        return self._work.submit(fn, *args)
