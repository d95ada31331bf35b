"""Left–right mirror symmetry of a body, found from its geometry alone (nothing assumed).

The sagittal plane is the vertical plane through the base segment's centre of mass with
the body's lateral axis (file x, world y) as its normal. Reflecting through it maps a
point (x, y, z) to (x, 2·y_base − y, z) and — rotation axes being axial vectors — an axis
a to −R a = (−a_x, a_y, −a_z) with R = diag(1, −1, 1).

* Segment t mirrors segment s when it has the same type and extents and its rest centre
  of mass is the mirror image of s's; a segment on the plane mirrors itself.
* Joint k mirrors joint j when k's child mirrors j's child, k's parent mirrors j's parent,
  both are of the same type and k sits at the mirror image of j's position; then every
  DOF d must satisfy mirror(axis_j[d]) = ±axis_k[d]: that sign s_d is the DOF's
  *convention*, q_k = s_d · q_j for the mirror-image motion (App. B's humanoid: −1 for the
  hips' and ankles' pitch, whose left first axis the file gives as −x; +1 for the knees).
  One DOF that does not map onto ±its partner's axis and the joints are not a pair.
* A joint mirroring itself (on the plane: the waist, the neck) has DOFs that map onto
  ± themselves: +1 (symmetric: pitch about the lateral axis) or −1 (antisymmetric: roll,
  yaw); an oblique axis on the plane maps onto neither and is left unpaired.
* For control (:mod:`evolution.controllers.cpg`, ``shapes=False``) a segment's own shape
  is not compared: segment t mirrors s when the joint hanging t sits at the mirror image of
  the one hanging s, on mirror-image parents, with the same type and mirrored axes. A
  motion is defined by the joints, so a right foot made 20 % shorter keeps its ankle's
  mirror oscillator, reflexes and turn (the edited-body benchmark), while a segment that
  moves a joint (a longer thigh moves the knee) still leaves what hangs from it unpaired.
* Joint limits are not compared: mirror motions are defined by the kinematics, and the
  thesis' humanoid gives both wrists' principal axes 0…70° about mirrored axes (limits of
  a mirror image would be −70…0), which would otherwise cost it its wrists.

On an asymmetric body, whatever has no mirror image is *unpaired*: no pair is invented.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import Body
from .frames import to_world
from .world import dof_axes

_AXIAL = np.array([-1.0, 1.0, -1.0])  # an axis under the reflection y -> -y: −R a


@dataclass(frozen=True)
class Symmetry:
    """Mirror facts of one body, by joint and by DOF (file DOF order)."""

    pairs: tuple[tuple[int, int], ...]  # (right joint, left joint) indices into body.joints
    central: tuple[int, ...]  # joints on the sagittal plane (each its own mirror)
    unpaired: tuple[int, ...]  # joints with no mirror image
    dof_partner: tuple[int, ...]  # per DOF: its mirror DOF (itself on the plane), -1 if none
    dof_sign: tuple[float, ...]  # per DOF: q_partner = sign · q in the mirror-image motion (0 if none)
    joint_dofs: tuple[tuple[int, ...], ...]  # per joint: its DOF indices

    @property
    def dof_pairs(self) -> list[tuple[int, int, float]]:
        """(right DOF, left DOF, sign) of every mirrored DOF pair."""
        return [(i, self.dof_partner[i], self.dof_sign[i]) for r, _ in self.pairs for i in self.joint_dofs[r]]


def find_symmetry(body: Body, tol: float = 1e-6, shapes: bool = True) -> Symmetry:
    """Mirror pairs and sign conventions of ``body`` (tolerance in file units); ``shapes``
    False compares joints only, not the segments' extents and centres."""
    base_y = to_world(body.rest_com[body.base])[1]

    def mirror_point(p: np.ndarray) -> np.ndarray:
        return np.array([p[0], 2.0 * base_y - p[1], p[2]])

    com = {s: to_world(body.rest_com[s]) for s in body.order}
    ext = {s: np.abs(to_world(body.segment(s).half_extents)) for s in body.order}
    joint_of_child = {j.child: k for k, j in enumerate(body.joints)}
    position = [to_world(tuple(body.rest_com[j.parent][i] + j.position[i] for i in range(3)))
                for j in body.joints]
    axes = [dof_axes(j) for j in body.joints]
    seg_mirror: dict[int, int | None] = {}
    for s in body.order:
        target = mirror_point(com[s])
        if shapes or s == body.base:
            match = [t for t in body.order
                     if body.segment(t).type == body.segment(s).type
                     and (not shapes or np.abs(ext[t] - ext[s]).max() <= tol)
                     and np.abs(com[t] - target).max() <= tol]
        else:  # the joint hanging s, mirrored (parents come first in body.order)
            a, mp = joint_of_child[s], seg_mirror[body.joints[joint_of_child[s]].parent]
            match = [body.joints[b].child for b in range(len(body.joints))
                     if mp is not None and body.joints[b].parent == mp
                     and body.joints[b].type == body.joints[a].type
                     and body.segment(body.joints[b].child).type == body.segment(s).type
                     and np.abs(position[b] - mirror_point(position[a])).max() <= tol
                     and all(abs(abs(float(np.dot(_AXIAL * axes[a][d], axes[b][d]))) - 1.0) <= tol
                             for d in range(body.joints[a].dof))]
        seg_mirror[s] = match[0] if len(match) == 1 else None
    starts = np.cumsum([0] + [j.dof for j in body.joints]).tolist()
    partner = [-1] * body.dof
    sign = [0.0] * body.dof
    pairs, central, unpaired = [], [], []
    for a, j in enumerate(body.joints):
        mc = seg_mirror[j.child]
        b = joint_of_child.get(mc) if mc is not None else None
        ok = (b is not None and seg_mirror[j.parent] == body.joints[b].parent
              and body.joints[b].type == j.type
              and np.abs(position[b] - mirror_point(position[a])).max() <= tol)
        signs = []
        if ok:
            for d in range(j.dof):
                dot = float(np.dot(_AXIAL * axes[a][d], axes[b][d]))
                signs.append(1.0 if abs(dot - 1.0) <= tol else (-1.0 if abs(dot + 1.0) <= tol else 0.0))
            if b != a and 0.0 in signs:
                ok = False
        if not ok:
            unpaired.append(a)
            continue
        if b == a:
            central.append(a)
            for d, s in enumerate(signs):
                if s != 0.0:
                    partner[starts[a] + d] = starts[a] + d
                    sign[starts[a] + d] = s
            continue
        for d, s in enumerate(signs):
            partner[starts[a] + d] = starts[b] + d
            sign[starts[a] + d] = s
        if position[a][1] < base_y:  # the right side (world −y) names the pair
            pairs.append((a, b))
    joint_dofs = tuple(tuple(range(starts[k], starts[k + 1])) for k in range(len(body.joints)))
    return Symmetry(tuple(pairs), tuple(central), tuple(unpaired), tuple(partner), tuple(sign), joint_dofs)
