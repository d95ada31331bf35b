"""Body edits that keep what was learned: map a genome from one body's network onto another's.

(The cpg and hybrid genomes: :mod:`evolution.remap.cpg`; every variant: :mod:`evolution.remap.plan`.)

The network (§7.2.4, :mod:`evolution.controllers.network`) is input → hidden → 27 output nodes per joint
(§7.2.3). Its genome is [W1 | b1 | W2 | b2]. After a body edit, each weight is either tied to
body elements that exist in both bodies, and keeps its value, or it is new and starts from
the usual initialisation (N(0, 1) opinions, §6.2, unless the caller passes another):

* an input belongs to one body element: a segment (``segment positions`` / ``velocities``
  of the vector variants, matched by the file's ``segmentID``), a joint (the joint-space
  data and the previous output, matched by the file's (parent, child) ids and the joint
  type: a hinge that became a ball joint is a different input), or nothing (the ``sin``
  stimulus, the same for every body);
* a hidden node belongs to no body element (the hidden layer has the same size for every
  body, §7.2.4), so b1 is always carried;
* output node k of joint j (27 per joint, §7.2.3) belongs to joint j (matched as above).

W1[h, i] is carried when input i is; W2[o, h] and b2[o] when output o is. A geometry-only
edit (dimensions, positions, axes, limits) carries every weight unchanged; removing a leaf
segment and its joint carries every weight of what remains.

Which input belongs to which element is computed here from the variant's public layout
(:meth:`evolution.controllers.inputs.Variant.describe`: the parts, their kinds and counts; the layout
is all vector parts first, then all scalar parts, each part element after element) and the
body's ordering rules (segments in tree order without the base; a part ``… (ball joints)``
has one element per ball joint, ``… (hinges)`` one per hinge, in joint order). The inputs of
a part this module does not know are carried only when the two bodies have the same
structure (same segments and joints in the same order), else they count as new: never a
guess.

No library maps neural-network weights between articulated bodies, hence this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from evolution.controllers.inputs import Variant
from evolution.controllers.network import NetworkShape
from evolution.controllers.output import NODES_PER_JOINT
from evolution.settings import THESIS_VARIANTS, ControllerSettings
from sim.body import Body, JointType
from sim.settings import PhysicsSettings

__all__ = ["NETWORK_VARIANTS", "GenomeMap", "Remapped", "plan_remap", "remap_genome", "remap_population",
           "input_elements", "network_shape", "normal_init"]

#: The variants whose genome is the thesis network alone (§7.2.4), mapped here; ``cpg`` and
#: ``hybrid`` (gait genes, §8.6.4) are mapped by :mod:`evolution.remap.cpg`.
NETWORK_VARIANTS = THESIS_VARIANTS
#: Input parts that belong to no body element (the same input for every body).
BODY_FREE_PARTS = ("sin stimulus",)
#: Parts with one element per non-base segment, tree order (the vector variants).
SEGMENT_PARTS = ("segment positions", "segment velocities")

Init = Callable[[np.random.Generator, int], np.ndarray]


def normal_init(rng: np.random.Generator, n: int) -> np.ndarray:
    """The usual initialisation: N(0, 1) opinions (§6.2, :func:`evolution.controllers.network.random_genome`)."""
    return rng.standard_normal(n)


def joint_key(j) -> tuple:
    """A joint's identity across body edits: the file's (parent, child) ids and its type."""
    return ("joint", j.parent, j.child, int(j.type))


def network_shape(variant: Variant, body: Body, settings: ControllerSettings) -> NetworkShape:
    """The network shape :class:`evolution.controllers.neural.NeuralController` builds."""
    return NetworkShape(variant.size, settings.hidden, NODES_PER_JOINT * len(body.joints))


def _structure(body: Body) -> tuple:
    return (body.base, tuple(body.order[1:]), tuple(joint_key(j) for j in body.joints))


def input_elements(variant: Variant, body: Body) -> list[tuple]:
    """One key per network input, in input order: which body element the input belongs to.

    A key is ``(part name, element, slot)``: ``element`` is ``("segment", id)``, a
    :func:`joint_key` or ``("none", index)``; ``slot`` is the index of the input within its
    element's encoding. Two inputs of two bodies' networks mean the same when their keys are
    equal (the caller also checks that the element's encoding has the same size).
    """
    structure_known = True  # False once a part of unknown meaning is seen
    segments = [("segment", s) for s in body.order[1:]]
    balls = [joint_key(j) for j in body.joints if j.type == JointType.BALL]
    hinges = [joint_key(j) for j in body.joints if j.type == JointType.HINGE]
    parts = variant.describe()
    # the layout: all vector parts (describe order), then all scalar parts
    ordered = [p for p in parts if p["kind"] == "vectors"] + [p for p in parts if p["kind"] == "scalars"]
    keys: list[tuple] = []
    for p in ordered:
        name, count, n_inputs = p["name"], p["count"], p["inputs"]
        if name in SEGMENT_PARTS:
            elements = segments
        elif name.endswith("(ball joints)"):
            elements = balls
        elif name.endswith("(hinges)"):
            elements = hinges
        elif name in BODY_FREE_PARTS:
            elements = [("none", k) for k in range(count)]
        else:
            structure_known = False
            elements = [("unknown", k) for k in range(count)]
        if len(elements) != count or n_inputs % max(count, 1):
            raise ValueError(f"input part {name!r} has {count} elements and {n_inputs} inputs, "
                             f"which does not match the body {body.name!r}")
        per = n_inputs // count if count else 0
        keys.extend((name, e, s) for e in elements for s in range(per))
    if len(keys) != variant.size:
        raise ValueError(f"the input parts of variant {variant.id!r} describe {len(keys)} inputs, "
                         f"the network has {variant.size}")
    if not structure_known:
        keys = [k if k[1][0] != "unknown" else (k[0], ("unknown", _structure(body), k[1][1]), k[2]) for k in keys]
    return keys


def _index_map(new_keys: list, old_keys: list) -> np.ndarray:
    where = {k: i for i, k in enumerate(old_keys)}
    return np.array([where.get(k, -1) for k in new_keys], dtype=np.intp)


@dataclass(frozen=True)
class Remapped:
    """One remapped genome: ``carried`` genes kept their old value, ``new`` were initialised."""

    genome: np.ndarray
    carried: int
    new: int

    @property
    def carried_fraction(self) -> float:
        total = self.carried + self.new
        return self.carried / total if total else 1.0


class SourceCounts:
    """``carried`` and ``new`` genes of a map whose ``source`` gives, per new gene, the old
    gene it takes its value from (−1: none)."""

    source: np.ndarray

    @property
    def carried(self) -> int:
        return int(np.count_nonzero(self.source >= 0))

    @property
    def new(self) -> int:
        return int(self.source.shape[0] - self.carried)


@dataclass(frozen=True)
class GenomeMap(SourceCounts):
    """Where each gene of the new body's genome comes from in the old body's genome.

    ``source[k]`` is the old genome index of new gene k, or -1 for a new gene. Plan once with
    :func:`plan_remap`, then :meth:`apply` to every genome of a population.
    """

    old_shape: NetworkShape
    new_shape: NetworkShape
    source: np.ndarray  # (new genome length,) intp
    inputs_carried: int
    inputs_new: int
    joints_carried: int
    joints_new: int
    joints_dropped: int

    @property
    def dropped(self) -> int:
        """Genes of the old genome that have no place in the new one."""
        return self.old_shape.genome_length - self.carried

    @property
    def identity(self) -> bool:
        return self.old_shape == self.new_shape and bool(
            np.array_equal(self.source, np.arange(self.source.shape[0])))

    def apply(self, genome: np.ndarray, rng: np.random.Generator | None = None, scale: float = 1.0,
              init: Init = normal_init) -> Remapped:
        """The genome on the new body. New genes are ``scale · init(rng, n_new)`` (the usual
        N(0, 1) by default; ``scale=0`` makes new inputs silent, so the shared joints act
        as before on the states they share). ``rng`` is needed only when there are new genes."""
        g = np.asarray(genome)
        if g.dtype != np.float64 or g.shape != (self.old_shape.genome_length,):
            raise ValueError(f"a genome for the old body is a float64 vector of length "
                             f"{self.old_shape.genome_length}, got {g.dtype} {g.shape}")
        out = np.empty(self.new_shape.genome_length)
        have = self.source >= 0
        out[have] = g[self.source[have]]
        n_new = int(self.source.shape[0] - np.count_nonzero(have))
        if n_new:
            if rng is None:
                raise ValueError(f"{n_new} genes are new: pass an rng to initialise them")
            fresh = np.asarray(init(rng, n_new), dtype=np.float64)
            if fresh.shape != (n_new,):
                raise ValueError(f"init returned shape {fresh.shape}, expected ({n_new},)")
            out[~have] = scale * fresh
        return Remapped(out, int(self.source.shape[0]) - n_new, n_new)

    def summary(self) -> dict:
        return {"carried": self.carried, "new": self.new, "dropped": self.dropped,
                "inputs_carried": self.inputs_carried, "inputs_new": self.inputs_new,
                "joints_carried": self.joints_carried, "joints_new": self.joints_new,
                "joints_dropped": self.joints_dropped}


def plan_remap(old_body: Body, new_body: Body, variant: str, settings: ControllerSettings | None = None,
               physics: PhysicsSettings | None = None, new_variant: str | None = None) -> GenomeMap:
    """Plan the mapping of ``variant`` genomes from ``old_body`` onto ``new_body`` (same
    controller settings: the hidden layer and the encodings stay as they are).

    ``new_variant`` (a fork with another variant): the hidden and output layers are the same
    for every variant (§7.2.4), so b1, W2 and b2 carry over; of W1 only the columns of
    inputs both variants have with the same encoding (the previous output of two plain, or
    of two qualitative, recurrent variants) carry, the rest is new. (Any variant:
    :func:`evolution.remap.plan.plan_remap`.)"""
    for v in (variant, new_variant or variant):
        if v not in NETWORK_VARIANTS:
            raise ValueError(f"cannot remap variant {v!r} genomes as a network: only the thesis' network variants"
                             f" ({', '.join(NETWORK_VARIANTS)}) are; evolution.remap.plan maps every variant")
    settings = settings or ControllerSettings()
    physics = physics or PhysicsSettings()
    old_v = Variant(variant, old_body, physics, settings)
    new_v = Variant(new_variant or variant, new_body, physics, settings)
    old_shape = network_shape(old_v, old_body, settings)
    new_shape = network_shape(new_v, new_body, settings)
    old_in, new_in = input_elements(old_v, old_body), input_elements(new_v, new_body)
    # an element is carried only when its encoding has the same size in both bodies
    def sizes(keys):
        n: dict = {}
        for name, e, _ in keys:
            n[(name, e)] = n.get((name, e), 0) + 1
        return n
    old_n, new_n = sizes(old_in), sizes(new_in)
    in_src = _index_map(new_in, old_in)
    for k, (name, e, _) in enumerate(new_in):
        if old_n.get((name, e)) != new_n[(name, e)]:
            in_src[k] = -1
    old_j = [joint_key(j) for j in old_body.joints]
    new_j = [joint_key(j) for j in new_body.joints]
    j_src = _index_map(new_j, old_j)
    out_src = (j_src[:, None] * NODES_PER_JOINT + np.arange(NODES_PER_JOINT)).reshape(-1)
    out_src[np.repeat(j_src < 0, NODES_PER_JOINT)] = -1
    h = settings.hidden
    hid_src = np.arange(h)

    o0, o1, o2, o3, _ = old_shape.offsets
    # W1[hid, in]: old index o0 + hid·n_in_old + in_src
    w1 = np.where(in_src[None, :] >= 0, o0 + hid_src[:, None] * old_shape.n_in + in_src[None, :], -1)
    b1 = o1 + hid_src
    w2 = np.where(out_src[:, None] >= 0, o2 + out_src[:, None] * h + hid_src[None, :], -1)
    b2 = np.where(out_src >= 0, o3 + out_src, -1)
    source = np.concatenate([w1.reshape(-1), b1, w2.reshape(-1), b2]).astype(np.intp)
    assert source.shape[0] == new_shape.genome_length
    n_carried_j = int(np.count_nonzero(j_src >= 0))
    return GenomeMap(
        old_shape=old_shape,
        new_shape=new_shape,
        source=source,
        inputs_carried=int(np.count_nonzero(in_src >= 0)),
        inputs_new=int(np.count_nonzero(in_src < 0)),
        joints_carried=n_carried_j,
        joints_new=len(new_j) - n_carried_j,
        joints_dropped=len(old_j) - n_carried_j,
    )


def remap_genome(genome: np.ndarray, old_body: Body, new_body: Body, variant: str,
                 rng: np.random.Generator | None = None, settings: ControllerSettings | None = None,
                 physics: PhysicsSettings | None = None, scale: float = 1.0,
                 init: Init = normal_init, new_variant: str | None = None) -> Remapped:
    """One genome of ``variant`` from ``old_body`` onto ``new_body`` (see :class:`GenomeMap`)."""
    return plan_remap(old_body, new_body, variant, settings, physics, new_variant).apply(genome, rng, scale, init)


def remap_population(genomes, old_body: Body, new_body: Body, variant: str,
                     rng: np.random.Generator | None = None, settings: ControllerSettings | None = None,
                     physics: PhysicsSettings | None = None, scale: float = 1.0,
                     init: Init = normal_init, new_variant: str | None = None) -> tuple[list[Remapped], GenomeMap]:
    """Every genome of a population (in order, new genes drawn from ``rng`` in that order),
    and the plan, whose :meth:`GenomeMap.summary` says how many weights were carried."""
    plan = plan_remap(old_body, new_body, variant, settings, physics, new_variant)
    return [plan.apply(g, rng, scale, init) for g in genomes], plan
