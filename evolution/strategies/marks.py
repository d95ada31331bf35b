"""Human marks pending for the next breeding, and what a person can do to an individual.

Favour, elite and veto (§8.1.1 and §8.3.1 suggest human evaluation; docs/design.md §7): the
strategies read them when they breed (:mod:`evolution.strategies.breeding` for the family model
and the GA, :mod:`evolution.strategies.cmaes` for CMA-ES).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from evolution.individual import Individual

MARKS = ("favour", "elite", "veto")
STANDING = ("more", "less")  # more / less like this: a direction the taste model keeps (preference.py)
ACTIONS = MARKS + STANDING + ("clear",)  # what a person can do to an individual (docs/design.md §7)


class NoPicks(Exception):
    """Aesthetic mode (docs/design.md §7) with nothing picked yet: the next generation cannot be bred."""


@dataclass
class Marks:
    """Human marks pending for the next breeding (each list without duplicates by key)."""

    favour: list[Individual] = field(default_factory=list)
    elite: list[Individual] = field(default_factory=list)
    veto: list[Individual] = field(default_factory=list)
    steer: dict[str, float] = field(default_factory=dict)
    """The taste model's blended score per genome key (:func:`evolution.strategies.preference.steer`),
    higher better: when set, the strategies rank by it instead of by fitness alone."""
    pull: np.ndarray | None = None
    """A step in gene units along the taste (:func:`evolution.strategies.preference.taste_pull`):
    CMA-ES moves its centre by it after the tell."""

    def apply(self, action: str, ind: Individual) -> None:
        """favour / elite / veto / clear on one individual; a new mark replaces an old one.
        *More like this* is a favour now (its direction stays in the taste model); *less like
        this* marks nothing here (the model alone takes it)."""
        self.clear(ind)
        if action in ("favour", "more"):
            self.favour.append(ind)
        elif action == "elite":
            self.elite.append(ind)
        elif action == "veto":
            self.veto.append(ind)
        elif action not in ("clear", "less"):
            raise ValueError(f"unknown action {action!r}; choose one of {', '.join(ACTIONS)}")

    def clear(self, ind: Individual) -> None:
        k = ind.key
        self.favour = [i for i in self.favour if i.key != k]
        self.elite = [i for i in self.elite if i.key != k]
        self.veto = [i for i in self.veto if i.key != k]

    def mark_of(self, ind: Individual) -> str | None:
        k = ind.key
        for name in MARKS:
            if any(i.key == k for i in getattr(self, name)):
                return name
        return None

    def score(self, ind: Individual) -> float:
        """What ranks ``ind`` among the unmarked: the steering score if set, else its fitness."""
        return self.steer.get(ind.key, ind.fitness) if self.steer else ind.fitness

    def __bool__(self) -> bool:
        return bool(self.favour or self.elite or self.veto)
