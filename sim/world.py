"""Build a DART world from a body description exactly as docs/design.md §2–3 says (§4, §5.3, §7.1.1).

* one skeleton, a free root joint on the base segment; body nodes in tree order, each
  body node's frame at its segment's COM and axis-aligned with the world at rest;
* a ball-and-socket joint is an ``EulerJoint`` (XYZ: R = Rx(q0) Ry(q1) Rz(q2)) whose joint
  frame is rotated so that its three DOFs are the file's first axis, the implicit axis
  (first × principal in the file's numbers, App. B.2) and the principal axis, each with
  its own limits. The middle Euler slot is singular at ±90°, so when the first pair's
  range passes ±90° (the shoulders' ±100° swings) the principal axis takes the middle
  slot and the implicit axis the last, negated so the frame stays right-handed;
* a hinge is a ``RevoluteJoint`` about its axis; all limits enforced;
* every motor is a SERVO actuator (desired velocity, at most ``torque_limit``, §5.3);
* mass sqrt(x²+y²+z²) of the file dimensions × ``mass_scale``, the reference segment
  (the head) 3× dense (§7.1.1), or a segment's ``segmentMass`` in kg where the file gives
  one (docs/design.md §2); inertia from the shape and that mass;
* jointed neighbours do not collide, every other pair does, and everything collides with
  the ground (§7.1.1); every collision shape (ground included) has a dynamics aspect.
* the ground is one welded body node named "ground": the flat world's 400 m box, or the
  boxes of the settings' terrain (:mod:`sim.terrain`: a flat pad under the body at rest,
  the terrain beyond it), all on that node, so every contact with them is "on the ground";
* a capped cylinder is drawn as a ``CapsuleShape`` but, with FCL (the default) or DART's
  own detector, which do not support capsules, collides as a cylinder and two end spheres
  (collision-only shape nodes; see ``NATIVE_CAPSULE_DETECTORS``).

The controller-facing DOF order is the *file's*: for each joint in tree order, a ball
joint's (first, implicit, principal) axes, a hinge's one axis. ``dof_index`` and
``dof_sign`` map it onto DART's generalised coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import dartpy as dart
import numpy as np

from .body import Body, JointType, SegmentType
from .frames import FILE_TO_WORLD, FORWARD, to_world
from .settings import PhysicsSettings
from .terrain import PAD_MARGIN, Ground, Terrain

ROOT_DOFS = 6  # the free joint of the base segment


def make_collision_detector(name: str):
    return {
        "fcl": dart.collision.FCLCollisionDetector,
        "dart": dart.collision.DARTCollisionDetector,
        "bullet": dart.collision.BulletCollisionDetector,
        "ode": dart.collision.OdeCollisionDetector,
    }[name]()


@dataclass
class BodyWorld:
    """A built world and the facts about it that stepping and reading need."""

    body: Body
    settings: PhysicsSettings
    world: object  # dart.simulation.World
    skeleton: object  # dart.dynamics.Skeleton
    body_nodes: list  # in body.order (tree order)
    joints: list  # DART joints of body.joints, same order
    dof_index: np.ndarray  # (body.dof,) int: DART generalised-coordinate index of each file DOF
    dof_sign: np.ndarray  # (body.dof,) float ±1
    lower: np.ndarray  # (body.dof,) rad, file convention
    upper: np.ndarray  # (body.dof,) rad
    rest_positions: np.ndarray  # (ROOT_DOFS + dart dofs,) generalised coordinates at rest
    reference_index: int  # index into body_nodes of the reference segment
    rest_reference_height: float  # m, COM height of the reference segment at rest
    rest_base_com: np.ndarray  # (3,) m
    masses: np.ndarray  # (n_segments,) kg, tree order
    ground: str = "ground"  # name of the ground's body node (contacts with it are "on the ground")
    terrain: Ground | None = None  # the terrain's layout; None: the flat world

    @property
    def total_mass(self) -> float:
        return float(self.masses.sum())


def dof_axes(joint) -> np.ndarray:
    """(dof, 3) world unit axes of a joint's DOFs in file order, at rest: a positive
    angle turns the child about its axis by the right-hand rule in the world. A ball
    joint's are (first, implicit, principal): implicit = first × principal in file
    numbers, which under the reflection into the world is -(f × p) = p × f."""
    if joint.type == JointType.BALL:
        f, p = (to_world(a) for a in joint.axes)
        f, p = f / np.linalg.norm(f), p / np.linalg.norm(p)
        return np.array([f, np.cross(p, f), p])
    a = to_world(joint.axes[0])
    return (a / np.linalg.norm(a))[None, :]


def _ball_frame(first_w: np.ndarray, principal_w: np.ndarray, limits):
    """Joint-frame rotation, and for each file axis (first, implicit, principal) its Euler
    slot, sign and limits in DART's convention (the axes as :func:`dof_axes` gives them)."""
    f = first_w / np.linalg.norm(first_w)
    p = principal_w / np.linalg.norm(principal_w)
    implicit = np.cross(p, f)  # the y column of the right-handed frame (f, ·, p): see dof_axes
    (lo1, hi1), (lo2, hi2) = limits
    if max(abs(lo1), abs(hi1)) >= 90.0:
        # keep the wide first pair out of the singular middle slot: (first, principal, -implicit)
        rot = np.column_stack([f, p, -implicit])
        slots = [(0, 1.0), (2, -1.0), (1, 1.0)]
    else:
        rot = np.column_stack([f, implicit, p])
        slots = [(0, 1.0), (1, 1.0), (2, 1.0)]
    file_limits = [(lo1, hi1), (lo1, hi1), (lo2, hi2)]
    return rot, slots, file_limits


