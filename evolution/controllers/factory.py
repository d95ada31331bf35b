"""The controller of a variant, whatever kind it is: one factory for evaluators, replays and UIs.

Every controller follows the protocol of :mod:`sim.controllers` (``reset(episode)``,
``act(episode)``) and carries its genome: ``genome_length``, ``set_genome(g)``,
``random_genome(rng)``, ``gene_scale`` (the relative initial spread of each gene) and
``init_sigma`` (the variant's own initial spread). The thesis' five variants are
:class:`~evolution.controllers.neural.NeuralController` (§7.2), ``cpg`` and ``hybrid`` the
force-animation controllers of :mod:`evolution.controllers.cpg` (§8.6.4).
"""

from __future__ import annotations

import numpy as np

from evolution.settings import VARIANTS, ControllerSettings
from sim.body import Body
from sim.settings import PhysicsSettings


def make_controller(
    body: Body,
    variant: str,
    physics: PhysicsSettings | None = None,
    settings: ControllerSettings | None = None,
    genome: np.ndarray | None = None,
):
    """The controller of ``variant`` for ``body`` (with ``genome`` set, if given)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}")
    if variant == "cpg":
        from evolution.controllers.cpg import CpgController

        return CpgController(body, physics, settings, genome)
    if variant == "hybrid":
        from evolution.controllers.cpg import HybridController

        return HybridController(body, physics, settings, genome)
    from evolution.controllers.neural import NeuralController

    return NeuralController(body, variant, physics, settings, genome)
