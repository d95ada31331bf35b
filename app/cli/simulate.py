"""``evolab simulate``: one episode of a reference controller, a random genome or a saved one.

The episode always runs its full length (or ``--seconds``, shorter or longer than the
genome's own episode: a walker's endurance) so the summary describes the whole fall or
stand; the fitness (§7.1.4, or the genome's walking fitness) is tracked alongside over
the genome's own episode and frozen where the evaluation would have stopped (dropped,
early-out), which is exactly the value evolution recorded — the monitor never changes
the physics. An episode cut short by ``--seconds`` before the rule decided reports the
outcome ``incomplete``. ``upright_s``, ``forward_m``, ``gait``, ``style`` and its drift and turn
``lateral_m`` and ``heading_deg``, repeated at the top (:mod:`sim.measure`), describe the
whole simulated time. ``terrain`` (:mod:`sim.terrain`) replaces the ground
(a genome's own physics otherwise; flat for the reference controllers): the summary names
it. ``pushes`` ((T, DV[, DIR]), ...) shove the body's base
by DV m/s at T s, towards DIR degrees from its facing (default 180: backwards;
:meth:`sim.episode.Episode.push`). A genome on a body other than
its own is remapped onto it (:func:`app.runs.genome_file.genome_on`; ``remap`` in the summary).
A genome evaluated with training pushes (README "Walking") replays them unless ``pushes``
are given, which replace them; the summary's ``pushes`` are those applied.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from evolution.evaluation.fitness import FitnessMonitor, FitnessRule, make_monitor
from sim.body import Body
from sim.controllers import REFERENCE_CONTROLLERS
from sim.episode import PUSH_BACK, Episode
from sim.rollout import run
from sim.settings import PhysicsSettings

from ..runs.bodies import resolve_genome
from ..runs.genome_file import genome_on, read_genome_file


class _Frozen:
    """Wraps a FitnessMonitor: keeps evaluating until it says stop, then holds its value."""

    def __init__(self, monitor: FitnessMonitor):
        self.m = monitor
        self.stopped = False

    def __call__(self, ep) -> bool:
        if not self.stopped:
            self.stopped = self.m(ep)
        return False


def simulate(
    body: Body,
    controller: str | None = None,
    variant: str = "sin",
    seed: int = 0,
    genome_file: str | None = None,
    seconds: float | None = None,
    pushes: tuple[tuple[float, ...], ...] = (),
    terrain: str | None = None,
) -> dict:
    from ..runs.errors import UserError

    from evolution.controllers.factory import make_controller
    from evolution.settings import VARIANTS, ControllerSettings, default_fitness

    physics = PhysicsSettings()
    cs = ControllerSettings()
    rule = FitnessRule(kind=default_fitness(variant)) if variant in VARIANTS else FitnessRule()
    prev_best = None
    meta: dict = {}
    if genome_file is not None:
        if controller not in (None, "random"):
            raise UserError("--genome replays a neural controller; leave out --controller")
        gf = read_genome_file(str(resolve_genome(genome_file)))
        physics, cs, rule, variant = gf.physics, gf.controller, gf.fitness_rule, gf.variant
        prev_best = gf.prev_best
        pushes = pushes or gf.pushes
        meta = {
            "controller": "genome",
            "variant": variant,
            "genome_file": genome_file,
            "recorded_fitness": gf.fitness,
            "recorded_outcome": gf.outcome,
            "run_id": gf.run_id,
            "generation": gf.generation,
        }
        genome, remap = genome_on(gf, body)
        if remap is not None:
            meta["warning"] = "this body differs from the one the genome was evolved on: the genome is remapped"
            meta["remap"] = remap
    elif controller is None:
        raise UserError("choose --controller none|hold|random or --genome FILE")
    if variant not in VARIANTS:
        raise UserError(f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}")
    if terrain is not None:
        try:
            physics = replace(physics, terrain=terrain)
        except ValueError as e:  # sim.terrain.TerrainError: one line
            raise UserError(str(e)) from None
    if seconds is not None:
        if not (seconds > 0):
            raise UserError(f"--seconds must be positive, found {seconds}")
        steps = max(1, round(seconds / physics.control_dt))
    else:
        steps = physics.episode_steps

    pushes = tuple((float(p[0]), float(p[1]), float(p[2]) if len(p) > 2 else PUSH_BACK) for p in pushes)
    for t, dv, angle in pushes:
        if not (t >= 0):
            raise UserError(f"--push T:DV needs a time T >= 0, found {t}")
        if not (np.isfinite(dv) and np.isfinite(angle)):
            raise UserError(f"--push needs a finite DV and direction, found {dv} and {angle}")

    ep = Episode(body, physics)
    if genome_file is not None or controller == "random":
        ctl = make_controller(body, variant, physics, cs)
        if genome_file is not None:
            if genome.shape[0] != ctl.genome_length:
                raise UserError(f"the genome has {genome.shape[0]} opinions but variant {variant} on this body"
                                f" needs {ctl.genome_length}")
            ctl.set_genome(genome)
        else:
            ctl.set_genome(ctl.random_genome(np.random.default_rng(seed)))
            meta = {"controller": "random", "variant": variant, "seed": seed}
        meta.update(genome_length=ctl.genome_length)
        if hasattr(ctl, "input_size"):
            meta.update(input_size=ctl.input_size)
    else:
        ctl = REFERENCE_CONTROLLERS[controller]()
        meta = {"controller": controller}

    monitor = make_monitor(physics.episode_steps, prev_best, rule)
    r = run(ep, ctl, steps, _Frozen(monitor), pushes=pushes)
    m = r.measurements
    # --seconds shorter than the episode can end before the fitness rule has decided
    decided = monitor.outcome is not None or r.blown_up or r.steps >= physics.episode_steps
    fitness, outcome = monitor.finish(monitor.steps, r.blown_up)
    return {
        **meta,
        "terrain": physics.terrain,
        "seconds": steps * physics.control_dt,
        "fell_at": r.fell_at,
        "min_height": r.min_height,
        "final_height": r.final_height,
        "distance": r.distance,
        "fitness": fitness,
        "fitness_kind": rule.kind,
        "outcome": outcome.value if decided else "incomplete",
        **m.to_dict(),
        # the walk's drift and turn, as the style measures them (sim.measure), at the top too
        "lateral_m": m.style.lateral_m if m.style is not None else None,
        "heading_deg": m.style.heading_deg if m.style is not None else None,
        "pushes": [[t, dv, angle] for t, dv, angle in pushes],
        "steps": r.steps,
        "wall_seconds": r.wall_seconds,
        "real_time_factor": r.real_time_factor,
        "blown_up": r.blown_up,
    }
