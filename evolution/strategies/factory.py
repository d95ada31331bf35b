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
before the first), ``marks`` the human marks to honour (docs/design.md §7), ``mode`` "fitness" or
"aesthetic". A generation that is abandoned half-way leaves the last committed state
untouched, so it is recomputed identically. Three strategies:

* ``family`` — the thesis' family/mimicry model (§6.2, §7.1.3: :mod:`.breeding`,
  :mod:`.family`);
* ``ga`` — the plain generational GA of the same breeding, one member, one round;
* ``cmaes`` — CMA-ES from the ``cma`` library (:mod:`.cmaes`).
"""

from __future__ import annotations

from typing import Protocol

from evolution.genome import GenomeSpace
from evolution.individual import Individual
from evolution.settings import EvolutionSettings
from evolution.strategies.cmaes import CmaesStrategy
from evolution.strategies.family import FamilyStrategy, Generation
from evolution.strategies.marks import Marks

__all__ = ["Strategy", "FamilyStrategy", "CmaesStrategy", "GenomeSpace", "make_strategy"]


class Strategy(Protocol):
    takes_pull: bool
    """Whether :meth:`generation` reads ``Marks.pull`` (a centre to move: CMA-ES)."""

    def init(self, seed: int) -> dict: ...

    def generation(self, state: dict, heads: list[Individual] | None, marks: Marks,
                   mode: str) -> tuple[Generation, dict]: ...


def make_strategy(settings: EvolutionSettings, space: GenomeSpace) -> Strategy:
    if settings.model == "cmaes":
        return CmaesStrategy(settings, space)
    return FamilyStrategy(settings, space)
