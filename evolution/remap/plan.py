"""One entry point for every variant: plan the remap of a variant's genomes onto an edited
body (or another variant) — the thesis' networks by :mod:`evolution.remap.network`, the cpg
and hybrid gaits (§8.6.4) by :mod:`evolution.remap.cpg` (docs/design.md §13).
"""

from __future__ import annotations

import numpy as np

from evolution.remap.cpg import CpgGenomeMap, plan_cpg_remap
from evolution.remap.network import GenomeMap, Init, Remapped, normal_init
from evolution.remap.network import plan_remap as plan_network_remap
from evolution.settings import ANIMATION_VARIANTS, VARIANTS, ControllerSettings
from sim.body import Body
from sim.settings import PhysicsSettings

__all__ = ["REMAPPABLE_VARIANTS", "plan_remap", "remap_genome"]

#: Every variant is remapped onto an edited body.
REMAPPABLE_VARIANTS = VARIANTS


def plan_remap(old_body: Body, new_body: Body, variant: str, settings: ControllerSettings | None = None,
               physics: PhysicsSettings | None = None, new_variant: str | None = None) -> GenomeMap | CpgGenomeMap:
    """The plan for ``variant`` genomes from ``old_body`` onto ``new_body`` (and ``new_variant``):
    a cpg or hybrid genome on either side is a gait (:func:`plan_cpg_remap`, which refuses a
    thesis variant on the other side in one line), else a network."""
    for v in (variant, new_variant or variant):
        if v not in REMAPPABLE_VARIANTS:
            raise ValueError(f"cannot remap variant {v!r} genomes: unknown variant; choose one of {', '.join(VARIANTS)}")
    if variant in ANIMATION_VARIANTS or (new_variant or variant) in ANIMATION_VARIANTS:
        return plan_cpg_remap(old_body, new_body, variant, settings, physics, new_variant)
    return plan_network_remap(old_body, new_body, variant, settings, physics, new_variant)


def remap_genome(genome: np.ndarray, old_body: Body, new_body: Body, variant: str,
                 rng: np.random.Generator | None = None, settings: ControllerSettings | None = None,
                 physics: PhysicsSettings | None = None, scale: float = 1.0,
                 init: Init = normal_init, new_variant: str | None = None) -> Remapped:
    """One genome of any variant onto ``new_body`` (:func:`plan_remap`, then its ``apply``)."""
    return plan_remap(old_body, new_body, variant, settings, physics, new_variant).apply(genome, rng, scale, init)
