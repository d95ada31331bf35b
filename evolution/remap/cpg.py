"""Body edits that keep a gait: ``cpg`` and ``hybrid`` genomes mapped onto an edited body.

A cpg genome (§8.6.4, :mod:`evolution.controllers.cpg`, docs/design.md §4 and §13) says what
each DOF does: an oscillator (offset, a, b) at f or 2f, a left DOF of a mirror pair being its
right partner's mirror image half a period later. After a body edit, each DOF of the new body
is matched to the old body's by the joint's :func:`~evolution.remap.network.joint_key` (the
file's parent and child ids and the joint type) and the DOF's index within its joint, and
the new oscillator takes the old DOF's motion in gene units:

* the same harmonic (f or 2f) is needed, else the oscillator is new; a coefficient the old
  DOF had is carried (a left DOF's mirrored genes with their signs, a group's unit converted:
  a knee that was a leg DOF keeps its motion), an offset the old DOF did not have (an
  antisymmetric DOF's, fixed at 0) is new;
* so a pair whose mirror segment was edited away (or changed: a shorter foot has no mirror
  image) becomes two unpaired DOFs that move exactly as before, and a new pair whose right
  DOF is new takes the mirror image of its left DOF's motion;
* a reflex gain is carried when the new body's reflex drives at least one DOF its old one
  drove (or none in either body: an inert gene), the turn gene likewise; the frequency and
  servo-gain genes are always carried.

Every gene with no counterpart is 0: with all genes 0 the cpg controller *is* ``hold``, so a
new DOF holds its rest angle, an absent reflex or turn does nothing. The ``hybrid``'s network
part is mapped as :mod:`evolution.remap.network` maps a network of its input variant, its new
weights 0 too (a silent input; a new joint's outputs all 0.5, i.e. no correction). A variant
change between ``cpg`` and ``hybrid`` carries the cpg part and adds (or drops) the network.
A genome mapped onto the same body is returned unchanged, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evolution.controllers.cpg import GROUPS, CpgLayout
from evolution.remap.network import GenomeMap, Init, Remapped, SourceCounts, joint_key, normal_init, plan_remap
from evolution.settings import ANIMATION_VARIANTS, ControllerSettings
from sim.body import Body
from sim.settings import PhysicsSettings

__all__ = ["CpgGenomeMap", "dof_keys", "plan_cpg_remap"]


@dataclass(frozen=True)
class DofMotion:
    """What one DOF does under a layout: old gene per slot (offset, a, b; -1: fixed at 0),
    each slot's sign, the harmonic (1: f, 2: 2f) and the group's unit (rad per gene unit)."""

    genes: tuple[int, int, int]
    signs: tuple[float, float, float]
    harmonic: int
    unit: float


def dof_keys(layout: CpgLayout) -> list[tuple]:
    """One key per DOF (DOF order): its joint's :func:`joint_key` and its index in the joint."""
    keys: list[tuple] = [()] * layout.body.dof
    for j, dofs in zip(layout.body.joints, layout.symmetry.joint_dofs):
        for k, i in enumerate(dofs):
            keys[i] = (joint_key(j), k)
    return keys


def dof_motions(layout: CpgLayout) -> dict[int, DofMotion]:
    """Every oscillating DOF's motion, the pairs' left DOFs as mirror images (the rule of
    :meth:`evolution.controllers.cpg.CpgController.set_genome`)."""
    out = {}
    for o in layout.oscillators:
        genes = o.genes if len(o.genes) == 3 else (-1, *o.genes)
        unit, harmonic = GROUPS[o.group].unit, 2 if o.kind == "symmetric" else 1
        out[o.dof] = DofMotion(genes, (1.0, 1.0, 1.0), harmonic, unit)
        if o.kind == "pair":
            out[o.left] = DofMotion(genes, (o.sign, -o.sign, -o.sign), 1, unit)
    return out


def _mirrored(m: DofMotion | None, sign: float) -> DofMotion | None:
    """The right DOF's motion whose mirror image (sign convention ``sign``) is ``m``."""
    if m is None or m.harmonic != 1:
        return None
    return DofMotion(m.genes, (sign * m.signs[0], -sign * m.signs[1], -sign * m.signs[2]), 1, m.unit)


def _driven(keys: list[tuple], dofs: np.ndarray, mask: np.ndarray | None = None) -> set:
    return {keys[i] for r, i in enumerate(dofs) if mask is None or mask[r]}


def _cpg_source(old: CpgLayout, new: CpgLayout) -> tuple[np.ndarray, np.ndarray, int]:
    """Per new cpg gene its old gene (-1: new) and factor (sign × unit ratio), and how many
    of the new body's oscillators took an old DOF's motion."""
    source, factor = np.full(new.length, -1, dtype=np.intp), np.ones(new.length)
    source[:2] = (0, 1)  # frequency, servo gain
    old_keys, new_keys = dof_keys(old), dof_keys(new)
    carried = _oscillator_source(old, new, old_keys, new_keys, source, factor)
    _gain_source(old, new, old_keys, new_keys, source)
    return source, factor, carried


def _oscillator_source(old: CpgLayout, new: CpgLayout, old_keys, new_keys, source, factor) -> int:
    """Fill the oscillators' genes of ``source`` / ``factor``; how many took an old motion."""
    where = {k: i for i, k in enumerate(old_keys)}
    motions = dof_motions(old)
    carried = 0
    for o in new.oscillators:
        m = motions.get(where.get(new_keys[o.dof], -1))
        if m is None and o.kind == "pair":  # the right DOF is new: its mirror image of the left's motion
            m = _mirrored(motions.get(where.get(new_keys[o.left], -1)), o.sign)
        if m is None or m.harmonic != (2 if o.kind == "symmetric" else 1):
            continue
        carried += 1
        ratio = m.unit / GROUPS[o.group].unit
        for gene, slot in zip(o.genes, (0, 1, 2)[3 - len(o.genes):]):
            if m.genes[slot] >= 0:
                source[gene], factor[gene] = m.genes[slot], m.signs[slot] * ratio
    return carried


