"""The showcase's tableaux (Fig. 12/13), built from what the lab re-simulates.

:func:`elite_showcase` asks the lab for a generation's elite over the whole episode
(:meth:`~app.lab.Lab.elite_full`: the genome re-simulated in a child process past the
point where its fitness evaluation stopped, §7.1.4) and the null-AI's whole fall; if that
cannot run, the stored replay (which ends where the evaluation stopped) and the null-AI's
evaluation frames are shown instead, and the message says so. :func:`walker_showcase`
does the same for the bundled walker. :func:`push_showcase` (*push it*) shows a stored
individual's whole episode re-simulated with a push (:meth:`~app.lab.Lab.push_replay`),
alone with its filmstrip, the push marked by a :class:`PushMarker`: an arrow at the pushed
(base) segment pointing the way it was pushed, drawn around the push time. All are slow
(seconds): call them off the GUI thread. Each returns ``(tableau, message)`` (the push also
its marker); a message alone (tableau None) says why there is nothing to show.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ..lab import LabError, Trajectory
from . import tableaux
from .style import PUSH_COLOR

MARK_BEFORE = 0.4  # s: the push arrow appears this long before the push
MARK_AFTER = 0.8  # s: and stays this long after it
ARROW_M_PER_MPS = 0.3  # the arrow's length per m/s of push, within ARROW_LENGTH
ARROW_LENGTH = (0.35, 1.2)  # m


def elite_showcase(lab, run_id: int | None, generation: int) -> tuple[tableaux.Tableau | None, str]:
    """The elite of ``generation`` of run ``run_id`` (default: the current run) alone at full
    size next to the null-AI, with whole-episode filmstrips of both."""
    run_id = lab.current_run_id if run_id is None else run_id
    if run_id is None:
        return None, "the lab is starting"
    gens = lab.generations(run_id)
    if not gens:
        return None, "no generation is complete yet"
    if not 0 <= generation < len(gens):
        return None, f"run {run_id} has generations 0..{len(gens) - 1}"
    stored = lab.elite_trajectory(run_id, generation)
    if stored is None:
        return None, f"generation {generation} has no recorded elite trajectory"
    st = gens[generation]
    note = ""
    try:
        r = lab.elite_full(run_id, generation, frame_dt=stored.frame_dt)
        elite, body, physics, fall, stopped = Trajectory(stored.index, r.frame_dt, r.frames), r.body, r.physics, \
            r.null_frames, r.stopped_at
    except LabError as e:  # the stored replay (to where the evaluation stopped) rather than nothing
        print(f"evolab: showcase: {e}", file=sys.stderr)
        note = f" (the re-simulation failed: {e}; showing the evaluation's own replay)"
        elite, stopped = stored, None
        body, physics = lab.current_body(), lab.physics()
        null = lab.null_evaluation()
        fall = None if null is None else null.frames
    tab = tableaux.showcase(run_id, generation, elite, st, body, physics, fall, stopped_at=stopped)
    ends = (len(elite.frames) - 1) * elite.frame_dt
    stop = (f"; its evaluation stopped at {stopped:.1f} s, the paler poses after it are re-simulated"
            if stopped is not None and stopped < ends - 1e-9 else "")
    return tab, (f"elite #{elite.index} of generation {generation} (fitness {st.best:.3f}) next to the null-AI over"
                 f" the whole {ends:.1f} s episode{stop}; filmstrips every {tableaux.FILMSTRIP_DT} s behind"
                 f" them{note}")


def walker_showcase(lab) -> tuple[tableaux.Tableau, str]:
    """The bundled walker (bodies/walker.genome.json) over its whole episode next to the
    null-AI's fall, with filmstrips of both."""
    r = lab.bundled_walker()
    label = (f"{r.title}: {r.upright_s:.1f} s upright · {r.forward_m:.1f} m" if r.upright_s is not None
             else r.title)
    tab = tableaux.showcase(None, None, Trajectory(0, r.frame_dt, r.frames), None, r.body, r.physics,
                            r.null_frames, title=label)
    return tab, (f"{r.title}: fitness {r.fitness:.3f}, {r.upright_s:.1f} s upright, {r.forward_m:.2f} m forward"
                 f" in {r.seconds:.0f} s, next to the null-AI; filmstrips every {tableaux.FILMSTRIP_DT} s")


