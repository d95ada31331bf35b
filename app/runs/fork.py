"""Fork a run from any stored generation (issue 12 item 1): a new run whose generation 0 is
generation G of the parent, stored with its parent; the parent is not touched.

* Nothing changed and no new seed: the heads keep their genomes and evaluations and the
  fork continues from the parent's checkpoint (RNG state included), so its generation k
  is the parent's generation G + k, bit for bit. The store keeps the RNG state of a run's
  latest generation only, so this works from the parent's latest generation; forking an
  earlier one needs a seed (or a store that keeps a checkpoint per generation).
* A new seed: the same population, a fresh generator: the fork diverges.
* Another body or variant: every genome is remapped (:func:`evolution.fork.fork_population`)
  and simulated once (the fork's generation 0 is that evaluation, a single round without
  members); then evolution goes on from there.

The fork's settings record ``{"fork": {"run", "generation", "reused_evaluations",
"remap"}}``; ``parent_run`` is the run table's own column.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from evolution.evaluate import EpisodeEvaluator
from evolution.family import Generation
from evolution.fork import fork_population
from evolution.individual import Individual
from evolution.lineage import Origin
from sim.parser import parse_body

from .runner import RunConfig
from .store import Store
from .version import code_version

__all__ = ["Forked", "fork_run"]


@dataclass(frozen=True)
class Forked:
    run_id: int
    parent_run: int
    parent_generation: int
    continues_checkpoint: bool  # True: same RNG state, reproduces the parent's later generations
    reused_evaluations: int
    remap: dict | None
    origins: tuple[Origin, ...]

    def to_dict(self) -> dict:
        return {"run_id": self.run_id, "parent_run": self.parent_run, "parent_generation": self.parent_generation,
                "continues_checkpoint": self.continues_checkpoint, "reused_evaluations": self.reused_evaluations,
                "remap": self.remap}


def fork_run(store: Store, parent_id: int, generation: int, *, seed: int | None = None, variant: str | None = None,
             body_text: str | None = None, body_name: str | None = None, preset: str | None = None,
             model: str | None = None, generations: int | None = None, scale: float = 1.0,
             evaluator=None) -> Forked:
    """Create the fork (nothing is run yet: drive it like any run, e.g. ``Runner(store, id, …).run()``).
    ``generations``: how many generations the fork evolves after its generation 0 (default:
    what the parent had left after G). ``evaluator`` (an :class:`evolution.evaluation.protocol.Evaluator`
    for the fork's settings) simulates a remapped population; default: serially, here.
    Raises LookupError / ValueError with a readable message."""
    rec = store.get_run(parent_id)
    if rec is None:
        raise LookupError(f"no run {parent_id}")
    if not 0 <= generation < rec.generations_done:
        raise LookupError(f"run {parent_id} has complete generations 0..{rec.generations_done - 1}, not {generation}")
    parent = RunConfig.from_record(rec)
    cfg = parent
    if preset is not None or model is not None:
        fresh = RunConfig.from_preset(parent.body_name, parent.body_text, preset or parent.preset, parent.variant,
                                      parent.seed, None, model or parent.evolution.model)
        cfg = replace(cfg, preset=fresh.preset, evolution=fresh.evolution, physics=fresh.physics)
    if body_text is not None:
        cfg = replace(cfg, body_text=body_text, body_name=body_name or parent.body_name)
    if variant is not None:
        cfg = replace(cfg, variant=variant)
    if seed is not None:
        cfg = replace(cfg, seed=int(seed))
    remaining = max(0, rec.generations_target - (generation + 1))
    cfg = replace(cfg, evolution=replace(cfg.evolution, generations=1 + (remaining if generations is None
                                                                           else int(generations))))

    heads = store.head_individuals(parent_id, generation)
    gens = store.generations(parent_id)
    stats = dict(gens[generation])
    stats.pop("generation", None)
    old_body = parse_body(parent.body_text, parent.body_name)
    new_body = parse_body(cfg.body_text, cfg.body_name)
    rng = np.random.Generator(np.random.PCG64(cfg.seed))
    start = fork_population(heads, generation, parent_id, old_body, parent.variant, new_body, cfg.variant,
                            parent.controller, parent.physics, rng, scale, prev_best=stats["best"])

    cp = store.checkpoint(parent_id)
    physics_same = cfg.physics == parent.physics and cfg.fitness == parent.fitness
    continues = start.remap is None and seed is None and physics_same
    if continues:
        if cp is None or cp[0] != generation:
            raise ValueError(f"run {parent_id} keeps the generator state of generation {cp[0] if cp else '-'} only: "
                             f"fork generation {generation} with a seed (it then diverges from the parent)")
        state = cp[1]
        rng_state = state["rng"]
        mode = state.get("mode", "fitness")
    else:
        rng_state = np.random.Generator(np.random.PCG64(cfg.seed)).bit_generator.state
        mode = "fitness"

    fork_heads = start.heads
    elite = int(stats.get("elite_index", int(np.argmax([h.fitness for h in heads]))))
    if start.reused_evaluations == len(heads) and physics_same:
        traj = store.trajectory(parent_id, generation, kind="elite")
        if traj is not None:  # the elite's replay comes along (the other heads' are not kept)
            fork_heads[traj[0]].evaluation.frames = traj[2]
            fork_heads[traj[0]].evaluation.frame_dt = traj[1]
        prev_best = start.prev_best
    else:  # simulate the remapped population once: the fork's generation 0
        t0 = time.perf_counter()
        ev = EpisodeEvaluator(cfg.eval_context())
        fork_heads = [Individual(h.genome, None, h.origin) for h in fork_heads]  # other physics: simulate again
        gen = Generation(fork_heads, cfg.evolution, rng, 1, 1)
        while not gen.done:
            batch = [i.genome for i in gen.ask()]
            gen.tell(evaluator.evaluate(batch, None, True) if evaluator is not None
                     else [ev.evaluate(g, None) for g in batch])
        fork_heads = gen.heads
        for h in fork_heads:
            ev.attach_frames(h.evaluation)
            h.evaluation.positions = None
        stats = gen.stats()
        elite = int(np.argmax([h.fitness for h in fork_heads]))
        stats.update(seconds=time.perf_counter() - t0, null_fitness=None, prev_best=None, elite_index=elite,
                     mode=mode, head_changes=0)
        prev_best = stats["best"]
        rng_state = rng.bit_generator.state  # after the members' noise draws (none: one member)

    settings = cfg.settings_dict()
    settings["fork"] = {"run": parent_id, "generation": generation, "reused_evaluations": start.reused_evaluations,
                        "remap": start.remap.summary() if start.remap is not None else None}
    run_id = store.create_run(body_name=cfg.body_name, body_text=cfg.body_text, variant=cfg.variant,
                              preset=cfg.preset, seed=cfg.seed, settings=settings, code_version=code_version(),
                              generations_target=cfg.evolution.generations, parent_run=parent_id)
    checkpoint = {"rng": rng_state, "prev_best": prev_best, "mode": mode}
    store.commit_generation(run_id, 0, stats, fork_heads, elite, checkpoint)
    store.set_status(run_id, "stopped", None, note=f"fork of run {parent_id} at generation {generation}")
    return Forked(run_id, parent_id, generation, continues, start.reused_evaluations,
                  start.remap.summary() if start.remap is not None else None, tuple(start.origins))
