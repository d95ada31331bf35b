"""The typed, immutable body description: what a parsed body file *is* (thesis §5.2, App. B).

Everything downstream (the DART world, the controllers, the UI) sees only these classes,
never tokens or text. All vectors are in the body file's own frame and units: x = the
body's right, y = up, z = forward (left-handed, as in the thesis' DirectX code); the
reflection into DART's z-up world lives in :mod:`sim.frames`.

Geometry rules (docs/design.md §2, verified against Appendix B's numbers):

* ``half_extents`` are half the box size along x, y, z;
* a joint's ``position`` is the vector from the parent's centre of mass (COM) to the joint;
* a segment's ``position`` is the vector from its COM to the joint attaching it to its
  parent, so ``child COM = parent COM + joint.position - child.position``; for the base
  segment it is its initial position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from functools import cached_property

Vec3 = tuple[float, float, float]


class SegmentType(IntEnum):
    """``segmentType`` values (App. B.3 header). 1 and 2 go beyond the thesis."""

    CUBOID = 0
    SPHERE = 1  # half_extents all equal: the radius
    CAPSULE = 2  # axis along the longest half-extent; the two others equal: the radius


class JointType(IntEnum):
    """``jointType`` values (App. B.2)."""

    BALL = 0  # 3 DOF: first axis, implicit axis (first x principal), principal axis
    HINGE = 1  # 1 DOF about its single axis


@dataclass(frozen=True)
class Segment:
    """One rigid segment (``segment`` block)."""

    id: int
    type: SegmentType
    half_extents: Vec3
    position: Vec3
    line: int = 0  # line of the ``segment`` keyword, for messages
    mass: float | None = None  # kg, ``segmentMass`` (beyond the thesis); None: the §7.1.1 rule

    @property
    def file_mass(self) -> float:
        """§7.1.1: mass = sqrt(x² + y² + z²) of the file dimensions (before scaling)."""
        return math.sqrt(sum(d * d for d in self.half_extents))


@dataclass(frozen=True)
class Joint:
    """One ``child`` entry: the joint between ``parent`` and ``child``.

    ``axes``: ball joints have (first, principal); hinges have (principal,).
    ``limits`` in degrees: ball joints have (first/implicit pair, principal pair)
    (App. B.2: the first pair bounds the first and the implicit third axis, the second
    pair the principal axis); hinges have one pair.
    """

    parent: int
    child: int
    type: JointType
    position: Vec3
    axes: tuple[Vec3, ...]
    limits: tuple[tuple[float, float], ...]
    line: int = 0  # line of the ``child`` keyword

    @property
    def dof(self) -> int:
        return 3 if self.type == JointType.BALL else 1


@dataclass(frozen=True)
class Body:
    """A whole articulated system: base segment, segments, joints (a tree from the base).

    ``segments`` keep file order; ``joints`` are in tree order (breadth-first from the
    base, children in file order), which is also the order of DOFs everywhere.
    """

    name: str
    base: int
    segments: tuple[Segment, ...]
    joints: tuple[Joint, ...]
    source: str = field(default="", repr=False, compare=False)

    # ---- lookups -------------------------------------------------------------------
    @cached_property
    def by_id(self) -> dict[int, Segment]:
        return {s.id: s for s in self.segments}

    def segment(self, segment_id: int) -> Segment:
        return self.by_id[segment_id]

    @cached_property
    def order(self) -> tuple[int, ...]:
        """Segment ids in tree order: the base, then each joint's child in joint order."""
        return (self.base,) + tuple(j.child for j in self.joints)

    @cached_property
    def parent_joint(self) -> dict[int, Joint]:
        return {j.child: j for j in self.joints}

    # ---- counts --------------------------------------------------------------------
    @property
    def dof(self) -> int:
        """Actuated degrees of freedom (the free root joint not counted)."""
        return sum(j.dof for j in self.joints)

    @property
    def n_ball(self) -> int:
        return sum(1 for j in self.joints if j.type == JointType.BALL)

    @property
    def n_hinge(self) -> int:
        return sum(1 for j in self.joints if j.type == JointType.HINGE)

    # ---- rest geometry (file frame, file units) -----------------------------------
    @cached_property
    def rest_com(self) -> dict[int, Vec3]:
        """COM of every segment at rest, before the body is set on the ground."""
        com: dict[int, Vec3] = {self.base: self.segment(self.base).position}
        for j in self.joints:
            p = com[j.parent]
            c = self.segment(j.child).position
            com[j.child] = tuple(p[k] + j.position[k] - c[k] for k in range(3))  # type: ignore[assignment]
        return com

    @cached_property
    def reference(self) -> int:
        """The reference segment: highest COM at rest (the head); ties go to the lower id.

        §7.1.4 measures height on it; §7.1.1 gives it 3x density.
        """
        return max(self.order, key=lambda s: (self.rest_com[s][1], -s))

    @cached_property
    def lowest_point(self) -> float:
        """Lowest y of any segment at rest (segments are axis-aligned at rest)."""
        return min(self.rest_com[s][1] - self.segment(s).half_extents[1] for s in self.order)

    @cached_property
    def feet(self) -> tuple[int, ...]:
        """The segments that touch the ground at rest (their lowest point is the body's),
        the base excepted, in tree order: what a gait is measured on. Empty for a body
        resting on its base alone."""
        low = self.lowest_point
        return tuple(
            s for s in self.order
            if s != self.base and self.rest_com[s][1] - self.segment(s).half_extents[1] - low <= 1e-9
        )

    @cached_property
    def highest_point(self) -> float:
        return max(self.rest_com[s][1] + self.segment(s).half_extents[1] for s in self.order)

    @property
    def standing_height(self) -> float:
        """Top of the highest segment above the sole, in file units."""
        return self.highest_point - self.lowest_point

    @cached_property
    def extent(self) -> float:
        """Largest distance from the base COM to any segment corner at rest (file units).

        The natural range for segment positions relative to the base (controllers).
        """
        b = self.rest_com[self.base]
        best = 0.0
        for s in self.order:
            c = self.rest_com[s]
            h = self.segment(s).half_extents
            d = math.sqrt(sum((abs(c[k] - b[k]) + h[k]) ** 2 for k in range(3)))
            best = max(best, d)
        return best

    def file_mass(self, head_density: float = 3.0) -> float:
        """Total §7.1.1 mass in file units (the reference segment weighted by its density);
        ``segmentMass`` statements are not counted (see :meth:`mass`)."""
        return sum(
            s.file_mass * (head_density if s.id == self.reference else 1.0) for s in self.segments
        )

    def segment_mass(self, segment_id: int, mass_scale: float, head_density: float) -> float:
        """A segment's mass in kg as the world is built with it: its ``segmentMass`` where the
        file gives one (docs/design.md §2), else §7.1.1's sqrt(x² + y² + z²) × ``mass_scale``,
        the reference segment ``head_density`` times as dense."""
        seg = self.segment(segment_id)
        if seg.mass is not None:
            return seg.mass
        return seg.file_mass * mass_scale * (head_density if segment_id == self.reference else 1.0)

    def mass(self, mass_scale: float, head_density: float) -> float:
        """The whole body's mass in kg (:meth:`segment_mass` of every segment)."""
        return sum(self.segment_mass(s.id, mass_scale, head_density) for s in self.segments)
