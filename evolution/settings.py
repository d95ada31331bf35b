"""Settings of evolution and of the controllers, and the preset table (SPEC §6, §9).

The preset table is the one place that says how big a run is. ``thesis`` is §7.1.3/§7.1.5:
δ = 100 families of γ = 10 members, 3 rounds (simulate, mimic, simulate, mimic, simulate),
imitation rate λ = 0.43 (0.57⁵ ≈ 0.06: five mimic steps shrink the search radius to ~6 %,
§7.1.5), mutation σ = 0.1 (§6.2), 300 generations. ``interactive`` is sized so that a
humanoid generation takes about ten seconds on a 2-core laptop (measured figures in the
README). ``smoke`` finishes in seconds, for tests.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from sim.settings import settings_from_dict

VARIANTS = ("sin", "quant-vector", "qual-vector", "quant-joint", "qual-joint")
MODELS = ("family", "ga")


def _check_positive_int(name: str, v, minimum: int = 1) -> None:
    if not isinstance(v, int) or isinstance(v, bool) or v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, found {v!r}")


def _check_fraction(name: str, v) -> None:
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not (0.0 <= v <= 1.0):
        raise ValueError(f"{name} must be a number in [0, 1], found {v!r}")


@dataclass(frozen=True)
class ControllerSettings:
    """The network and its input encodings (§7.2). The thesis does not give the hidden
    size; 16 keeps the humanoid's largest genome (qual-vector) under 30 000 opinions."""

    hidden: int = 16
    subdivisions: int = 2  # n of the weighted qualitative encodings: n+1 cells per axis
    sin_subdivisions: int = 8  # n for the sin variant's scalar stimulus
    sin_period: float = 1.0  # s; the stimulus is sin(2π t / period)
    encoding: str = "spatial"  # qualitative vectors: "spatial" (§7.2.2, (n+1)³) or "components"

    def __post_init__(self):
        _check_positive_int("hidden", self.hidden)
        _check_positive_int("subdivisions", self.subdivisions)
        _check_positive_int("sin_subdivisions", self.sin_subdivisions)
        if not (isinstance(self.sin_period, (int, float)) and self.sin_period > 0):
            raise ValueError(f"sin_period must be a positive number, found {self.sin_period!r}")
        if self.encoding not in ("spatial", "components"):
            raise ValueError(f"encoding must be 'spatial' or 'components', found {self.encoding!r}")


@dataclass(frozen=True)
class EvolutionSettings:
    """The family model's parameters (§6.2, §7.1.3). ``model`` "ga" is a plain generational
    GA: ``families`` is then its population, with one member and one round, and crossover
    children are mutated by ``mutation`` (the family model mutates through its members)."""

    model: str = "family"
    families: int = 100  # δ
    members: int = 10  # γ, head included
    rounds: int = 3  # simulate, (mimic, simulate) × (rounds - 1)
    imitation: float = 0.43  # λ
    mutation: float = 0.1  # σ of N(0, σ) per opinion
    carry_fraction: float = 0.3
    random_fraction: float = 0.1
    dominance: float = 0.75  # share of genes from the first-drawn parent
    generations: int = 300

    def __post_init__(self):
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}, found {self.model!r}")
        _check_positive_int("families", self.families)
        _check_positive_int("members", self.members)
        _check_positive_int("rounds", self.rounds)
        _check_positive_int("generations", self.generations, 0)
        for name in ("imitation", "carry_fraction", "random_fraction", "dominance"):
            _check_fraction(name, getattr(self, name))
        if not (isinstance(self.mutation, (int, float)) and self.mutation >= 0):
            raise ValueError(f"mutation must be a non-negative number, found {self.mutation!r}")
        if self.model == "ga" and (self.members != 1 or self.rounds != 1):
            raise ValueError("a plain GA has members = 1 and rounds = 1")

    @property
    def evaluation_budget(self) -> int:
        """Most evaluations one generation can need (unchanged members are not re-run)."""
        return self.families * (self.members + (self.rounds - 1) * (self.members - 1))

    def plain_ga(self) -> "EvolutionSettings":
        """A plain GA with the same evaluation budget per generation, for comparisons."""
        if self.model == "ga":
            return self
        return replace(self, model="ga", families=self.evaluation_budget, members=1, rounds=1)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "EvolutionSettings":
        return settings_from_dict(cls, d, "evolution")


@dataclass(frozen=True)
class Preset:
    """A named run size: evolution settings plus the physics settings it changes."""

    evolution: EvolutionSettings
    physics: tuple[tuple[str, object], ...] = ()  # overrides of sim.settings.PhysicsSettings

    def physics_overrides(self) -> dict:
        return dict(self.physics)


PRESETS: dict[str, Preset] = {
    "thesis": Preset(EvolutionSettings()),
    "interactive": Preset(EvolutionSettings(families=12, members=5, rounds=3, generations=100)),
    "smoke": Preset(EvolutionSettings(families=4, members=3, rounds=2, generations=3), (("episode_steps", 200),)),
}


def preset(name: str) -> Preset:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name]
