"""Settings of evolution and of the controllers, and the preset table (docs/design.md §6, §9).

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

THESIS_VARIANTS = ("sin", "quant-vector", "qual-vector", "quant-joint", "qual-joint")  # §7.2.4
ANIMATION_VARIANTS = ("cpg", "hybrid")  # §8.6.4's force animation, evolved (evolution.controllers.cpg)
VARIANTS = THESIS_VARIANTS + ANIMATION_VARIANTS
MODELS = ("family", "ga", "cmaes")
FITNESSES = ("thesis", "walking")  # §7.1.4, and evolution.evaluation.fitness.WalkingMonitor


def default_fitness(variant: str) -> str:
    """The thesis fitness for the thesis' variants, the walking fitness for the new ones."""
    return "thesis" if variant in THESIS_VARIANTS else "walking"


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
    cpg_frequency: float = 1.5  # Hz: the cpg's frequency at gene 0 (a brisk human step rate)
    hybrid_input: str = "quant-joint"  # the hybrid network's input: one of the thesis' variants
    hybrid_correction: float = 0.2  # the hybrid network's output (±max joint speed) is scaled by this

    def __post_init__(self):
        _check_positive_int("hidden", self.hidden)
        _check_positive_int("subdivisions", self.subdivisions)
        _check_positive_int("sin_subdivisions", self.sin_subdivisions)
        if not (isinstance(self.sin_period, (int, float)) and self.sin_period > 0):
            raise ValueError(f"sin_period must be a positive number, found {self.sin_period!r}")
        if self.encoding not in ("spatial", "components"):
            raise ValueError(f"encoding must be 'spatial' or 'components', found {self.encoding!r}")
        if not (isinstance(self.cpg_frequency, (int, float)) and self.cpg_frequency > 0):
            raise ValueError(f"cpg_frequency must be a positive number, found {self.cpg_frequency!r}")
        if self.hybrid_input not in THESIS_VARIANTS:
            raise ValueError(f"hybrid_input must be one of {', '.join(THESIS_VARIANTS)}, found {self.hybrid_input!r}")
        if not (isinstance(self.hybrid_correction, (int, float)) and self.hybrid_correction >= 0):
            raise ValueError(f"hybrid_correction must be a non-negative number, found {self.hybrid_correction!r}")