def _gain_source(old: CpgLayout, new: CpgLayout, old_keys, new_keys, source) -> None:
    """Fill the reflex gains', the turn gene's, the swing genes' and the placement genes' ``source``: carried where
    they drive a DOF they drove before (a reflex that drives none in either body: an inert
    gene, carried too)."""
    for r in range(min(old.n_reflex, new.n_reflex)):
        was = _driven(old_keys, old.reflex_dofs, old.reflex_matrix[:, r] != 0)
        now = _driven(new_keys, new.reflex_dofs, new.reflex_matrix[:, r] != 0)
        if was & now or not (was or now):
            source[new.reflex_genes[r]] = old.reflex_genes[r]
    if old.turn_gene is not None and new.turn_gene is not None and \
            _driven(old_keys, old.turn_dofs) & _driven(new_keys, new.turn_dofs):
        source[new.turn_gene] = old.turn_gene
    if old.swing_genes and new.swing_genes and \
            _driven(old_keys, old.swing_dofs) & _driven(new_keys, new.swing_dofs):
        source[list(new.swing_genes)] = old.swing_genes
    if old.place_genes and new.place_genes and \
            _driven(old_keys, old.place_dofs) & _driven(new_keys, new.place_dofs):
        source[list(new.place_genes)] = old.place_genes


@dataclass(frozen=True)
class CpgGenomeMap(SourceCounts):
    """Where each gene of the new body's cpg (or hybrid) genome comes from: ``source[k]`` the
    old gene (-1: new, 0), ``factor[k]`` what multiplies it. The counterpart of
    :class:`~evolution.remap.network.GenomeMap` (same :meth:`apply` and :meth:`summary`)."""

    old_length: int
    source: np.ndarray  # (new genome length,) intp
    factor: np.ndarray  # (new genome length,) float64
    oscillators_carried: int  # oscillators of the new body that move their DOF as the old genome did
    oscillators_new: int
    network: GenomeMap | None = None  # the hybrid's network part (None: no network on either side)

    @property
    def dropped(self) -> int:
        """Genes of the old genome that no new gene takes its value from."""
        return self.old_length - int(np.unique(self.source[self.source >= 0]).shape[0])

    @property
    def identity(self) -> bool:
        return self.old_length == self.source.shape[0] and bool(
            np.array_equal(self.source, np.arange(self.old_length)) and np.all(self.factor == 1.0))

    def apply(self, genome: np.ndarray, rng: np.random.Generator | None = None, scale: float = 1.0,
              init: Init = normal_init) -> Remapped:
        """The genome on the new body; new genes are 0 (``rng``, ``scale`` and ``init`` are
        accepted for :meth:`GenomeMap.apply`'s callers and not used: 0 is hold)."""
        g = np.asarray(genome)
        if g.dtype != np.float64 or g.shape != (self.old_length,):
            raise ValueError(f"a genome for the old body is a float64 vector of length {self.old_length},"
                             f" got {g.dtype} {g.shape}")
        if self.identity:
            return Remapped(g.copy(), self.old_length, 0)
        have = self.source >= 0
        out = np.zeros(self.source.shape[0])
        out[have] = g[self.source[have]] * self.factor[have]
        return Remapped(out, self.carried, self.new)

    def summary(self) -> dict:
        net = {"network": self.network.summary()} if self.network is not None else {}
        return {"carried": self.carried, "new": self.new, "dropped": self.dropped, "unit": "genes",
                "oscillators_carried": self.oscillators_carried,
                "oscillators_new": self.oscillators_new, **net}


def _refuse(variant: str, new_variant: str) -> None:
    for v in (variant, new_variant):
        if v not in ANIMATION_VARIANTS:
            other = new_variant if v == variant else variant
            raise ValueError(f"cannot remap variant {variant!r} genomes onto variant {new_variant!r}: a {other!r}"
                             f" genome is a gait (§8.6.4), a {v!r} genome a network's weights (§7.2); start it"
                             f" fresh instead")


def plan_cpg_remap(old_body: Body, new_body: Body, variant: str, settings: ControllerSettings | None = None,
                   physics: PhysicsSettings | None = None, new_variant: str | None = None) -> CpgGenomeMap:
    """Plan the mapping of ``variant`` (cpg or hybrid) genomes from ``old_body`` onto
    ``new_body`` and ``new_variant`` (cpg or hybrid; default the same)."""
    new_variant = new_variant or variant
    _refuse(variant, new_variant)
    settings = settings or ControllerSettings()
    old, new = CpgLayout(old_body), CpgLayout(new_body)
    source, factor, carried = _cpg_source(old, new)
    old_len = old.length
    net = None
    if "hybrid" in (variant, new_variant):
        net = plan_remap(old_body, new_body, settings.hybrid_input, settings, physics)
        n_new, n_old = net.new_shape.genome_length, net.old_shape.genome_length
        if variant == "hybrid":
            old_len += n_old
        if new_variant == "hybrid":
            part = np.where(net.source >= 0, net.source + old.length, -1) if variant == "hybrid" \
                else np.full(n_new, -1)
            source, factor = np.concatenate([source, part]).astype(np.intp), np.concatenate([factor, np.ones(n_new)])
        if variant != new_variant:
            net = None  # one side has no network: nothing of it is carried
    return CpgGenomeMap(old_len, source, factor, carried, len(new.oscillators) - carried, net)
