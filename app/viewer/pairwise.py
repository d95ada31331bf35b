"""The "A or B" question (docs/design.md §10): two individuals of one generation side by side,
large, replaying their recorded episodes in sync, labelled "A" and "B".

:func:`pair_tableau` is pure, like the builders of :mod:`app.viewer.tableaux`: one tableau
of two tracks (so one clock: both start from frame 0 when it is shown; the shorter episode
holds its last pose), placed so that their poses never overlap — each track's posed box
(:func:`~app.viewer.tableaux.posed_box`: a fall sideways included) apart by a gap — and
framed by :func:`~app.viewer.tableaux.camera_for` to fill the canvas left of the panel.
Its labels are drawn large (``info["label_scale"]``). The tableau keeps the live generation's frames, so the question stays on screen while the
run goes on (the answer names stored individuals)."""

from __future__ import annotations

import numpy as np

from sim.world import segment_geometry

from .style import PAIR_COLORS
from .tableaux import LABEL_LIFT, Tableau, lay_terrain, posed_box, rest_box, rest_pose

NAMES = ("A", "B")
LABEL_SCALE = 2.5  # the labels "A" and "B", large: the two are told apart at a glance


def pair_tableau(live, a: int, b: int, physics) -> Tableau:
    """Heads ``a`` and ``b`` of ``live`` (a LiveGeneration) as the pair "A" (left) and "B"
    (right); an unrecorded head stands at rest. ``info`` names them: {"pair": (a, b)}."""
    geometry = segment_geometry(live.body, physics)
    recorded = []
    for i in (a, b):
        ev = live.heads[i].evaluation
        f = ev.frames if ev is not None else None
        recorded.append(np.asarray(f, np.float32) if f is not None and len(f) else None)
    rest = next((f[:1] for f in recorded if f is not None), None)
    if rest is None:
        rest = rest_pose(live.body, physics)[None]
    frames = [f if f is not None else rest for f in recorded]
    lo, hi = rest_box(rest[0], geometry)
    height = float(hi[2])
    posed = [posed_box(f, geometry) for f in frames]
    spans = [(np.minimum(lo, p_lo), np.maximum(hi, p_hi)) for p_lo, p_hi in posed]
    gap = max(0.3 * height, 0.2)
    # the camera looks along -x with +y to its right (framing.basis): A on the left, B on the right
    ya = 0.0
    yb = ya + spans[0][1][1] - spans[1][0][1] + gap
    mid = (ya + yb) / 2.0
    offsets = np.array([[0.0, ya - mid, 0.0], [0.0, yb - mid, 0.0]])
    boxes = np.array([(off + s_lo, off + s_hi) for off, (s_lo, s_hi) in zip(offsets, spans)])
    lift = np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, height * (1.0 + LABEL_LIFT)])
    labels = [(name, off + lift) for name, off in zip(NAMES, offsets)]
    dt = next((live.heads[i].evaluation.frame_dt for i in (a, b) if live.heads[i].evaluation is not None
               and live.heads[i].evaluation.frame_dt), 0.02)
    tab = Tableau("pair", geometry, frames, offsets, np.array(PAIR_COLORS, np.uint8), labels, dt,
                  (boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)), live.run_id, live.generation,
                  {"pair": (a, b), "label_scale": LABEL_SCALE}, boxes)
    return lay_terrain(tab, live.body, physics)
