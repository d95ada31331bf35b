"""What the panels call a run's evolution model and its fitness, from the run's own settings
(``evolution.model``, ``fitness.kind``): families and learning by mimicking exist only in the
family model (docs/design.md §6, thesis §6.2), and a run is scored by the thesis' fitness
(§7.1.4) or by the walking fitness (docs/design.md §5)."""

from __future__ import annotations

from dataclasses import dataclass

from evolution.settings import default_fitness, preset

MODEL_NAMES = {"family": "family model", "ga": "plain GA", "cmaes": "CMA-ES"}
FITNESS_NAMES = {"thesis": "thesis fitness", "walking": "walking fitness"}


@dataclass(frozen=True)
class RunWords:
    """A run's model ("family", "ga", "cmaes") and fitness ("thesis", "walking") and the
    walking fitness' weights (per second upright, per metre forward)."""

    model: str = "family"
    fitness: str = "thesis"
    upright_weight: float = 1.0
    forward_weight: float = 5.0

    @classmethod
    def from_settings(cls, settings: dict | None) -> "RunWords":
        """From a run's settings (``RunConfig.settings()``, ``RunSnapshot.settings``)."""
        evo, fit = (settings or {}).get("evolution") or {}, (settings or {}).get("fitness") or {}
        d = cls()
        return cls(evo.get("model", d.model), fit.get("kind", d.fitness), float(fit.get("upright_weight", 1.0)),
                   float(fit.get("forward_weight", 5.0)))

    @classmethod
    def guess(cls, summary) -> "RunWords":
        """From a run's preset and variant (``RunSummary``) as ``RunConfig.from_preset`` chooses
        them: for a run whose settings cannot be read yet (no generation stored)."""
        try:
            p = preset(summary.preset)
        except ValueError:
            return cls()
        return cls(p.evolution.model, p.fitness or default_fitness(summary.variant))

    @property
    def families(self) -> bool:
        """Whether the run has families (and so heads, members and learning by mimicking)."""
        return self.model == "family"

    @property
    def model_name(self) -> str:
        return MODEL_NAMES.get(self.model, self.model)

    @property
    def fitness_name(self) -> str:
        """"thesis fitness" or "walking fitness"."""
        return FITNESS_NAMES.get(self.fitness, f"{self.fitness} fitness")

    @property
    def fitness_axis(self) -> str:
        """The title of a fitness axis: its name and where its rule is (neither has a unit)."""
        return "thesis fitness (§7.1.4, no unit)" if self.fitness == "thesis" else f"{self.fitness_name} (no unit)"

    @property
    def fitness_rule(self) -> str:
        """The fitness' rule in a line (thesis §7.1.4, docs/design.md §5)."""
        if self.fitness == "thesis":
            return ("thesis fitness (§7.1.4): per step min(h_prior, h)² × (0.001·d + 0.01), h the height,"
                    " d the distance")
        if self.fitness == "walking":
            return (f"walking fitness (docs/design.md §5): {self.upright_weight:g} per second upright"
                    f" + {self.forward_weight:g} per metre forward − a small control cost")
        return self.fitness_name
