"""Legs, knees, arms and trunk of a body, found from its geometry alone (nothing assumed),
as :mod:`sim.symmetry` finds mirror pairs; what the style measures (:mod:`sim.measure`)
are taken on.

All positions are the rest pose's, in the world frame (z up, the body facing +x, left +y).

* **Feet** are :attr:`sim.body.Body.feet`: the segments touching the ground at rest.
* **Leg** of a foot: the chain of segments from the base down to that foot.
* **Knee** of a leg: a hinge on that chain that bends in the sagittal plane (its axis
  within 45° of the lateral, world-y, axis), is not attached to the base (a thigh above
  it) and sits below the leg's last branching (its child's subtree holds no other foot);
  of several, the one nearest the leg's mid-height (between its first joint and the
  foot's sole). Humanoid: the 6→7 and 9→10 hinges; quadruped: the four shin hinges; the
  small body has none (its only hinge hangs from the base: a hip).
* **Arm**: a mirror-paired joint (:func:`sim.symmetry.find_symmetry`) that attaches a
  limb to a segment on the sagittal plane (both partners share their parent), whose
  subtree holds no foot (it does not touch the ground) and that sits above the base's
  centre of mass. Its child is the **upper arm**, whose long axis is the line from that
  joint (the shoulder) to the upper arm's centre of mass, fixed in the upper arm's frame.
  Humanoid: the shoulders 2→12 and 2→15; the quadruped's paired joints carry its feet and
  the small body has none: no arms.
* **Trunk**: the chain of segments from the base to the reference segment (the head, the
  highest at rest); the **torso** is its largest segment (file mass, §7.1.1) but the
  head — the humanoid's upper chest, the quadruped's and the small body's base. Body-node
  frames are world-aligned at rest, so the torso's rest-vertical axis (its frame's z) is
  its "up", vertical at rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .body import Body, JointType
from .frames import to_world
from .symmetry import find_symmetry
from .world import dof_axes

KNEE_AXIS_COS = math.cos(math.radians(45.0))  # a knee's axis: within 45° of the lateral axis


@dataclass(frozen=True)
class Leg:
    foot: int  # segment id
    partner: int | None  # the mirror-image foot (sim.symmetry), None for a foot on the plane or unpaired
    knee: int | None  # index into body.joints of its knee hinge, None if the leg has none


@dataclass(frozen=True)
class Arm:
    shoulder: int  # index into body.joints of the joint attaching the arm
    upper: int  # segment id of the upper arm (the shoulder's child)
    parent: int  # segment id the arm hangs from (on the sagittal plane)


@dataclass(frozen=True)
class Anatomy:
    legs: tuple[Leg, ...]  # one per foot, in body.feet order
    arms: tuple[Arm, ...]  # each mirror pair right then left
    trunk: tuple[int, ...]  # segment ids from the base to the head
    torso: int  # segment id


def _path_from_base(body: Body, segment: int) -> list[int]:
    path = [segment]
    while path[-1] != body.base:
        path.append(body.parent_joint[path[-1]].parent)
    return path[::-1]


def _subtree(body: Body, segment: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for j in body.joints:
        children.setdefault(j.parent, []).append(j.child)
    out, todo = set(), [segment]
    while todo:
        s = todo.pop()
        out.add(s)
        todo.extend(children.get(s, ()))
    return out


def joint_position(body: Body, k: int) -> np.ndarray:
    """World position (file units) of joint ``k`` at rest."""
    j = body.joints[k]
    return to_world(tuple(body.rest_com[j.parent][i] + j.position[i] for i in range(3)))


def find_anatomy(body: Body) -> Anatomy:
    """Legs (with knees), arms and trunk of ``body`` by the rules of this module."""
    joint_of_child = {j.child: k for k, j in enumerate(body.joints)}
    feet = set(body.feet)
    sym = find_symmetry(body)
    mirror_joint = {a: b for a, b in sym.pairs} | {b: a for a, b in sym.pairs}

    legs = []
    for f in body.feet:
        path = _path_from_base(body, f)
        chain = [joint_of_child[s] for s in path[1:]]
        top = joint_position(body, chain[0])[2]
        sole = to_world(body.rest_com[f])[2] - body.segment(f).half_extents[1]
        mid = 0.5 * (top + sole)
        knees = [k for k in chain
                 if body.joints[k].type == JointType.HINGE and body.joints[k].parent != body.base
                 and abs(dof_axes(body.joints[k])[0][1]) >= KNEE_AXIS_COS
                 and not (_subtree(body, body.joints[k].child) & feet) - {f}]
        knee = min(knees, key=lambda k: (abs(joint_position(body, k)[2] - mid), k)) if knees else None
        partner_joint = mirror_joint.get(joint_of_child[f])
        partner = body.joints[partner_joint].child if partner_joint is not None else None
        legs.append(Leg(f, partner if partner in feet else None, knee))

    base_z = to_world(body.rest_com[body.base])[2]
    arms = []
    for r, l in sym.pairs:
        jr, jl = body.joints[r], body.joints[l]
        if jr.parent != jl.parent or _subtree(body, jr.child) & feet or joint_position(body, r)[2] <= base_z:
            continue
        arms += [Arm(r, jr.child, jr.parent), Arm(l, jl.child, jl.parent)]

    trunk = tuple(_path_from_base(body, body.reference))
    candidates = [s for s in trunk if s != body.reference] or [body.base]
    torso = max(candidates, key=lambda s: (body.segment(s).file_mass, -trunk.index(s)))
    return Anatomy(tuple(legs), tuple(arms), trunk, torso)
