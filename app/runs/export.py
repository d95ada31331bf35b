"""The genome file of a stored individual (``evolab export``, ``GET /api/runs/{id}/export``)."""

from __future__ import annotations

from .genome_file import GenomeFile
from .store import Store, stored_pushes


def export_genome(store: Store, run_id: int, generation: int | None = None, index: int | None = None) -> GenomeFile:
    """Default: the elite of the last complete generation. KeyError for an unknown run,
    LookupError for a generation or individual it does not have."""
    rec = store.get_run(run_id)
    if rec is None:
        raise KeyError(f"no run {run_id}")
    gens = store.generations(run_id)
    if not gens:
        raise LookupError(f"run {run_id} has no complete generation yet")
    g = gens[-1].generation if generation is None else generation
    if not 0 <= g < len(gens):
        raise LookupError(f"run {run_id} has generations 0..{len(gens) - 1}, not {g}")
    idx = gens[g].elite_index if index is None else index
    heads = store.heads(run_id, g)
    if not 0 <= idx < len(heads):
        raise LookupError(f"generation {g} has no individual {idx}")
    h = heads[idx]
    return GenomeFile(genome=h.genome, config=rec.config, fitness=h.fitness, outcome=h.outcome, steps=h.steps,
                      prev_best=h.prev_best, run_id=run_id, generation=g, index=idx, pushes=stored_pushes(h.metrics))
