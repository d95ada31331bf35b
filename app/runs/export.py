"""Export a stored individual as a genome file (``evolab export``, ``GET /api/runs/{id}/export``)."""

from __future__ import annotations

from evolution.fitness import FitnessRule
from evolution.settings import ControllerSettings
from sim.settings import PhysicsSettings

from .genome_file import GenomeFile


def export_genome(store, run_id: int, generation: int | None = None, index: int | None = None):
    """The genome file of a stored individual (default: the elite of the last generation)."""
    rec = store.get_run(run_id)
    if rec is None:
        raise KeyError(f"no run {run_id}")
    gens = store.generations(run_id)
    if not gens:
        raise LookupError(f"run {run_id} has no complete generation yet")
    g = gens[-1]["generation"] if generation is None else generation
    if not 0 <= g < len(gens):
        raise LookupError(f"run {run_id} has generations 0..{len(gens) - 1}, not {g}")
    stats = gens[g]
    idx = stats["elite_index"] if index is None else index
    heads = store.heads(run_id, g)
    if not 0 <= idx < len(heads):
        raise LookupError(f"generation {g} has no individual {idx}")
    h = heads[idx]
    s = rec.settings
    return GenomeFile(
        genome=h["genome"],
        body_name=rec.body_name,
        body_text=rec.body_text,
        variant=rec.variant,
        physics=PhysicsSettings.from_dict(s["physics"]),
        controller=ControllerSettings(**s["controller"]),
        fitness_rule=FitnessRule(**s["fitness"]),
        fitness=h["fitness"],
        outcome=h["outcome"],
        steps=h["steps"],
        prev_best=h["prev_best"],
        run_id=run_id,
        generation=g,
        index=idx,
    )
