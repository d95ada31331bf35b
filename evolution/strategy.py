"""Evolution strategies behind one ask/tell seam; a strategy's state is its checkpoint.

In the manner of evosax: a strategy object holds only settings; everything that changes
from generation to generation is a *state*, a JSON-serialisable dict (the RNG's state
included), which the runner stores as the checkpoint of every completed generation::

    strategy = make_strategy(settings, space)
    state = strategy.init(seed)
    gen, state_after = strategy.generation(state, previous_heads, marks, mode)
    while not gen.done:                       # the family model: several rounds
        gen.tell(evaluate(gen.ask()))
    gen.heads, gen.stats()                    # commit them with state_after

``previous_heads`` are the evaluated heads of the last completed generation (``None``
before the first), ``marks`` the human marks to honour (SPEC §7), ``mode`` "fitness" or
"aesthetic". A generation that is abandoned half-way leaves the last committed state
untouched, so it is recomputed identically. Three strategies:

* ``family`` — the thesis' family/mimicry model (§6.2, §7.1.3: :mod:`.breeding`,
  :mod:`.family`);
* ``ga`` — the plain generational GA of the same breeding, one member, one round;
* ``cmaes`` — CMA-ES from the ``cma`` library (:mod:`.cmaes`).
"""

from __future__ import annotations

from typing import Protocol

from .breeding import Marks, NoPicks, breed, breed_aesthetic
from .cmaes import CmaesStrategy
from .family import Generation
from .genome import GenomeSpace, new_rng, rng_from
from .individual import Individual
from .settings import EvolutionSettings

__all__ = ["Strategy", "FamilyStrategy", "CmaesStrategy", "GenomeSpace", "make_strategy"]


class Strategy(Protocol):
    def init(self, seed: int) -> dict: ...

    def generation(self, state: dict, heads: list[Individual] | None, marks: Marks,
                   mode: str) -> tuple[Generation, dict]: ...


class FamilyStrategy:
    """The family model (§6.2, §7.1.3) and, with one member and one round, the plain GA.
    State: the RNG alone (the heads are the store's)."""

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


def make_strategy(settings: EvolutionSettings, space: GenomeSpace) -> Strategy:
    if settings.model == "cmaes":
        return CmaesStrategy(settings, space)
    return FamilyStrategy(settings, space)