def _segment_shape(seg, unit: float):
    """DART shape and its rotation in the body-node frame (world-aligned at rest)."""
    h = np.abs(to_world(seg.half_extents)) * unit
    if seg.type == SegmentType.CUBOID:
        return dart.dynamics.BoxShape(2.0 * h), np.eye(3)
    if seg.type == SegmentType.SPHERE:
        return dart.dynamics.SphereShape(float(h[0])), np.eye(3)
    # capsule: axis along the longest half-extent, radius the others (checked by the parser)
    axis = int(np.argmax(h))
    radius = float(np.min(h))
    height = 2.0 * (float(h[axis]) - radius)
    rot = np.eye(3)
    if axis != 2:  # CapsuleShape lies along its local z; turn z onto the world axis
        other = (axis + 1) % 3
        z = np.eye(3)[axis]
        x = np.eye(3)[other]
        rot = np.column_stack([x, np.cross(z, x), z])
    return dart.dynamics.CapsuleShape(radius, height), rot


def _shape_node(
    body_node,
    shape,
    rot: np.ndarray,
    settings: PhysicsSettings,
    offset=None,
    visual: bool = True,
    collision: bool = True,
):
    node = body_node.createShapeNode(shape)
    if not np.allclose(rot, np.eye(3)) or offset is not None:
        t = dart.math.Isometry3()
        t.set_rotation(rot)
        if offset is not None:
            t.set_translation(np.asarray(offset, dtype=float))
        node.setRelativeTransform(t)
    if visual:
        node.createVisualAspect()
    if collision:
        node.createCollisionAspect()
    dyn = node.createDynamicsAspect()
    dyn.setFrictionCoeff(settings.friction)
    dyn.setRestitutionCoeff(settings.restitution)
    return node


NATIVE_CAPSULE_DETECTORS = ("bullet", "ode")
"""Collision detectors that handle ``CapsuleShape`` themselves. FCL (the default) and DART's
own detector do not: FCL silently replaces a capsule by a 0.1 m sphere (with an error on
stderr at every reset), so there a capsule collides as what it is made of, a cylinder and
two end spheres (collision-only shape nodes; the capsule node stays the visual)."""


def _capsule_collision_nodes(body_node, shape, rot: np.ndarray, settings: PhysicsSettings) -> None:
    radius = float(shape.getRadius())
    height = float(shape.getHeight())
    axis = rot[:, 2]  # the capsule's local z in the body-node frame
    if height > 0.0:
        _shape_node(body_node, dart.dynamics.CylinderShape(radius, height), rot, settings, visual=False)
    for end in (0.5 * height, -0.5 * height):
        _shape_node(
            body_node, dart.dynamics.SphereShape(radius), np.eye(3), settings, offset=end * axis, visual=False
        )


