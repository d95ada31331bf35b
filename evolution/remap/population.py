"""The first population of a fork: generation G of a parent run, carried
into a new run unchanged or mapped onto an edited body or another variant.

Where nothing that decides an episode changed (body, variant, controller settings), the
heads keep their genomes *and* their evaluations (the simulation is deterministic, docs/design.md §6,
so re-running them would only repeat the same numbers). Otherwise every genome is remapped
(:mod:`evolution.remap.plan`; :mod:`evolution.remap.network`: the weights of shared segments and joints keep their values;
:mod:`evolution.remap.cpg`: the gait genes of shared DOFs keep theirs, new ones are 0) and
needs a new evaluation: even a geometry-only edit, which carries every weight, changes
the episode. Each head's :class:`~evolution.lineage.Origin` points at the parent run's head.

The checkpoint half of a fork (the parent's RNG state after generation G, so that a fork
with nothing changed and no new seed reproduces the parent's later generations) is the
store's and the runner's: this module only builds the population.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evolution.individual import Individual
from evolution.lineage import Origin
from evolution.remap.cpg import CpgGenomeMap
from evolution.remap.network import GenomeMap, Init, normal_init
from evolution.remap.plan import plan_remap
from evolution.settings import ControllerSettings
from sim.body import Body
from sim.settings import PhysicsSettings

__all__ = ["ForkStart", "fork_population", "same_body"]


def _physical(body: Body) -> tuple:
    return (body.base,
            tuple(sorted((s.id, int(s.type), s.half_extents, s.position) for s in body.segments)),
            tuple((j.parent, j.child, int(j.type), j.position, j.axes, j.limits) for j in body.joints))


def same_body(a: Body, b: Body) -> bool:
    """The same segments and joints (the file's name, comments, line numbers and the order of
    segment blocks do not matter; the order of joints does: it is the order of DOFs)."""
    return _physical(a) == _physical(b)


@dataclass(frozen=True)
class ForkStart:
    """A fork's first population, its lineage and what was kept."""

    heads: list[Individual]
    origins: list[Origin]
    reused_evaluations: int  # heads that keep their parent's evaluation
    remap: GenomeMap | CpgGenomeMap | None  # the mapping when the body or the variant changed
    prev_best: float | None  # the comparative early-out's reference for the fork's next generation

    def summary(self) -> dict:
        return {"heads": len(self.heads), "reused_evaluations": self.reused_evaluations,
                **({"remap": self.remap.summary()} if self.remap is not None else {})}


def fork_population(heads: list[Individual], generation: int, parent_run: int | None, old_body: Body,
                    variant: str, new_body: Body | None = None, new_variant: str | None = None,
                    settings: ControllerSettings | None = None, physics: PhysicsSettings | None = None,
                    rng: np.random.Generator | None = None, scale: float = 1.0, init: Init = normal_init,
                    prev_best: float | None = None) -> ForkStart:
    """Generation ``generation``'s ``heads`` of run ``parent_run`` as a new run's first
    population, on ``new_body`` / ``new_variant`` when given (``rng`` initialises the
    weights that are new; ``scale`` = 0 makes them silent, see :meth:`GenomeMap.apply`).
    ``prev_best`` (the parent's best fitness of that generation) is passed through when the
    evaluations are kept, and dropped (None) when they are not comparable any more."""
    if not heads:
        raise ValueError("a fork needs the heads of a complete generation")
    body = new_body if new_body is not None else old_body
    v = new_variant or variant
    unchanged = same_body(old_body, body) and v == variant
    if unchanged:
        out = [h.copy_as("forked") for h in heads]
        origins = [Origin("forked", ((generation, i),), run=parent_run) for i in range(len(heads))]
        reused = sum(1 for h in out if h.evaluation is not None)
        return ForkStart(out, origins, reused, None, prev_best)
    plan = plan_remap(old_body, body, variant, settings, physics, new_variant)
    out = [Individual(plan.apply(h.genome, rng, scale, init).genome, None, "remapped") for h in heads]
    origins = [Origin("remapped", ((generation, i),), run=parent_run) for i in range(len(heads))]
    return ForkStart(out, origins, 0, plan, None)
