"""The showcase's tableaux (Fig. 12/13), built from what the lab re-simulates.

:func:`elite_showcase` asks the lab for a generation's elite over the whole episode
(:meth:`~app.lab.Lab.elite_full`: the genome re-simulated in a child process past the
point where its fitness evaluation stopped, §7.1.4) and the null-AI's whole fall; if that
cannot run, the stored replay (which ends where the evaluation stopped) and the null-AI's
evaluation frames are shown instead, and the message says so. :func:`walker_showcase`
does the same for the bundled walker. Both are slow (seconds): call them off the GUI
thread. Either returns ``(tableau, message)``; a message alone (tableau None) says why
there is nothing to show.
"""

from __future__ import annotations

import sys

from ..lab import LabError, Trajectory
from . import tableaux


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