def _iso(rot: np.ndarray, trans: np.ndarray):
    t = dart.math.Isometry3()
    t.set_rotation(rot)
    t.set_translation(trans)
    return t


def build_world(body: Body, settings: PhysicsSettings | None = None) -> BodyWorld:
    """A DART world holding the body standing at rest on the ground of ``settings.terrain``
    (flat by default; docs/design.md §2–3)."""
    s = settings or PhysicsSettings()
    unit = s.unit_length
    skel = dart.dynamics.Skeleton(body.name or "body")
    nodes: dict[int, object] = {}
    joints = []
    dof_index: list[int] = []
    dof_sign: list[float] = []
    lower: list[float] = []
    upper: list[float] = []
    masses = []

    def finish_node(seg_id: int, bn) -> None:
        seg = body.segment(seg_id)
        shape, rot = _segment_shape(seg, unit)
        if seg.type == SegmentType.CAPSULE and s.collision_detector not in NATIVE_CAPSULE_DETECTORS:
            _shape_node(bn, shape, rot, s, collision=False)
            _capsule_collision_nodes(bn, shape, rot, s)
        else:
            _shape_node(bn, shape, rot, s)
        mass = body.segment_mass(seg_id, s.mass_scale, s.head_density)
        inertia = dart.dynamics.Inertia()
        inertia.setMass(mass)
        inertia.setMoment(rot @ shape.computeInertia(mass) @ rot.T)
        bn.setInertia(inertia)
        bn.setName(f"segment{seg_id}")
        nodes[seg_id] = bn
        masses.append(mass)

    # base: free joint at its initial position, lifted so the lowest point rests on z = 0
    base_com = to_world(body.rest_com[body.base]) * unit
    base_com[2] = (body.rest_com[body.base][1] - body.lowest_point) * unit
    root, base_bn = skel.createFreeJointAndBodyNodePair(None)
    root.setName("root")
    root.setTransformFromParentBodyNode(_iso(np.eye(3), base_com))
    finish_node(body.base, base_bn)

    next_dof = ROOT_DOFS
    for j in body.joints:
        parent = nodes[j.parent]
        child_seg = body.segment(j.child)
        if j.type == JointType.BALL:
            rot, slots, file_limits = _ball_frame(to_world(j.axes[0]), to_world(j.axes[1]), j.limits)
            dj, bn = skel.createEulerJointAndBodyNodePair(parent)
        else:
            axis = to_world(j.axes[0])
            rot = np.eye(3)
            slots, file_limits = [(0, 1.0)], [j.limits[0]]
            dj, bn = skel.createRevoluteJointAndBodyNodePair(parent)
            dj.setAxis(axis / np.linalg.norm(axis))
        dj.setName(f"joint{j.parent}-{j.child}")
        dj.setTransformFromParentBodyNode(_iso(rot, to_world(j.position) * unit))
        dj.setTransformFromChildBodyNode(_iso(rot, to_world(child_seg.position) * unit))
        for (slot, sign), (lo, hi) in zip(slots, file_limits):
            dlo, dhi = (lo, hi) if sign > 0 else (-hi, -lo)
            dj.setPositionLowerLimit(slot, np.radians(dlo))
            dj.setPositionUpperLimit(slot, np.radians(dhi))
            dj.setForceLowerLimit(slot, -s.torque_limit)
            dj.setForceUpperLimit(slot, s.torque_limit)
            dof_index.append(next_dof + slot)
            dof_sign.append(sign)
            lower.append(np.radians(lo))
            upper.append(np.radians(hi))
        next_dof += dj.getNumDofs()
        dj.setLimitEnforcement(True)
        dj.setActuatorType(dart.dynamics.ActuatorType.SERVO)
        joints.append(dj)
        finish_node(j.child, bn)

    # jointed neighbours pass through each other; every other pair collides (§7.1.1)
    skel.enableSelfCollisionCheck()
    skel.disableAdjacentBodyCheck()

    ground = dart.dynamics.Skeleton("ground")
    gj, gbn = ground.createWeldJointAndBodyNodePair(None)
    gbn.setName("ground")
    layout = terrain_ground(body, s)
    if layout is None:  # the flat world, exactly as it always was (bit-identical episodes)
        gj.setTransformFromParentBodyNode(_iso(np.eye(3), np.array([0.0, 0.0, -0.5])))
        _shape_node(gbn, dart.dynamics.BoxShape([400.0, 400.0, 1.0]), np.eye(3), s)
    else:
        for b in layout.boxes:
            node = _shape_node(gbn, dart.dynamics.BoxShape(np.array(b.size, dtype=float)), np.eye(3), s)
            node.setRelativeTransform(_iso(b.rotation(), b.world_centre()))

    world = dart.simulation.World()
    world.setGravity([0.0, 0.0, -s.gravity])
    world.setTimeStep(s.physics_dt)
    # the detector first: the world's default (FCL) would otherwise build (and complain
    # about) collision objects for the skeletons before they move to the chosen one
    world.getConstraintSolver().setCollisionDetector(make_collision_detector(s.collision_detector))
    world.addSkeleton(skel)
    world.addSkeleton(ground)

    body_nodes = [nodes[i] for i in body.order]
    ref_index = body.order.index(body.reference)
    return BodyWorld(
        body=body,
        settings=s,
        world=world,
        skeleton=skel,
        body_nodes=body_nodes,
        joints=joints,
        dof_index=np.array(dof_index, dtype=np.intp),
        dof_sign=np.array(dof_sign, dtype=float),
        lower=np.array(lower),
        upper=np.array(upper),
        rest_positions=np.array(skel.getPositions(), dtype=float),
        reference_index=ref_index,
        rest_reference_height=float(body_nodes[ref_index].getCOM()[2]),
        rest_base_com=np.array(base_bn.getCOM(), dtype=float),
        masses=np.array(masses),
        terrain=layout,
    )


