"""Fork a run from any stored generation: a new run whose generation 0 is
generation G of the parent, stored with its parent ``(run, generation)``; the parent is not
touched.

* Nothing changed and no new seed: the heads keep their genomes and evaluations and the
  fork continues from the parent's checkpoint (the strategy state, RNG included), so its
  generation k is the parent's generation G + k, bit for bit, for any G (the store keeps
  every generation's checkpoint). Human marks the parent applied after G are not carried
  (they are the parent's), so a parent bred with marks is reproduced only up to them.
* A new seed (or another preset / model with the same episodes): the same population and
  evaluations, a fresh strategy state from the seed: the fork diverges.
* Another body or variant, or other episode settings: every genome is remapped
  (:func:`evolution.remap.population.fork_population`) and simulated once (the fork's generation 0 is
  that evaluation: one round, no members); then evolution goes on from there.

What the fork kept is stored in the run's ``fork`` column (:meth:`Forked.summary`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from evolution.strategies.marks import Marks
from evolution.evaluation.episode import EpisodeEvaluator
from evolution.evaluation.serial import SerialEvaluator
from evolution.strategies.family import Generation
from evolution.remap.population import fork_population
from evolution.genome import GenomeSpace
from evolution.individual import Individual
from evolution.lineage import Origin
from evolution.strategies.factory import make_strategy
from sim.parser import parse_body

from .config import RunConfig
from .generation import evaluate_generation, generation_pushes
from .store import Store

__all__ = ["Forked", "describe_fork", "fork_config", "fork_run"]


@dataclass(frozen=True)
class Forked:
    run_id: int
    parent_run: int
    parent_generation: int
    continues_checkpoint: bool  # True: same strategy state, reproduces the parent's later generations
    reused_evaluations: int
    remap: dict | None
    origins: tuple[Origin, ...]
    parent_marks_after: int = 0  # the parent's human actions and answers on generation G and later

    def summary(self) -> dict:
        """What the store keeps in the run's ``fork`` column."""
        out = {"continues_checkpoint": self.continues_checkpoint, "reused_evaluations": self.reused_evaluations,
               "remap": self.remap}
        return out | ({"parent_marks_after": self.parent_marks_after} if self.parent_marks_after else {})

    def to_dict(self) -> dict:
        return {"run_id": self.run_id, "parent_run": self.parent_run, "parent_generation": self.parent_generation,
                **self.summary()}

    def describe(self) -> str:
        return describe_fork(self.run_id, self.parent_run, self.parent_generation, self.summary())


def describe_fork(run_id: int, parent_run: int, parent_generation: int, summary: dict) -> str:
    """One line: what a fork kept (``summary``: :meth:`Forked.summary`, as stored)."""
    remap = summary.get("remap")
    later = int(summary.get("parent_marks_after") or 0)
    how = ("continues the parent's checkpoint: it reproduces the parent's later generations"
           if summary.get("continues_checkpoint") and not later else
           f"continues the parent's checkpoint, without the parent's {later} human action{'s' * (later != 1)} and"
           f" answer{'s' * (later != 1)} from generation {parent_generation} on: its later generations differ"
           f" from the parent's" if summary.get("continues_checkpoint") else
           f"remapped: {remap['carried']} {remap.get('unit', 'weights')} carried, {remap['new']} new,"
           f" {remap.get('dropped', 0)} dropped"
           if remap else f"{summary.get('reused_evaluations', 0)} evaluations kept, a fresh generator")
    return f"run {run_id}: fork of run {parent_run} at generation {parent_generation} ({how})"


def fork_config(parent: RunConfig, *, seed: int | None = None, variant: str | None = None,
                body_text: str | None = None, body_name: str | None = None, preset: str | None = None,
                model: str | None = None, terrain: str | None = None) -> RunConfig:
    """The fork's configuration: the parent's, with what is given replaced (a preset or a
    model takes that preset's evolution, physics and fitness, as ``evolab run`` would: a
    preset alone brings its own model; a model alone applies to the parent's preset;
    ``terrain`` replaces the ground, :mod:`sim.terrain`: other episodes). A
    parent's start genome (``run --from-genome``) is kept only on the parent's body and variant."""
    cfg = parent
    if preset is not None or model is not None:
        fresh = RunConfig.from_preset(parent.body_name, parent.body_text, preset or parent.preset,
                                      variant or parent.variant, parent.seed, None, model)
        cfg = replace(cfg, preset=fresh.preset, evolution=fresh.evolution, physics=fresh.physics,
                      fitness=fresh.fitness)
    if terrain is not None:
        cfg = replace(cfg, physics=replace(cfg.physics, terrain=terrain))  # TerrainError (a ValueError)
    if body_text is not None:
        cfg = replace(cfg, body_text=body_text, body_name=body_name or parent.body_name)
    if variant is not None:
        cfg = replace(cfg, variant=variant)
    if cfg.evolution.start is not None and (cfg.body_text, cfg.variant) != (parent.body_text, parent.variant):
        cfg = replace(cfg, evolution=replace(cfg.evolution, start=None))  # the parent's genome: its population leads
    if seed is not None:
        cfg = replace(cfg, seed=int(seed))
    return cfg


