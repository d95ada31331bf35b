"""A neural controller: genome + variant + body → desired joint velocities (§7.2).

Follows the small controller protocol of :mod:`sim.controllers` (``reset(episode)``,
``act(episode)``), so :func:`sim.rollout.run` drives it like the reference controllers.
Deterministic; every buffer is allocated once, a new genome is copied into the policy's
weight matrices (:mod:`evolution.controllers.policy`: the forward pass and the 27-node decoding fused).
"""

from __future__ import annotations

import numpy as np

from evolution.controllers.inputs import Variant
from evolution.controllers.network import NetworkShape, random_genome
from evolution.controllers.output import NODES_PER_JOINT
from evolution.controllers.policy import Policy
from evolution.settings import ControllerSettings
from sim.body import Body
from sim.episode import Episode
from sim.settings import PhysicsSettings


class NeuralController:
    init_sigma = 1.0  # §6.2: initial opinions N(0, 1)

    def __init__(
        self,
        body: Body,
        variant: str = "sin",
        physics: PhysicsSettings | None = None,
        settings: ControllerSettings | None = None,
        genome: np.ndarray | None = None,
    ):
        physics = physics or PhysicsSettings()
        settings = settings or ControllerSettings()
        self.variant = Variant(variant, body, physics, settings)
        self.shape = NetworkShape(self.variant.size, settings.hidden, NODES_PER_JOINT * len(body.joints))
        self.policy = Policy(self.shape, [j.dof for j in body.joints], physics.max_joint_speed)
        self._x = self.policy.inputs  # the variant writes the network input here
        self._prev = np.zeros(body.dof)
        self.genome: np.ndarray | None = None
        if genome is not None:
            self.set_genome(genome)

    @property
    def input_size(self) -> int:
        return self.variant.size

    @property
    def genome_length(self) -> int:
        return self.shape.genome_length

    @property
    def gene_scale(self) -> np.ndarray:
        """Relative initial spread per opinion: all alike (§6.2)."""
        return np.ones(self.genome_length)

    def random_genome(self, rng: np.random.Generator) -> np.ndarray:
        """N(0, 1) opinions (§6.2) from a seeded generator."""
        return random_genome(self.shape, rng)

    def set_genome(self, genome: np.ndarray) -> None:
        if not isinstance(genome, np.ndarray) or genome.dtype != np.float64 or genome.shape != (self.genome_length,):
            raise ValueError(f"a genome for this controller is a float64 vector of length {self.genome_length}")
        self.policy.set_genome(genome)
        self.genome = genome

    def reset(self, episode: Episode) -> None:
        self._prev[:] = 0.0

    def act(self, episode: Episode) -> np.ndarray:
        self.variant.build(episode, self._prev, self._x)
        v = self.policy()
        self._prev[:] = v
        return v