class PushMarker:
    """The push on one browser tab's stage: an arrow (:data:`~app.viewer.style.PUSH_COLOR`)
    whose tip touches the pushed segment from the side it was pushed from, pointing the way
    it was pushed, as long as the push is large (:data:`ARROW_M_PER_MPS`); it follows the
    segment and is shown from :data:`MARK_BEFORE` s before the push to :data:`MARK_AFTER` s
    after it in the replay's loop, whose clock it keeps from :meth:`start` (when the stage
    was shown)."""

    def __init__(self, centres: np.ndarray, direction, time_s: float, dv: float, frame_dt: float,
                 reach: float):
        self.centres = np.asarray(centres, float)  # (F, 3) the pushed segment's centre per frame, as drawn
        u = np.array([direction[0], direction[1], 0.0], float)
        self.direction = u / (np.linalg.norm(u) or 1.0)
        self.time_s, self.dv, self.frame_dt = float(time_s), float(dv), float(frame_dt)
        self.length = float(np.clip(ARROW_M_PER_MPS * dv, *ARROW_LENGTH))
        tip = -self.direction * reach
        self.points = np.array([[tip - self.direction * self.length, tip]], np.float32)  # (1, 2, 3) around the centre
        self.handle = None
        self.t0 = time.perf_counter()
        self._shown: tuple | None = None

    def visible_at(self, t: float) -> bool:
        """Whether the arrow is drawn at ``t`` s of the replay."""
        return self.time_s - MARK_BEFORE - 1e-9 <= t <= self.time_s + MARK_AFTER + 1e-9

    def start(self, scene, name: str = "/lab/push") -> None:
        """Draw it on ``scene`` (one tab's), its clock from now (the stage's replay starts now)."""
        self.handle = scene.add_arrows(name, self.points, PUSH_COLOR, shaft_radius=0.035, head_radius=0.09,
                                       head_length=0.18, visible=False)
        self.t0 = time.perf_counter()
        self.tick(self.t0)

    def tick(self, now: float) -> None:
        """Show or hide the arrow for the frame due at ``now``; where shown, at the segment."""
        if self.handle is None:
            return
        n = len(self.centres)
        k = int((now - self.t0) / self.frame_dt) % n if n else 0
        shown = self.visible_at(k * self.frame_dt)
        state = (shown, k if shown else None)
        if state == self._shown:
            return
        self._shown = state
        if shown:
            self.handle.position = tuple(float(v) for v in self.centres[k])
        self.handle.visible = shown

    @property
    def visible(self) -> bool:
        return bool(self._shown and self._shown[0])

    def remove(self) -> None:
        if self.handle is not None:
            self.handle.remove()
            self.handle = None


def push_showcase(lab, run_id: int, generation: int, index: int, time_s: float, dv_mps: float,
                  direction: str) -> tuple[tableaux.Tableau, PushMarker | None, str]:
    """Individual ``generation-index`` of run ``run_id`` over its whole episode with the push
    (the lab re-simulates it in DART: :meth:`~app.lab.Lab.push_replay`; LabError if it
    cannot), alone at full size with its filmstrip; its title and the message say what
    followed ("pushed 1.0 m/s back at 2.0 s: stayed up 10.0 s"); the marker (None if the
    body blew up before the push) marks the push."""
    r = lab.push_replay(run_id, generation, index, time_s, dv_mps, direction)
    o = r.outcome
    who = f"{'elite ' if r.elite else ''}#{index} of generation {generation}"
    tab = tableaux.showcase(run_id, generation, Trajectory(index, r.frame_dt, r.frames), None, r.body, r.physics,
                            None, title=f"{who}: {o.text}")
    name = f"#{index}"
    tab.labels = [(text.replace("elite t = ", f"{name} t = ", 1), at) for text, at in tab.labels]
    tab.info["push"] = o
    marker = None
    if o.push_mps is not None:
        geometry = tab.geometry
        reach = float(np.linalg.norm(np.asarray(geometry[0][1], float)[:2])) / 2.0 + 0.05  # the base's half-width
        centres = np.asarray(r.frames, float)[:, 0, :3] + tab.offsets[0]  # tree order: the base (pushed) first
        marker = PushMarker(centres, o.push_mps, o.time_s, o.dv_mps, r.frame_dt, reach)
    moved = ""
    if o.base_velocity_before is not None:
        dv = np.subtract(o.base_velocity_after, o.base_velocity_before)
        moved = f"; the base's velocity changed by ({dv[0]:+.2f}, {dv[1]:+.2f}) m/s"
    return tab, marker, (f"{who} (fitness {r.fitness:.3f} unpushed): {o.text}{moved}; the red arrow marks the push"
                         f" on its base segment; filmstrip every {tableaux.FILMSTRIP_DT} s behind it")
