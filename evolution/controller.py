"""A neural controller: genome + variant + body → desired joint velocities (§7.2).

Follows the small controller protocol of :mod:`sim.controllers` (``reset(episode)``,
``act(episode)``), so :func:`sim.rollout.run` drives it like the reference controllers.
Deterministic; every buffer is allocated once, a new genome only re-points the network.
"""

from __future__ import annotations

import numpy as np

from sim.body import Body
from sim.episode import Episode
from sim.settings import PhysicsSettings

from .network import Network, NetworkShape, random_genome
from .output import NODES_PER_JOINT, OutputDecoder
from .settings import ControllerSettings
from .variants import Variant


class NeuralController:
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
        self.decoder = OutputDecoder([j.dof for j in body.joints], physics.max_joint_speed)
        self._x = np.zeros(self.variant.size)
        self._v = np.zeros(body.dof)
        self._prev = np.zeros(body.dof)
        self.net: Network | None = None
        if genome is not None:
            self.set_genome(genome)

    @property
    def input_size(self) -> int:
        return self.variant.size

    @property
    def genome_length(self) -> int:
        return self.shape.genome_length

    def random_genome(self, rng: np.random.Generator) -> np.ndarray:
        """N(0, 1) opinions (§6.2) from a seeded generator."""
        return random_genome(self.shape, rng)

    def set_genome(self, genome: np.ndarray) -> None:
        self.net = Network(genome, self.shape)

    def reset(self, episode: Episode) -> None:
        self._prev[:] = 0.0

    def act(self, episode: Episode) -> np.ndarray:
        x = self.variant.build(episode, self._prev, self._x)
        y = self.net.forward(x)
        v = self.decoder.decode(y, self._v)
        self._prev[:] = v
        return v