def fork_run(store: Store, parent_id: int, generation: int, *, seed: int | None = None, variant: str | None = None,
             body_text: str | None = None, body_name: str | None = None, preset: str | None = None,
             model: str | None = None, generations: int | None = None, scale: float = 1.0,
             evaluator=None, terrain: str | None = None) -> Forked:
    """Create the fork (its generation 0 stored; drive it like any run, e.g.
    ``Runner(store, id, …).run()``). ``generations``: how many generations the fork evolves
    after its generation 0 (default: what the parent had left after G). ``evaluator`` (an
    :class:`evolution.evaluation.protocol.Evaluator` for the fork's settings) simulates a
    remapped population; default: serially, here. Raises LookupError / ValueError with a
    readable message; nothing is stored then."""
    rec = store.get_run(parent_id)
    if rec is None:
        raise LookupError(f"no run {parent_id}")
    if not 0 <= generation < rec.generations_done:
        last = f"0..{rec.generations_done - 1}" if rec.generations_done else "none"
        raise LookupError(f"run {parent_id} has complete generations {last}, not {generation}")
    parent = rec.config
    cfg = fork_config(parent, seed=seed, variant=variant, body_text=body_text, body_name=body_name, preset=preset,
                      model=model, terrain=terrain)
    remaining = max(0, rec.generations_target - (generation + 1))
    more = remaining if generations is None else int(generations)
    if more < 0:
        raise ValueError(f"--generations must be >= 0, found {more}")
    cfg = replace(cfg, evolution=replace(cfg.evolution, generations=1 + more))

    heads = store.head_individuals(parent_id, generation)
    stats = store.generations(parent_id)[generation]
    old_body = parse_body(parent.body_text, parent.body_name)
    new_body = parse_body(cfg.body_text, cfg.body_name)
    init_rng = np.random.default_rng([cfg.seed, 12])  # the new weights of a remap (its own stream)
    start = fork_population(heads, generation, parent_id, old_body, parent.variant, new_body, cfg.variant,
                            parent.controller, parent.physics, init_rng, scale, prev_best=stats.best)

    episodes_same = (cfg.physics == parent.physics and cfg.fitness == parent.fitness
                     and cfg.controller == parent.controller and cfg.record_every == parent.record_every)
    reuse = start.remap is None and episodes_same
    continues = reuse and seed is None and cfg.evolution == replace(parent.evolution, generations=cfg.evolution.generations)
    if cfg.evolution.model == "cmaes" and not continues and len(heads) < cfg.evolution.families // 2:
        raise ValueError(f"CMA-ES learns from the fork's first population and needs at least mu = lambda/2 ="
                         f" {cfg.evolution.families // 2} of its individuals; generation {generation} of run"
                         f" {parent_id} has {len(heads)}: fork it with its own model, or fork a run with more")
    ev = EpisodeEvaluator(cfg.eval_context())
    strategy = make_strategy(cfg.evolution, GenomeSpace.of(ev.controller, cfg.evolution))
    if continues:
        cp = store.checkpoint(parent_id, generation)
        if cp is None:  # a store from before per-generation checkpoints (migration 6) kept the latest only
            latest = store.checkpoint(parent_id)
            raise ValueError(f"run {parent_id} has no stored strategy state of generation {generation} (it was"
                             f" stored before every generation's was kept; latest: {latest[0] if latest else '-'}):"
                             f" fork it with --seed (it then diverges from the parent)")
        checkpoint = cp[1]
    else:  # the state of a fresh run after its generation 0 was asked (CMA-ES: tell follows ask)
        checkpoint = strategy.generation(strategy.init(cfg.seed), None, Marks(), "fitness")[1]

    if reuse:
        fork_heads = start.heads
        traj = store.elite_trajectory(parent_id, generation)
        if traj is not None:  # the elite's replay comes along (the other heads' are kept for the latest only)
            e = fork_heads[traj.index].evaluation
            e.frames, e.frame_dt, e.trajectory_hash = traj.frames, traj.frame_dt, traj.hash
        record = replace(stats, generation=0)
        elite = stats.elite_index
        if not continues:
            checkpoint = {**checkpoint, "prev_best": stats.best, "mode": "fitness"}
    else:  # simulate the remapped population once: the fork's generation 0
        t0 = time.perf_counter()
        gen = Generation([Individual(h.genome, None, h.origin) for h in start.heads], cfg.evolution,
                         np.random.default_rng([cfg.seed, 13]), 1, 1)
        fork_heads, record, elite = evaluate_generation(
            gen, evaluator if evaluator is not None else SerialEvaluator(ev.ctx, ev), ev, 0, t0=t0,
            prev_best=None, null_fitness=None, mode="fitness",
            pushes=generation_pushes(cfg, strategy.init(cfg.seed)))
        checkpoint = {**checkpoint, "prev_best": record.best, "mode": "fitness"}

    later = (sum(a.generation >= generation for a in store.actions(parent_id))
             + sum(p.generation >= generation for p in store.preferences(parent_id)))
    forked = Forked(0, parent_id, generation, continues, start.reused_evaluations if reuse else 0,
                    start.remap.summary() if start.remap is not None else None, tuple(start.origins), later)
    run_id = store.create_run(cfg, parent_run=parent_id, parent_generation=generation, fork=forked.summary())
    if episodes_same and cfg.body_text == parent.body_text and cfg.variant == parent.variant and rec.null_fitness is not None:
        store.set_null_fitness(run_id, rec.null_fitness)
    store.commit_generation(run_id, record, fork_heads, elite, checkpoint, (), [o.to_dict() for o in start.origins])
    return replace(forked, run_id=run_id)