def rest_footprint(body: Body, settings: PhysicsSettings | None = None) -> tuple[float, float]:
    """(behind, ahead): the body's extent at rest along the walking direction
    (:data:`sim.frames.FORWARD`), m in the world (segments are axis-aligned at rest)."""
    s = settings or PhysicsSettings()
    lo, hi = np.inf, -np.inf
    for sid in body.order:
        c = float(to_world(body.rest_com[sid]) @ FORWARD) * s.unit_length
        h = float(np.abs(to_world(body.segment(sid).half_extents)) @ np.abs(FORWARD)) * s.unit_length
        lo, hi = min(lo, c - h), max(hi, c + h)
    return lo, hi


def terrain_ground(body: Body, settings: PhysicsSettings | None = None) -> Ground | None:
    """The settings' terrain laid out for this body: its flat pad is the body's rest
    footprint widened by :data:`sim.terrain.PAD_MARGIN` each way (so the episode starts as on
    flat ground); None for flat ground. What the world is built with and the viewer draws."""
    s = settings or PhysicsSettings()
    t = Terrain.parse(s.terrain)
    if t.flat:
        return None
    lo, hi = rest_footprint(body, s)
    return t.layout((lo - PAD_MARGIN, hi + PAD_MARGIN))




def segment_geometry(body: Body, settings: PhysicsSettings | None = None) -> list[tuple[SegmentType, np.ndarray]]:
    """What a renderer draws, per segment in tree order: its type and its full size along
    the world axes in metres at rest (box edges; a sphere's diameter thrice; a capsule's
    bounding box, its axis along the largest entry). Shapes are centred on the segment's
    COM, which is the origin of its recorded pose."""
    s = settings or PhysicsSettings()
    out = []
    for sid in body.order:
        seg = body.segment(sid)
        out.append((seg.type, 2.0 * np.abs(to_world(seg.half_extents)) * s.unit_length))
    return out


__all__ = ["BodyWorld", "build_world", "dof_axes", "make_collision_detector", "rest_footprint", "segment_geometry",
           "terrain_ground", "ROOT_DOFS", "FILE_TO_WORLD"]
