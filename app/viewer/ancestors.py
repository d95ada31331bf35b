"""The ancestors view: the selected individual replaying in front, its
parents in a row behind it and its grandparents behind them, each labelled with who it is
to the selected one, its id, fitness and how it came to be (:meth:`app.lab.Lab.ancestors`
gives the replays: stored, or re-simulated in a child process)."""

from __future__ import annotations

import numpy as np

from sim.world import segment_geometry

from .style import ELITE_COLOR, NEUTRAL_COLOR, OUTCOME_COLORS, lighten
from .tableaux import Tableau, lay_terrain, rest_box

RELATION_COLORS = {"selected": ELITE_COLOR, "parent": OUTCOME_COLORS["completed"], "grandparent": NEUTRAL_COLOR}


def ancestors_tableau(anc) -> tuple[Tableau, str]:
    """(tableau, one line saying what it shows) of an :class:`app.lab.Ancestors`: one row per
    relation (selected, parents, grandparents, ...) from the front (+x) backwards, members of a
    row side by side along y. Members without a replay are named in the line, not drawn."""
    geometry = segment_geometry(anc.body, anc.physics)
    shown = [m for m in anc.members if m.frames is not None and len(m.frames)]
    if not shown:
        raise ValueError(f"no replay of {anc.generation}-{anc.index} or its ancestors is available")
    boxes = [rest_box(m.frames[0], geometry) for m in shown]
    size = np.max([hi - lo for lo, hi in boxes], axis=0)
    height = float(max(hi[2] for _, hi in boxes))
    dy = max(size[1], 0.5 * height, 0.4) * 1.3 + 0.3
    dx = max(size[0], 0.5 * height) * 1.5 + 0.6
    rows: dict[str, list] = {}
    for m in shown:
        rows.setdefault(m.relation, []).append(m)
    offsets, colors, labels, tracks = [], [], [], []
    for r, (relation, members) in enumerate(rows.items()):
        for c, m in enumerate(members):
            off = np.array([-r * dx, (c - (len(members) - 1) / 2.0) * dy, 0.0])
            base = RELATION_COLORS.get(relation, NEUTRAL_COLOR)
            tracks.append(np.asarray(m.frames, np.float32))
            offsets.append(off)
            colors.append(lighten(base, 0.15) if m.resimulated else base)
            fit = "?" if m.fitness is None else f"{m.fitness:.3f}"
            run = f"run {m.run_id} " if m.run_id != anc.run_id else ""
            labels.append((f"{relation} {run}{m.generation}-{m.index}: fitness {fit}; {m.text}",
                           off + np.array([0.0, 0.0, height + 0.1])))
    offsets = np.array(offsets)
    lo = offsets.min(axis=0) + np.min([b[0] for b in boxes], axis=0)
    hi = offsets.max(axis=0) + np.max([b[1] for b in boxes], axis=0)
    dt = next(m.frame_dt for m in shown if m.frame_dt > 0) if any(m.frame_dt > 0 for m in shown) else 0.02
    tab = Tableau("ancestors", geometry, tracks, offsets, np.array(colors, np.uint8), labels, dt, (lo, hi),
                  anc.run_id, anc.generation, {"index": anc.index})
    lay_terrain(tab, anc.body, anc.physics)
    missing = [m for m in anc.members if m.frames is None or not len(m.frames)]
    counts = ", ".join(f"{len(v)} {k}{'s' if len(v) > 1 and k != 'selected' else ''}" for k, v in rows.items())
    line = f"{anc.generation}-{anc.index} of run {anc.run_id} and its ancestors: {counts}"
    if any(m.resimulated for m in shown):
        line += " (lighter: re-simulated, their replays were not kept)"
    if missing:
        line += "; not shown: " + ", ".join(f"{m.generation}-{m.index} ({m.why})" for m in missing)
    return tab, line
