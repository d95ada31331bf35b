"""The stored runs as the UIs read them: runs, generations, actions, individuals, lineage,
elite replays, genome files and answers.

Every query reads the store's read-only connection and returns frozen records
(:mod:`app.lab.views`), so none waits for evaluation; an unknown run, generation or
individual is :class:`NotFound`.
"""

from __future__ import annotations

from evolution.lineage import Origin, ancestor_tree

from ..runs.export import export_genome
from ..runs.genome_file import GenomeFile
from ..runs.records import GenerationStats, RunRecord
from ..runs.store import Store
from .errors import NotFound
from .state import LabState
from .views import ActionRecord, IndividualView, PreferenceRecord, RunRow, RunSummary, Trajectory


def stored_run(store: Store, run_id: int) -> RunRecord:
    """Run ``run_id``'s record, or :class:`NotFound`."""
    rec = store.get_run(run_id)
    if rec is None:
        raise NotFound(f"no run {run_id}")
    return rec


def _no_generation(run_id: int, generation: int, done: int) -> NotFound:
    """The refusal of a generation that is not among a run's ``done`` complete ones."""
    return NotFound(f"run {run_id} has no complete generation {generation} (complete: 0..{done - 1})"
                    if done else f"run {run_id} has no complete generation yet")


class Queries:
    """Read-only questions on the store (and the current run's pending marks)."""

    def __init__(self, state: LabState):
        self.s = state

    def runs(self) -> list[RunSummary]:
        return self.s.store.list_runs()

    def run_rows(self) -> list[RunRow]:
        return [RunRow(s, model, best) for s, model, best in self.s.store.run_overview()]

    def run_summary(self, run_id: int) -> RunSummary:
        s = self.s.store.run_summary(run_id)
        if s is None:
            raise NotFound(f"no run {run_id}")
        return s

    def generations(self, run_id: int) -> list[GenerationStats]:
        self.run_summary(run_id)
        return self.s.store.generations(run_id)

    def actions(self, run_id: int) -> list[ActionRecord]:
        self.run_summary(run_id)
        return self.s.store.actions(run_id)

    def preferences(self, run_id: int) -> list[PreferenceRecord]:
        self.run_summary(run_id)
        return self.s.store.preferences(run_id)

    def individuals(self, run_id: int, generation: int) -> list[IndividualView]:
        store = self.s.store
        gens = self.generations(run_id)
        if not 0 <= generation < len(gens):
            raise _no_generation(run_id, generation, len(gens))
        elite = gens[generation].elite_index
        acts: dict[int, list[str]] = {}
        for a in store.actions(run_id):
            if a.generation == generation:
                acts.setdefault(a.index, []).append(a.action)
        cur = self.s.current
        pending = cur.runner.pending_marks() if cur is not None and cur.run_id == run_id else {}
        out = []
        for h in store.heads(run_id, generation, with_genomes=False):
            m = h.metrics or {}
            out.append(IndividualView(
                id=f"{generation}-{h.index}", index=h.index, origin=h.origin, fitness=h.fitness, outcome=h.outcome,
                steps=h.steps, wall_seconds=h.wall_seconds, elite=h.index == elite, mark=pending.get(h.genome_key),
                actions=tuple(acts.get(h.index, ())), upright_s=m.get("upright_s"), forward_m=m.get("forward_m"),
                gait=m.get("gait"), style=h.style))
        return out

    def lineage(self, run_id: int, generation: int, index: int, depth: int = 2) -> dict:
        """:meth:`app.lab.Lab.lineage`: an unknown run or generation is found out from the run's
        row alone (its count of complete generations); then each generation's heads are read
        once, without their genomes."""
        store = self.s.store
        done = self.run_summary(run_id).generations_done
        if not 0 <= generation < done:
            raise _no_generation(run_id, generation, done)
        cache: dict[int, list] = {}

        def lookup(g: int, i: int):
            if g not in cache:
                cache[g] = store.heads(run_id, g, with_genomes=False)
            heads = cache[g]
            if not 0 <= i < len(heads) or heads[i].lineage is None:
                return None
            h = heads[i]
            return Origin.from_dict(h.lineage), {"id": f"{g}-{i}", "fitness": h.fitness, "outcome": h.outcome}

        lookup(generation, index)  # reads the generation into the cache
        if not 0 <= index < len(cache[generation]):
            raise NotFound(f"generation {generation} of run {run_id} has no individual {index}")
        return ancestor_tree(lookup, generation, index, depth, run_id)

    def elite_trajectory(self, run_id: int, generation: int) -> Trajectory | None:
        return self.s.store.elite_trajectory(run_id, generation)

    def export(self, run_id: int, generation: int | None = None) -> GenomeFile:
        try:
            return export_genome(self.s.store, run_id, generation)
        except LookupError as e:  # KeyError too: no such run
            raise NotFound(str(e).strip("'\"")) from None
