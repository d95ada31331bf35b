"""What a genome is for a strategy: its length and initial spread; seeded RNG states; a
genome packed into text, bit-exact (a start genome in the settings).

The RNG of every strategy is a ``numpy`` PCG64 Generator whose state (a JSON-able dict)
is part of the strategy's state, hence of the run's checkpoint.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field

import numpy as np

from evolution.settings import EvolutionSettings


@dataclass(frozen=True)
class GenomeSpace:
    """What a genome is: its length, the initial spread around 0 (σ), and each gene's
    relative share of it (``None``: all alike)."""

    length: int
    sigma: float = 1.0
    scale: np.ndarray | None = field(default=None, compare=False)

    @classmethod
    def of(cls, controller, settings: EvolutionSettings) -> "GenomeSpace":
        """The space of a controller (:mod:`evolution.controllers.factory`) under these settings."""
        sigma = settings.init_sigma if settings.init_sigma is not None else controller.init_sigma
        scale = np.asarray(controller.gene_scale, dtype=float)
        return cls(controller.genome_length, float(sigma), None if np.all(scale == 1.0) else scale)

    @property
    def stds(self) -> np.ndarray:
        """Per-gene initial standard deviations."""
        return self.sigma * (np.ones(self.length) if self.scale is None else self.scale)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One fresh genome, N(0, σ·scale) per gene (exactly N(0, 1) draws for σ = 1)."""
        g = rng.standard_normal(self.length)
        if self.sigma != 1.0 or self.scale is not None:
            g *= self.stds
        return g


def rng_from(state: dict) -> np.random.Generator:
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = state["rng"]
    return rng


def new_rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(seed))


def pack_genome(genome: np.ndarray) -> str:
    """A genome as text: its little-endian float64 bytes in base64 (bit-exact, unlike decimals)."""
    return base64.b64encode(np.ascontiguousarray(genome, dtype="<f8").tobytes()).decode("ascii")


def unpack_genome(text: str) -> np.ndarray:
    """The genome :func:`pack_genome` packed."""
    return np.frombuffer(base64.b64decode(text, validate=True), dtype="<f8").astype(np.float64)
