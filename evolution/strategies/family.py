"""One generation of the family/mimicry model (§6.2, §7.1.3), as an ask/tell strategy.

At the start each family head gets γ − 1 members: head + N(0, σ) per opinion. Then, per
round: simulate every member whose genome has no evaluation yet (simulation is
deterministic, so an unchanged genome is never re-run); the best member becomes head and
the old head takes that member's place, so no genetic material is lost; unless it was the
last round, every non-head member mimics the head: σ_m += λ (σ_head − σ_m).

A family *learned by mimicking* in this generation when, in a round after the first, a
member that had mimicked became head (the thesis' "successful mimes", ~33 %, §8.6.1).

With one member and one round this is a plain GA generation (and the aesthetic mode):
the heads are simply simulated once::

    gen = Generation(heads, settings, rng)
    while not gen.done:
        batch = gen.ask()                    # individuals to simulate
        gen.tell(evaluate(batch))            # their evaluations, same order
    gen.heads, gen.stats()
"""

from __future__ import annotations

import numpy as np

from evolution.evaluation.fitness import Outcome
from evolution.genome import GenomeSpace, new_rng, rng_from
from evolution.individual import Evaluation, Individual
from evolution.settings import EvolutionSettings
from evolution.strategies.breeding import breed, breed_aesthetic
from evolution.strategies.marks import NoPicks
from sim.measure import mean_style


class Generation:
    def __init__(
        self,
        heads: list[Individual],
        settings: EvolutionSettings,
        rng: np.random.Generator,
        members: int | None = None,
        rounds: int | None = None,
    ):
        self.settings = settings
        self.members = settings.members if members is None else members
        self.rounds = settings.rounds if rounds is None else rounds
        self.families: list[list[Individual]] = []
        for head in heads:
            fam = [head]
            if self.members > 1:
                noise = rng.normal(0.0, settings.mutation, (self.members - 1, head.genome.shape[0]))
                fam.extend(Individual(head.genome + noise[k], None, "member") for k in range(self.members - 1))
            self.families.append(fam)
        self.round = 1
        self.learned = [False] * len(self.families)
        self.head_changes = [0] * len(self.families)
        self.evaluations: list[Evaluation] = []  # everything simulated in this generation
        self._pending: list[Individual] | None = None

    # ---- ask / tell ---------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.round > self.rounds

    def ask(self) -> list[Individual]:
        """Individuals of this round that still need a simulation (unique genomes)."""
        if self.done:
            return []
        if self._pending is None:
            seen: set[str] = set()
            batch = []
            for fam in self.families:
                for ind in fam:
                    if ind.evaluation is None and ind.key not in seen:
                        seen.add(ind.key)
                        batch.append(ind)
            self._pending = batch
        return self._pending

    def tell(self, evaluations: list[Evaluation]) -> None:
        """Evaluations of :meth:`ask`'s individuals, same order; then select and mimic."""
        batch = self.ask()
        if len(evaluations) != len(batch):
            raise ValueError(f"expected {len(batch)} evaluations, got {len(evaluations)}")
        by_key = {}
        for ind, ev in zip(batch, evaluations):
            ind.evaluation = ev
            by_key[ind.key] = ev
            self.evaluations.append(ev)
        for fam in self.families:  # duplicates of a genome share its evaluation
            for ind in fam:
                if ind.evaluation is None:
                    ind.evaluation = by_key[ind.key]
        self._pending = None
        self._select_and_mimic()
        self.round += 1

    def _select_and_mimic(self) -> None:
        lam = self.settings.imitation
        last = self.round == self.rounds
        for f, fam in enumerate(self.families):
            best = max(range(len(fam)), key=lambda j: (fam[j].fitness, -j))
            if best != 0:
                fam[0], fam[best] = fam[best], fam[0]
                self.head_changes[f] += 1
                if self.round > 1:
                    self.learned[f] = True
            if last:
                continue
            head = fam[0].genome
            for j in range(1, len(fam)):
                g = fam[j].genome
                mimic = g + lam * (head - g)
                if not np.array_equal(mimic, g):
                    fam[j] = Individual(mimic, None, "member")

    # ---- results ------------------------------------------------------------------
    @property
    def heads(self) -> list[Individual]:
        return [fam[0] for fam in self.families]

    def stats(self) -> dict:
        """Per-generation statistics (seconds and the null-AI fitness are the runner's)."""
        heads = self.heads
        fit = np.array([h.fitness for h in heads])
        n_ev = len(self.evaluations)
        outcomes = [e.outcome for e in self.evaluations]
        elite = heads[int(np.argmax(fit))].evaluation
        evs = [h.evaluation for h in heads]
        return {
            "best": float(fit.max()),
            "mean": float(fit.mean()),
            "median": float(np.median(fit)),
            "dropped": outcomes.count(Outcome.DROPPED) / n_ev if n_ev else 0.0,
            "rejected": outcomes.count(Outcome.REJECTED) / n_ev if n_ev else 0.0,
            "failed": outcomes.count(Outcome.FAILED) / n_ev if n_ev else 0.0,
            "learned_by_mimicking": sum(self.learned) / len(self.families),
            "evaluations": n_ev,
            # measurements (sim.measure): the best over the heads, and the elite's
            "best_upright_s": max(e.upright_s for e in evs),
            "best_forward_m": max(e.forward_m for e in evs),
            "elite_upright_s": elite.upright_s,
            "elite_forward_m": elite.forward_m,
            "elite_gait": None if elite.gait is None else elite.gait.to_dict(),
            # style (sim.measure): the elite's, and per key the mean over the heads that did not fall
            "elite_style": None if elite.style is None else elite.style.to_dict(),
            "upright_style": mean_style(e.style for e in evs if e.outcome not in (Outcome.DROPPED, Outcome.FAILED)),
        }


class FamilyStrategy:
    """The family model (§6.2, §7.1.3) and, with one member and one round, the plain GA.
    State: the RNG alone (the heads are the store's)."""

    takes_pull = False  # no centre to move: marks and the taste act through the ranking alone

    def __init__(self, settings: EvolutionSettings, space: GenomeSpace):
        self.settings = settings
        self.space = space

    def init(self, seed: int) -> dict:
        return {"rng": new_rng(seed).bit_generator.state}

    def generation(self, state, heads, marks, mode):
        s = self.settings
        rng = rng_from(state)
        sample = None if self.space.sigma == 1.0 and self.space.scale is None else self.space.sample
        if heads is None:
            new = [Individual(self.space.sample(rng), None, "initial") for _ in range(s.families)]
        elif mode == "aesthetic":
            picks = list(marks.favour) + list(marks.elite)
            if not picks:
                raise NoPicks("aesthetic mode: favour (pick) at least one individual, then breed")
            new = breed_aesthetic(picks, s, rng, self.space.length, sample)
        else:
            new = breed(heads, s, rng, marks, self.space.length, sample)
        members, rounds = (1, 1) if mode == "aesthetic" else (s.members, s.rounds)
        gen = Generation(new, s, rng, members, rounds)
        return gen, {"rng": rng.bit_generator.state}