@dataclass(frozen=True)
class EvolutionSettings:
    """The family model's parameters (§6.2, §7.1.3). ``model`` "ga" is a plain generational
    GA: ``families`` is then its population, with one member and one round, and crossover
    children are mutated by ``mutation`` (the family model mutates through its members).
    ``model`` "cmaes" is CMA-ES (:mod:`evolution.strategies.cmaes`): ``families`` is its population
    size λ, one member, one round; ``init_sigma`` its initial step size σ₀, and genomes
    longer than ``cma_full_max`` use the separable (diagonal) CMA-ES.

    ``init_sigma`` is the spread of the initial genomes (and of the fresh random ones
    bred in, §7.1.3) around 0, N(0, σ) per opinion: ``None`` is the variant's own — 1 for
    the thesis' variants (§6.2's N(0, 1)), :data:`evolution.controllers.cpg.CPG_INIT_SIGMA` for cpg
    and hybrid. A small value (e.g. 0.1) starts the thesis' networks near zero output:
    near-zero desired velocities, i.e. a body that holds still and stands.

    ``start`` (CMA-ES only; ``evolab run --from-genome``) is the search's mean at generation
    0 (:func:`evolution.genome.pack_genome`: float64 bytes in base64, bit-exact), ``None`` the
    all-zero genome; being a setting, it is stored with the run, so a resumed run starts
    where the first one did."""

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
    init_sigma: float | None = None
    cma_full_max: int = 400  # genome length up to which CMA-ES learns a full covariance
    start: str | None = None  # CMA-ES' initial mean (evolution.genome.pack_genome), None: all zero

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
        if self.model == "cmaes" and (self.members != 1 or self.rounds != 1 or self.families < 4):
            raise ValueError("CMA-ES has members = 1, rounds = 1 and a population (families) of at least 4")
        if self.init_sigma is not None and not (
                isinstance(self.init_sigma, (int, float)) and not isinstance(self.init_sigma, bool)
                and self.init_sigma > 0):
            raise ValueError(f"init_sigma must be a positive number or None, found {self.init_sigma!r}")
        _check_positive_int("cma_full_max", self.cma_full_max, 0)
        if self.start is not None and (not isinstance(self.start, str) or self.model != "cmaes"):
            raise ValueError(f"a start genome seeds CMA-ES' mean; model {self.model!r} has none: use model cmaes"
                             f" (the walk preset)" if isinstance(self.start, str) else
                             f"start must be a packed genome (a base64 string) or None, found {type(self.start).__name__}")

    @property
    def evaluation_budget(self) -> int:
        """Most evaluations one generation can need (unchanged members are not re-run)."""
        return self.families * (self.members + (self.rounds - 1) * (self.members - 1))

    def plain_ga(self) -> "EvolutionSettings":
        """A plain GA with the same evaluation budget per generation, for comparisons."""
        if self.model == "ga":
            return self
        return replace(self, model="ga", families=self.evaluation_budget, members=1, rounds=1)

    def cmaes(self) -> "EvolutionSettings":
        """CMA-ES with λ = the same evaluation budget per generation, for comparisons."""
        if self.model == "cmaes":
            return self
        return replace(self, model="cmaes", families=max(4, self.evaluation_budget), members=1, rounds=1)

    def with_model(self, model: str) -> "EvolutionSettings":
        """These settings under another model, at the same evaluation budget per generation."""
        if model == self.model:
            return self
        if model == "ga":
            return self.plain_ga()
        if model == "cmaes":
            return self.cmaes()
        raise ValueError(f"model {model!r} needs its own family settings; choose a preset of the family model")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "EvolutionSettings":
        return settings_from_dict(cls, d, "evolution")


@dataclass(frozen=True)
class Preset:
    """A named run size: evolution settings plus the physics settings it changes, and
    optionally the variant and fitness it is meant for (else the caller's choice)."""

    evolution: EvolutionSettings
    physics: tuple[tuple[str, object], ...] = ()  # overrides of sim.settings.PhysicsSettings
    variant: str | None = None
    fitness: str | None = None  # one of FITNESSES; None: the variant's default_fitness
    body: str | None = None  # the bundled body it is sized for (informative)
    fitness_options: tuple[tuple[str, object], ...] = ()  # overrides of evolution.evaluation.fitness.FitnessRule

    def physics_overrides(self) -> dict:
        return dict(self.physics)

    def fitness_overrides(self) -> dict:
        return dict(self.fitness_options)


PRESETS: dict[str, Preset] = {
    "thesis": Preset(EvolutionSettings()),
    "interactive": Preset(EvolutionSettings(families=12, members=5, rounds=3, generations=100)),
    "smoke": Preset(EvolutionSettings(families=4, members=3, rounds=2, generations=3), (("episode_steps", 200),)),
    # the humanoid learning to walk (README "Walking"): cpg under CMA-ES, 10 s episodes
    "walk": Preset(EvolutionSettings(model="cmaes", families=16, members=1, rounds=1, generations=80),
                   (("episode_steps", 1000),), variant="cpg", fitness="walking", body="humanoid"),
    # walk, trained to take pushes and keep its heading (README "Walking: robustness"): every
    # episode of a generation shoved once the same way, back or forward up to 1 m/s, left or
    # right up to 0.5 m/s; no comparative early-out (the previous generation had other pushes)
    "walk-robust": Preset(EvolutionSettings(model="cmaes", families=16, members=1, rounds=1, generations=80),
                          (("episode_steps", 1000),), variant="cpg", fitness="walking", body="humanoid",
                          fitness_options=(("pushes", 1), ("push_min", 0.0), ("push_max", 1.0),
                                           ("push_side_max", 0.5), ("push_angles", "axes"),
                                           ("heading_weight", 5.0), ("early_out_from", 1.0))),
}


def preset(name: str) -> Preset:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name]
