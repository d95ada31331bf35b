"""The run configuration: everything that defines a run, as ONE record with one dict form.

:class:`RunConfig` is what the store keeps for every run, what a genome file carries and
what the evaluators are built from (:meth:`RunConfig.eval_context`). Its dict form
(:meth:`RunConfig.to_dict` / :meth:`RunConfig.from_dict`) is the only serialisation::

    {"body_name", "body_text", "variant", "preset", "seed",          # the run's identity
     "evolution": {...}, "physics": {...}, "controller": {...},       # its settings
     "fitness": {...}, "record_every": k}

The store keeps the identity keys as columns (they are listed and filtered) and the rest,
:data:`SETTINGS_KEYS`, as one JSON object (``runs.settings``). Keys missing from an older
record take the defaults of the dataclasses; unknown keys are refused.

Human actions (§8.1.1; docs/design.md §7) come from :mod:`evolution.strategies.breeding`; the selection modes
are the runner's: ``fitness`` (the thesis' lottery, marks steering it) and ``aesthetic``
(the person's picks are the parents).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Literal

from evolution.strategies.marks import ACTIONS
from evolution.evaluation.episode import EvalContext
from evolution.evaluation.fitness import FitnessRule
from evolution.settings import FITNESSES, VARIANTS, ControllerSettings, EvolutionSettings, default_fitness, preset
from sim.settings import PhysicsSettings, settings_from_dict

MODES = ("fitness", "aesthetic")
Mode = Literal[MODES]  # type: ignore[valid-type]  (built from the tuple: one list of names)
Action = Literal[ACTIONS]  # type: ignore[valid-type]

MAX_SEED = 2**63 - 1  # the store keeps it as a 64-bit integer
IDENTITY_KEYS = ("body_name", "body_text", "variant", "preset", "seed")
SETTINGS_KEYS = ("evolution", "physics", "controller", "fitness", "record_every")


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines a run (and is stored with it)."""

    body_name: str
    body_text: str
    variant: str = "sin"
    preset: str = "interactive"
    seed: int = 0
    evolution: EvolutionSettings = field(default_factory=EvolutionSettings)
    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    fitness: FitnessRule = field(default_factory=FitnessRule)
    record_every: int = 2  # pose frames every k control steps (50 Hz at 10 ms)

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; choose one of {', '.join(VARIANTS)}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or not 0 <= self.seed <= MAX_SEED:
            raise ValueError(f"seed must be an integer in 0..{MAX_SEED}, found {self.seed!r}")

    @classmethod
    def from_preset(cls, body_name: str, body_text: str, preset_name: str = "interactive", variant: str | None = None,
                    seed: int = 0, generations: int | None = None, model: str | None = None,
                    fitness: str | None = None, init_sigma: float | None = None,
                    terrain: str | None = None) -> "RunConfig":
        """A run of a named size (docs/design.md §9). ``None`` takes the preset's own choice (variant:
        else "sin"; model: the preset's; fitness: else the variant's default — §7.1.4 for the
        thesis' variants, walking for cpg and hybrid; terrain: the preset's physics, else flat);
        ``model`` "ga" and "cmaes" on a family preset get its evaluation budget per generation.
        A bad terrain is a ValueError of one line (:class:`sim.terrain.TerrainError`)."""
        p = preset(preset_name)
        variant = variant or p.variant or "sin"
        evo = p.evolution if model is None else p.evolution.with_model(model)
        if generations is not None:
            evo = replace(evo, generations=generations)
        if init_sigma is not None:
            evo = replace(evo, init_sigma=init_sigma)
        kind = fitness or p.fitness or default_fitness(variant)
        if kind not in FITNESSES:
            raise ValueError(f"unknown fitness {kind!r}; choose one of {', '.join(FITNESSES)}")
        physics = PhysicsSettings(**{**p.physics_overrides(), **({} if terrain is None else {"terrain": terrain})})
        rule = FitnessRule(kind=kind, **(p.fitness_overrides() if kind == "walking" else {}))  # its walking options
        return cls(body_name, body_text, variant, preset_name, seed, evo, physics, fitness=rule)

    def eval_context(self) -> EvalContext:
        """What an evaluator (and each of its workers) builds its world from."""
        return EvalContext(self.body_text, self.body_name, self.variant, self.physics, self.controller,
                           self.fitness, self.record_every)

    # ---- the one dict form -------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "body_name": self.body_name,
            "body_text": self.body_text,
            "variant": self.variant,
            "preset": self.preset,
            "seed": self.seed,
            "evolution": self.evolution.to_dict(),
            "physics": self.physics.to_dict(),
            "controller": asdict(self.controller),
            "fitness": asdict(self.fitness),
            "record_every": self.record_every,
        }

    def settings(self) -> dict:
        """The settings part of :meth:`to_dict` (what the store keeps as JSON)."""
        d = self.to_dict()
        return {k: d[k] for k in SETTINGS_KEYS}

    @classmethod
    def from_dict(cls, d: dict) -> "RunConfig":
        unknown = set(d) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"unknown run settings: {', '.join(sorted(unknown))}")
        parts = {
            "evolution": EvolutionSettings.from_dict,
            "physics": PhysicsSettings.from_dict,
            "controller": lambda v: settings_from_dict(ControllerSettings, v, "controller"),
            "fitness": lambda v: settings_from_dict(FitnessRule, v, "fitness"),
        }
        return cls(**{k: parts[k](v) if k in parts else v for k, v in d.items()})
