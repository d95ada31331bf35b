"""The DART world built from body files, the episode API and the reference controllers
(docs/design.md §2–3; thesis §4, §5.3, §7.1.1, App. B).

Fast: every episode here is at most 5 s of simulated time, and the slow parts (the
limit sweep, the reference controllers) run each DOF or body once.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from functools import lru_cache

import dartpy as dart
import numpy as np
import pytest

from app.cli.main import main as cli_main
from sim.body import JointType, SegmentType
from sim.controllers import HoldController, NoneController
from sim.episode import Episode
from sim.frames import to_world
from sim.parser import load_body, parse_body
from sim.rollout import DROP_HEIGHT, run
from sim.settings import PhysicsSettings
from sim.world import ROOT_DOFS, build_world
from support import REPO

BODIES = REPO / "bodies"
BODY_NAMES = ("humanoid", "small", "quadruped")
DEG = np.pi / 180.0


@lru_cache(maxsize=None)
def body(name: str):
    return load_body(BODIES / f"{name}.body")


@lru_cache(maxsize=None)
def world(name: str):
    """A built world, for kinematic checks only (tests put it back to rest when done)."""
    return build_world(body(name))


@pytest.fixture
def humanoid_world():
    bw = world("humanoid")
    bw.skeleton.setPositions(bw.rest_positions)
    yield bw
    bw.skeleton.setPositions(bw.rest_positions)


# ---- helpers ------------------------------------------------------------------------
def node(bw, segment_id: int):
    return bw.body_nodes[bw.body.order.index(segment_id)]


def world_half_extents(bw, segment_id: int) -> np.ndarray:
    """Half-extents of a segment along the world axes at rest (m)."""
    seg = bw.body.segment(segment_id)
    return np.abs(to_world(seg.half_extents)) * bw.settings.unit_length


def joint_index(b, parent: int, child: int) -> int:
    return next(i for i, j in enumerate(b.joints) if (j.parent, j.child) == (parent, child))


def first_file_dof(b, joint_i: int) -> int:
    return sum(j.dof for j in b.joints[:joint_i])


def joint_world_position(dj) -> np.ndarray:
    t = dj.getChildBodyNode().getWorldTransform().matrix() @ dj.getTransformFromChildBodyNode().matrix()
    return t[:3, 3]


def contact_pairs(bw, group=None, option=None) -> set[tuple[str, str]]:
    """Body-node name pairs in contact, through the world's collision group and option
    (the option carries the collision filter: self-collision and adjacent-body rules)."""
    solver = bw.world.getConstraintSolver()
    group = group or solver.getCollisionGroup()
    option = option or solver.getCollisionOption()
    result = dart.collision.CollisionResult()
    group.collide(option, result)
    pairs = set()
    for c in result.getContacts():
        a = c.collisionObject1.getShapeFrame().asShapeNode().getBodyNodePtr().getName()
        b_ = c.collisionObject2.getShapeFrame().asShapeNode().getBodyNodePtr().getName()
        pairs.add(tuple(sorted((a, b_))))
    return pairs


def rotation_vector(r: np.ndarray) -> np.ndarray:
    """Axis × angle of a rotation matrix (angles below pi)."""
    angle = np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))
    if angle < 1e-12:
        return np.zeros(3)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return w / (2.0 * np.sin(angle)) * angle


def file_axes(j) -> list[np.ndarray]:
    """The file-frame axes of a joint in file DOF order (ball: first, implicit =
    first × principal in the file's numbers, principal; hinge: its axis), normalised."""
    if j.type == JointType.HINGE:
        axes = [np.array(j.axes[0])]
    else:
        f, p = np.array(j.axes[0]), np.array(j.axes[1])
        axes = [f, np.cross(f, p), p]
    return [a / np.linalg.norm(a) for a in axes]


def file_limits(j) -> list[tuple[float, float]]:
    if j.type == JointType.HINGE:
        return [j.limits[0]]
    return [j.limits[0], j.limits[0], j.limits[1]]


def cli_json(capsys, *argv) -> dict:
    assert cli_main(list(argv) + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


# ---- the humanoid summary -----------------------------------------------------------
def test_humanoid_summary_via_cli(capsys):
    d = cli_json(capsys, "check-body", str(BODIES / "humanoid.body"))
    assert d["segments"] == 18
    assert d["joints"] == {"ball": 13, "hinge": 4, "total": 17}
    assert d["dof"] == 43
    assert 1.7 < d["standing_height_m"] < 1.9
    assert d["base_segment"] == 4 and d["reference_segment"] == 0


def test_humanoid_dart_counts_and_height(humanoid_world):
    bw = humanoid_world
    skel = bw.skeleton
    assert skel.getNumBodyNodes() == 18
    assert skel.getNumDofs() == ROOT_DOFS + 43
    kinds = [type(j).__name__ for j in bw.joints]
    assert kinds.count("EulerJoint") == 13 and kinds.count("RevoluteJoint") == 4
    tops = [node(bw, s).getCOM()[2] + world_half_extents(bw, s)[2] for s in bw.body.order]
    assert 1.7 < max(tops) < 1.9  # the head's top, feet on z = 0


# ---- the rest pose ------------------------------------------------------------------
def test_rest_pose_upright_facing_forward(humanoid_world):
    bw = humanoid_world
    z = {s: node(bw, s).getCOM()[2] for s in bw.body.order}
    # upright: head > neck > chest > waist > hip > thighs > shins > feet
    for upper, lower in [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 7), (7, 8), (5, 9), (9, 10), (10, 11)]:
        assert z[upper] > z[lower]
    for s in bw.body.order:  # axis-aligned at rest
        assert np.allclose(node(bw, s).getWorldTransform().rotation(), np.eye(3), atol=1e-12)
    base = node(bw, 4).getCOM()
    assert abs(node(bw, 0).getCOM()[1] - base[1]) < 1e-9  # head centred over the waist
    assert node(bw, 0).getCOM()[0] > base[0]  # the head sits forward of the neck: faces +x
    for foot, shin in [(8, 7), (11, 10)]:
        c = node(bw, foot).getCOM()
        h = world_half_extents(bw, foot)
        toe, heel = c[0] + h[0], c[0] - h[0]
        ankle = joint_world_position(bw.joints[joint_index(bw.body, shin, foot)])[0]
        assert toe - ankle > 2.0 * (ankle - heel)  # the feet extend forward (+x), not back
        assert node(bw, 0).getCOM()[0] > heel


def test_rest_pose_feet_flat_on_the_ground(humanoid_world):
    bw = humanoid_world
    for foot in (8, 11):
        n = node(bw, foot)
        sole = n.getCOM()[2] - world_half_extents(bw, foot)[2]
        assert abs(sole) < 1e-6
        assert np.allclose(n.getWorldTransform().rotation()[:, 2], [0.0, 0.0, 1.0], atol=1e-12)
    lowest = min(node(bw, s).getCOM()[2] - world_half_extents(bw, s)[2] for s in bw.body.order)
    assert abs(lowest) < 1e-6


def test_rest_pose_arms_out_sideways_right_arm_at_minus_y(humanoid_world):
    bw = humanoid_world
    for upper_arm, hand, side in [(12, 14, -1.0), (15, 17, 1.0)]:
        shoulder = joint_world_position(bw.joints[joint_index(bw.body, 2, upper_arm)])
        h = node(bw, hand).getCOM()
        assert abs(h[2] - shoulder[2]) < 0.05  # at shoulder height
        assert side * h[1] > 0.7  # far out sideways: the T-pose
        assert abs(h[0] - shoulder[0]) < 0.05
    assert node(bw, 14).getCOM()[1] < 0.0  # the right hand is on the right (-y)


# ---- mass ---------------------------------------------------------------------------
def test_total_mass_matches_skeleton(capsys, humanoid_world):
    bw = humanoid_world
    d = cli_json(capsys, "check-body", str(BODIES / "humanoid.body"))
    assert bw.skeleton.getMass() == pytest.approx(bw.total_mass, rel=1e-12)
    assert bw.skeleton.getMass() == pytest.approx(d["mass_kg"], abs=1e-3)
    s = bw.settings
    assert bw.total_mass == pytest.approx(bw.body.file_mass(s.head_density) * s.mass_scale, rel=1e-12)


TWIN_CUBES = """\
basesegment 0
segment
segmentID 0
segmentType 0
segmentDimension 1.0, 1.0, 1.0
segmentPosition 0.0, 1.0, 0.0
segmentChildren
  child
    childID 1
    jointType 1
    jointPosition 0.0, 1.05, 0.0
    jointAxis 1.0, 0.0, 0.0
    jointConstraint -10, 10
segment
segmentID 1
segmentType 0
segmentDimension 1.0, 1.0, 1.0
segmentPosition 0.0, -1.05, 0.0
"""


def test_reference_segment_is_three_times_as_dense():
    b = parse_body(TWIN_CUBES, "twin.body")
    assert b.reference == 1  # the upper cube
    bw = build_world(b)
    lower, upper = node(bw, 0), node(bw, 1)
    assert upper.getMass() == pytest.approx(3.0 * lower.getMass(), rel=1e-12)
    # the humanoid's head (1, 1, 1) against the §7.1.1 mass of a plain segment of that size
    hw = world("humanoid")
    s = hw.settings
    assert node(hw, 0).getMass() == pytest.approx(3.0 * np.sqrt(3.0) * s.mass_scale, rel=1e-12)
    assert lower.getMass() == pytest.approx(np.sqrt(3.0) * s.mass_scale, rel=1e-12)


def test_a_segment_mass_is_the_body_nodes_mass_in_kg():
    """``segmentMass`` (docs/design.md §2): exactly that many kg on its body node, no head
    density on top (here the reference segment), the inertia the shape's for that mass; the
    other segment and every body without the statement keep §7.1.1's masses to the bit."""
    from app.cli.bodies import body_summary

    rule = build_world(parse_body(TWIN_CUBES, "twin.body"))
    text = TWIN_CUBES.replace("segmentPosition 0.0, -1.05, 0.0\n", "segmentPosition 0.0, -1.05, 0.0\nsegmentMass 7.25\n")
    b = parse_body(text, "twin.body")
    assert b.reference == 1 and b.segment(1).mass == 7.25
    bw = build_world(b)
    assert node(bw, 1).getMass() == 7.25
    assert node(bw, 0).getMass() == node(rule, 0).getMass()
    scale = 7.25 / node(rule, 1).getMass()  # a box's inertia is proportional to its mass
    assert node(bw, 1).getInertia().getMoment() == pytest.approx(
        scale * node(rule, 1).getInertia().getMoment(), rel=1e-12)
    assert bw.total_mass == pytest.approx(rule.total_mass - node(rule, 1).getMass() + 7.25, rel=1e-12)
    assert bw.skeleton.getMass() == pytest.approx(bw.total_mass, rel=1e-12)
    s = bw.settings
    assert b.mass(s.mass_scale, s.head_density) == pytest.approx(bw.total_mass, rel=1e-12)
    assert body_summary(b)["mass_kg"] == round(bw.total_mass, 3)
    for name in BODY_NAMES:  # the bundled bodies: the rule, bit for bit
        w = world(name)
        ref = w.body.reference
        assert [node(w, k).getMass() for k in w.body.order] == [
            w.body.segment(k).file_mass * s.mass_scale * (s.head_density if k == ref else 1.0) for k in w.body.order]


# ---- collisions ---------------------------------------------------------------------
def test_no_contacts_at_rest():
    for name in BODY_NAMES:
        bw = world(name)
        bw.skeleton.setPositions(bw.rest_positions)
        assert contact_pairs(bw) == set(), name


def test_jointed_neighbours_pass_through_others_collide(humanoid_world):
    """Right arm swung down 90° about the shoulder's implicit axis: the upper arm then
    overlaps the upper chest it is jointed to (no contact) and the lower chest, which it
    is not jointed to (contact)."""
    bw = humanoid_world
    b = bw.body
    k = first_file_dof(b, joint_index(b, 2, 12)) + 1  # implicit axis of the right shoulder
    q = bw.rest_positions.copy()
    for angle in (90.0, -90.0):
        q[bw.dof_index[k]] = bw.dof_sign[k] * angle * DEG
        bw.skeleton.setPositions(q)
        if node(bw, 14).getCOM()[2] < node(bw, 12).getCOM()[2] - 0.3:
            break
    else:
        pytest.fail("no implicit-axis angle swings the right arm down")
    pairs = contact_pairs(bw)
    assert ("segment12", "segment3") in pairs  # upper arm x lower chest: not jointed
    assert ("segment12", "segment2") not in pairs  # upper arm x upper chest: jointed
    # ... although the two boxes do overlap: an unfiltered check between just those two
    detector = bw.world.getConstraintSolver().getCollisionDetector()
    group = detector.createCollisionGroup()
    group.addShapeFramesOf(node(bw, 12))
    group.addShapeFramesOf(node(bw, 2))
    assert contact_pairs(bw, group, dart.collision.CollisionOption()) == {("segment12", "segment2")}


OVERLAPPING = """\
basesegment 0
segment
segmentID 0
segmentType 0
segmentDimension 1.0, 1.0, 1.0
segmentPosition 0.0, 5.0, 0.0
segmentChildren
  child
    childID 1
    jointType 0
    jointPosition 1.0, 0.0, 0.0
    jointAxis 1.0, 0.0, 0.0; 0.0, 1.0, 0.0
    jointConstraint -10, 10; -10, 10
segment
segmentID 1
segmentType 0
segmentDimension 1.0, 0.5, 0.5
segmentPosition -0.5, 0.0, 0.0
segmentChildren
  child
    childID 2
    jointType 1
    jointPosition 0.0, 0.0, 0.5
    jointAxis 1.0, 0.0, 0.0
    jointConstraint -10, 10
segment
segmentID 2
segmentType 1
segmentDimension 0.5, 0.5, 0.5
segmentPosition 0.5, 0.0, 0.2
"""


def test_overlapping_segments_collide_unless_jointed():
    """0 and 1 overlap (jointed), 1 and 2 overlap (jointed), 2 reaches into 0 (not jointed)."""
    bw = build_world(parse_body(OVERLAPPING, "overlap.body"))
    pairs = {p for p in contact_pairs(bw) if all(n.startswith("segment") for n in p)}
    assert pairs == {("segment0", "segment2")}


@pytest.mark.parametrize("name", BODY_NAMES)
def test_every_segment_collides_with_the_ground(name):
    """Lowering the whole body until one segment's lowest point is 1 mm below the ground
    gives a contact between it and the ground; 1 mm above, none. This also checks that
    spheres and capped cylinders collide with their true size (FCL has no capsule)."""
    bw = build_world(body(name))
    q0 = bw.rest_positions.copy()
    ground = bw.world.getSkeleton(1).getBodyNode(0).getName()
    for s in bw.body.order:
        bottom = node(bw, s).getCOM()[2] - world_half_extents(bw, s)[2]
        found = {}
        for dz in (-1e-3, 1e-3):
            q = q0.copy()
            q[5] += dz - bottom
            bw.skeleton.setPositions(q)
            found[dz] = tuple(sorted((f"segment{s}", ground))) in contact_pairs(bw)
        bw.skeleton.setPositions(q0)
        assert found == {-1e-3: True, 1e-3: False}, (name, s, bw.body.segment(s).type)


def test_dynamics_aspects_and_limit_enforcement():
    for name in BODY_NAMES:
        bw = world(name)
        w = bw.world
        n_collision = 0
        for i in range(w.getNumSkeletons()):
            skel = w.getSkeleton(i)
            for bn in skel.getBodyNodes():
                for k in range(bn.getNumShapeNodes()):
                    sn = bn.getShapeNode(k)
                    assert sn.hasDynamicsAspect(), (name, bn.getName())
                    n_collision += sn.hasCollisionAspect()
        assert n_collision >= len(bw.body.segments) + 1
        for j in bw.joints:
            assert j.areLimitsEnforced(), (name, j.getName())
            assert j.getActuatorType() == dart.dynamics.ActuatorType.SERVO
        assert bw.skeleton.isEnabledSelfCollisionCheck()
        assert not bw.skeleton.isEnabledAdjacentBodyCheck()


def test_capsules_and_spheres_are_built():
    bw = world("quadruped")
    types = {s.type for s in bw.body.segments}
    assert {SegmentType.SPHERE, SegmentType.CAPSULE} <= types
    shapes = set()
    for bn in bw.body_nodes:
        for k in range(bn.getNumShapeNodes()):
            shapes.add(type(bn.getShapeNode(k).getShape()).__name__)
    assert {"SphereShape", "CapsuleShape"} <= shapes


# ---- axis mapping -------------------------------------------------------------------
@pytest.mark.parametrize("name", BODY_NAMES)
def test_file_axes_land_on_the_dart_dofs_that_carry_their_limits(name):
    """Setting DART coordinate dof_index[k] to dof_sign[k]·θ rotates the child about the
    file's axis k (mapped into the world) by θ, and that coordinate's DART position
    limits are the file's limits for axis k (sign-adjusted)."""
    bw = build_world(body(name))
    b = bw.body
    skel = bw.skeleton
    k = 0
    for ji, j in enumerate(b.joints):
        dj = bw.joints[ji]
        first = dj.getIndexInSkeleton(0)
        for axis, (lo, hi) in zip(file_axes(j), file_limits(j)):
            idx, sign = int(bw.dof_index[k]), float(bw.dof_sign[k])
            assert first <= idx < first + dj.getNumDofs()
            slot = idx - first
            assert bw.lower[k] == pytest.approx(lo * DEG) and bw.upper[k] == pytest.approx(hi * DEG)
            dlo, dhi = dj.getPositionLowerLimit(slot), dj.getPositionUpperLimit(slot)
            if sign > 0:
                assert (dlo, dhi) == pytest.approx((lo * DEG, hi * DEG))
            else:
                assert (dlo, dhi) == pytest.approx((-hi * DEG, -lo * DEG))
            for theta in (0.3, -0.2):
                q = bw.rest_positions.copy()
                q[idx] = sign * theta
                skel.setPositions(q)
                r = node(bw, j.child).getWorldTransform().rotation()
                expected = to_world(axis) * theta
                assert np.allclose(rotation_vector(r), expected, atol=1e-9), (name, j, axis)
            k += 1
        if j.type == JointType.BALL:
            # the singular middle Euler slot carries a range strictly inside ±90°
            assert abs(dj.getPositionLowerLimit(1)) < 90 * DEG and abs(dj.getPositionUpperLimit(1)) < 90 * DEG
    skel.setPositions(bw.rest_positions)
    assert k == b.dof


@pytest.mark.parametrize("parent,child", [(2, 12), (2, 15)])
def test_shoulder_slots_and_limits(parent, child):
    bw = world("humanoid")
    b = bw.body
    ji = joint_index(b, parent, child)
    k = first_file_dof(b, ji)
    dj = bw.joints[ji]
    assert type(dj).__name__ == "EulerJoint"
    # file order: first (up: forward/back swing), implicit (up/down swing), principal (twist)
    assert np.degrees(bw.lower[k : k + 3]) == pytest.approx([-100, -100, -40])
    assert np.degrees(bw.upper[k : k + 3]) == pytest.approx([100, 100, 40])
    first = dj.getIndexInSkeleton(0)
    slots = [int(i) - first for i in bw.dof_index[k : k + 3]]
    # the two ±100° swings sit in the outer (non-singular) slots, the ±40° twist in the middle
    assert slots == [0, 2, 1]
    for slot, limit in [(0, 100), (2, 100), (1, 40)]:
        assert np.degrees([dj.getPositionLowerLimit(slot), dj.getPositionUpperLimit(slot)]) == pytest.approx(
            [-limit, limit]
        )


def _drive_one_dof(ep: Episode, k: int, speed: float, steps: int, gain: float = 10.0):
    """The hold controller's law on every DOF but k, which gets ``speed``."""
    v = np.empty(ep.dof)
    for _ in range(steps):
        np.multiply(ep.joint_angles(), -gain, out=v)
        v[k] = speed
        ep.step(v)


def _relative_rotation(ep: Episode, parent: int, child: int) -> np.ndarray:
    nodes = {s: ep.bw.body_nodes[ep.body.order.index(s)] for s in (parent, child)}
    rp = nodes[parent].getWorldTransform().rotation()
    rc = nodes[child].getWorldTransform().rotation()
    return rp.T @ rc


@pytest.mark.parametrize("upper_arm", [12, 15])
def test_shoulder_principal_axis_twists_the_arm_about_its_long_axis(upper_arm):
    ep = Episode(body("humanoid"))
    k = first_file_dof(ep.body, joint_index(ep.body, 2, upper_arm)) + 2
    _drive_one_dof(ep, k, 1.0, 30)
    twist = ep.joint_angles()[k]
    assert 0.2 < twist < 0.35
    r = _relative_rotation(ep, 2, upper_arm)
    long_axis = r[:, 1]  # the arm lies along world y at rest
    assert abs(long_axis[1]) > np.cos(1.0 * DEG)  # stays put (within 1°) ...
    assert np.degrees(np.arccos(np.clip(r[2, 2], -1, 1))) > 0.9 * np.degrees(twist)  # ... while the others turn
    assert np.linalg.norm(rotation_vector(r)) == pytest.approx(twist, abs=1.0 * DEG)


@pytest.mark.parametrize("upper_arm,forward", [(12, 1.0), (15, -1.0)])
def test_shoulder_first_axis_swings_the_arm_in_the_horizontal_plane(upper_arm, forward):
    ep = Episode(body("humanoid"))
    k = first_file_dof(ep.body, joint_index(ep.body, 2, upper_arm))
    _drive_one_dof(ep, k, 1.0, 30)
    swing = ep.joint_angles()[k]
    assert 0.2 < swing < 0.35
    r = _relative_rotation(ep, 2, upper_arm)
    outward = r[:, 1] * (-1.0 if upper_arm == 12 else 1.0)  # shoulder -> elbow direction
    assert abs(outward[2]) < np.sin(1.0 * DEG)  # stays horizontal
    assert forward * outward[0] == pytest.approx(np.sin(swing), abs=0.01)  # right arm forward, left back


# ---- joint limits ---------------------------------------------------------------------
def test_joint_limits_hold_when_driven_past_them():
    """Every DOF of the humanoid, alone, driven at +max speed for 0.5 s then -max speed for
    0.8 s (the others commanded to stand still), gravity off, lifted 1 m off the ground
    and the root locked, self-collision off, so that only the limits stop it: it reaches
    each limit and never passes it by more than 1° (checked every control step against
    BodyWorld.lower/upper). (Driving many DOFs at once is no good test: a light segment
    between two driven joints, e.g. the hip, spins faster than its torque-limited
    neighbours can follow, and those then move against their command.)"""
    ep = Episode(body("humanoid"))
    ep.bw.world.setGravity([0.0, 0.0, 0.0])
    lifted = ep.bw.rest_positions.copy()
    lifted[5] += 1.0  # the free joint's z translation
    ep.bw.rest_positions = lifted
    ep.bw.skeleton.disableSelfCollisionCheck()
    ep.bw.skeleton.getJoint(0).setActuatorType(dart.dynamics.ActuatorType.LOCKED)
    lo, hi = ep.bw.lower, ep.bw.upper
    vmax = ep.settings.max_joint_speed
    q = np.empty(ep.dof)
    for k in range(ep.dof):
        ep.reset()
        for speed, steps, target in ((vmax, 50, hi[k]), (-vmax, 80, lo[k])):
            cmd = np.zeros(ep.dof)
            cmd[k] = speed
            for _ in range(steps):
                ep.step(cmd)
                ep.joint_angles(q)
                assert lo[k] - 1.0 * DEG <= q[k] <= hi[k] + 1.0 * DEG, (k, np.degrees(q[k]))
            assert abs(q[k] - target) < 0.5 * DEG, (k, np.degrees(q[k]), np.degrees(target))
        assert not ep.blown_up


# ---- replays --------------------------------------------------------------------------
def _replay(ep: Episode, commands: np.ndarray, passive: slice):
    heights, angles, poses, dists = [], [], [], []
    for i, v in enumerate(commands):
        ep.step(None if passive.start <= i < passive.stop else v)
        heights.append(ep.height)
        dists.append(ep.distance)
        angles.append(ep.joint_angles().copy())
        pos, quat = ep.pose()
        poses.append(np.concatenate([pos, quat], axis=1))
    return np.array(heights), np.array(dists), np.array(angles), np.array(poses)


def test_replays_are_bit_identical():
    b = body("humanoid")
    rng = np.random.default_rng(20030101)
    s = PhysicsSettings()
    commands = rng.uniform(-s.max_joint_speed, s.max_joint_speed, size=(120, b.dof))
    passive = slice(60, 75)  # motors off for a while in the middle
    ep = Episode(b)
    first = _replay(ep, commands, passive)
    ep.reset()
    assert np.array_equal(ep.joint_angles(), np.zeros(b.dof))
    second = _replay(ep, commands, passive)
    third = _replay(Episode(b), commands, passive)
    for a, b2, c in zip(first, second, third):
        assert np.array_equal(a, b2)
        assert np.array_equal(a, c)
    assert np.ptp(first[0]) > 0.0 and np.ptp(first[2]) > 0.1  # something did happen


# ---- reference controllers ------------------------------------------------------------
@pytest.mark.parametrize("name", BODY_NAMES)
def test_none_falls_between_0_2_and_3_seconds(name):
    ep = Episode(body(name))
    r = run(ep, NoneController(), steps=300, monitor=lambda e: e.height < DROP_HEIGHT)
    assert r.fell_at is not None and 0.2 <= r.fell_at <= 3.0, r
    assert not r.blown_up


@pytest.mark.parametrize("name", BODY_NAMES)
def test_hold_stands_for_the_full_episode(name):
    ep = Episode(body(name))
    r = run(ep, HoldController())
    assert r.steps == ep.settings.episode_steps and r.sim_seconds == pytest.approx(5.0)
    assert r.min_height > 0.9, r
    assert r.fell_at is None and not r.blown_up


def test_simulate_cli_json(capsys):
    d = cli_json(capsys, "simulate", str(BODIES / "small.body"), "--controller", "hold", "--seconds", "1")
    assert d["steps"] == 100 and d["fell_at"] is None and d["min_height"] > 0.9
    d = cli_json(capsys, "simulate", str(BODIES / "small.body"), "--controller", "none", "--seconds", "3")
    assert 0.2 <= d["fell_at"] <= 3.0 and d["min_height"] < DROP_HEIGHT


BROKEN_LINE = re.compile(r"^(?P<file>.+):(?P<line>\d+):(?P<col>\d+): \S.*$")


@pytest.mark.parametrize("command", [["check-body"], ["simulate", "--controller", "hold"]])
def test_cli_broken_body_file(tmp_path, command):
    text = (BODIES / "small.body").read_text().replace("segmentDimension 0.6, 2.0, 0.6", "segmentDimension 0.6, x, 0.6")
    assert "x, 0.6" in text
    path = tmp_path / "broken.body"
    path.write_text(text)
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", command[0], str(path), *command[1:]],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    m = BROKEN_LINE.match(lines[0])
    assert m and m["file"] == str(path), lines[0]
    line_no = next(i for i, ln in enumerate(text.splitlines(), 1) if "0.6, x, 0.6" in ln)
    assert int(m["line"]) == line_no
    assert "Traceback" not in proc.stderr and proc.stdout == ""


# ---- blow-up detection ----------------------------------------------------------------
def test_blow_up_is_detected():
    ep = Episode(body("small"))
    ep.step(np.zeros(ep.dof))
    assert not ep.blown_up
    ep.bw.skeleton.setVelocities(np.full(ep.bw.skeleton.getNumDofs(), 1e4))
    ep.step(np.zeros(ep.dof))
    assert ep.blown_up and ep.done
    ep.reset()
    assert not ep.blown_up and not ep.done


# ---- the two bodies of this repo beyond the thesis -------------------------------------
def test_small_body():
    b = body("small")
    assert len(b.segments) <= 5 and b.n_ball >= 1 and b.n_hinge >= 1
    assert b.base != b.reference
    assert len([j for j in b.joints if j.parent == b.base]) >= 2  # the base is in the middle
    assert 0.8 <= b.standing_height * PhysicsSettings().unit_length <= 1.2
    assert (BODIES / "small.body").read_text().lstrip().startswith("#")


def test_quadruped_body():
    b = body("quadruped")
    legs = [j for j in b.joints if j.parent == b.base and j.type == JointType.BALL]
    knees = [j for j in b.joints if j.type == JointType.HINGE]
    # four legs of two segments: a ball joint at the torso, a hinge below
    leg_tops = {j.child for j in legs}
    assert len([k for k in knees if k.parent in leg_tops]) == 4
    assert len(b.joints) >= 1 + 1 + 8  # neck, head and the legs
    assert any(s.type != SegmentType.CUBOID for s in b.segments)
    for j in b.joints:
        if j.type == JointType.BALL:
            wide = [max(abs(lo), abs(hi)) >= 90 for lo, hi in j.limits]
            assert sum(wide) <= 1
    assert (BODIES / "quadruped.body").read_text().lstrip().startswith("#")
