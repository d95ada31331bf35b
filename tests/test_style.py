"""The style measures (sim.measure.Style) on scripted motions whose values are known, the
anatomy they are taken on (sim.anatomy), and the style everywhere metrics go: the store
(migration 8), ``simulate --json``, ``run --json``'s statistics and the API's individuals.

The scripted motions are kinematic: before every control step the skeleton's generalised
coordinates are set to the script's pose (velocities zero) and the motors hold still, so
after the step DART's state is that pose up to one 10 ms step of gravity (``FALL``, 0.6 mm,
for a body in the air).
"""

from __future__ import annotations

import json
import math
from functools import lru_cache

import numpy as np
import pytest
from support import api_client, completed, evolab, old_store_with_one_head, REPO, small_lab

from app.runs.store import Store
from sim.anatomy import find_anatomy
from sim.controllers import HoldController, NoneController
from sim.episode import Episode
from sim.measure import STYLE_KEYS, Style, mean_style
from sim.parser import load_body
from sim.rollout import run
from sim.settings import PhysicsSettings

UNIT = PhysicsSettings().unit_length  # m per body-file unit
STEPS = 300  # 3 s episodes
_P = PhysicsSettings()
# how far a body let go at rest falls in one control step (semi-implicit Euler over its substeps)
FALL = _P.gravity * _P.physics_dt ** 2 * sum(range(1, _P.substeps + 1))
# file DOFs of the humanoid (/work/shared/design/walking-notes.md; checked against the anatomy below)
CHEST_PITCH = 0  # waist → lower chest, + leans back
R_HIP, L_HIP = 9, 12  # pitch: right + thigh forward, left + thigh back
R_SHOULDER, L_SHOULDER = 18, 21  # first axis: vertical in the T-pose (forward/back swing)
R_ARM_UP, L_ARM_UP = 19, 22  # implicit axis: + raises the arm
R_KNEE, L_KNEE = 24, 25  # + flexion
R_ANKLE, L_ANKLE = 31, 34  # pitch: right + toes up, left + toes down


@lru_cache(maxsize=None)
def body(name: str):
    return load_body(REPO / "bodies" / f"{name}.body")


@lru_cache(maxsize=None)
def episode(name: str) -> Episode:
    return Episode(body(name), PhysicsSettings(episode_steps=STEPS))


def pose_q(ep: Episode, rot, offset, dofs: dict) -> np.ndarray:
    """Generalised coordinates of the rest pose with the root turned by rotation vector ``rot``,
    moved by ``offset`` (m) and file DOFs set to ``dofs`` (deg, the file's signs)."""
    bw = ep.bw
    q = np.array(bw.rest_positions)
    q[:3] = rot
    q[3:6] += offset
    for i, deg in dofs.items():
        q[bw.dof_index[i]] = bw.dof_sign[i] * math.radians(deg)
    return q


class Script:
    """Kinematic motion: ``pose(step)`` → (root rotation vector, root offset m, {file DOF: deg})."""

    def __init__(self, pose):
        self.pose = pose

    def reset(self, ep):
        pass

    def act(self, ep):
        q = pose_q(ep, *self.pose(ep.steps))
        ep.bw.skeleton.setPositions(q)
        ep.bw.skeleton.setVelocities(np.zeros(len(q)))
        return np.zeros(ep.dof)


def style_of(pose, name: str = "humanoid"):
    m = run(episode(name), Script(pose)).measurements
    return m, m.style


STILL = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


# ---- the anatomy: found from the geometry ------------------------------------------------
def test_legs_knees_arms_and_torso_come_from_the_geometry():
    h = body("humanoid")
    a = find_anatomy(h)
    assert [(l.foot, l.partner) for l in a.legs] == [(8, 11), (11, 8)]
    assert [(h.joints[l.knee].parent, h.joints[l.knee].child) for l in a.legs] == [(6, 7), (9, 10)]
    starts = np.cumsum([0] + [j.dof for j in h.joints])
    assert [starts[l.knee] for l in a.legs] == [R_KNEE, L_KNEE]
    assert [(x.upper, x.parent) for x in a.arms] == [(12, 2), (15, 2)]
    assert [starts[x.shoulder] for x in a.arms] == [R_SHOULDER, L_SHOULDER]
    assert a.trunk == (4, 3, 2, 1, 0) and a.torso == 2  # waist … head; the upper chest
    q = find_anatomy(body("quadruped"))
    assert [x.foot for x in q.legs] == [4, 6, 8, 10] and all(x.knee is not None for x in q.legs)
    assert [x.partner for x in q.legs] == [6, 4, 10, 8] and q.arms == () and q.torso == 0
    s = find_anatomy(body("small"))
    assert [(x.foot, x.partner, x.knee) for x in s.legs] == [(0, None, None)]  # its one hinge hangs from the base
    assert s.arms == () and s.torso == 2


# ---- known values on scripted motions ----------------------------------------------------
def test_the_standing_humanoid_has_t_pose_arms_no_lean_no_turn_and_no_steps():
    m = run(episode("humanoid"), HoldController()).measurements
    s = m.style
    assert tuple(s.to_dict()) == STYLE_KEYS and m.upright_s == pytest.approx(3.0)
    assert s.arm_hang_deg == pytest.approx(90.0, abs=0.01) and s.arm_swing_deg == pytest.approx(0.0, abs=0.01)
    assert s.trunk_lean_deg == pytest.approx(0.0, abs=0.01) and s.heading_deg == pytest.approx(0.0, abs=0.01)
    assert s.lateral_m == pytest.approx(0.0, abs=1e-4) and s.speed_mps == pytest.approx(0.0, abs=1e-4)
    assert s.cadence_hz == 0.0  # no step: the means over steps are None
    assert s.knee_flexion_deg is None and s.stride_m is None and s.step_width_m is None
    assert s.foot_clearance_m is None


@pytest.mark.parametrize("lowered, hang", [(60.0, 30.0), (30.0, 60.0), (-20.0, 110.0)])
def test_arms_lowered_by_a_known_angle_hang_at_it(lowered, hang):
    _, s = style_of(lambda k: (*STILL, {R_ARM_UP: -lowered, L_ARM_UP: -lowered}))
    assert s.arm_hang_deg == pytest.approx(hang, abs=0.05)
    assert s.arm_swing_deg == pytest.approx(0.0, abs=0.05) and s.trunk_lean_deg == pytest.approx(0.0, abs=0.05)


def test_arms_swung_forward_and_back_swing_peak_to_peak_and_stay_horizontal():
    amp = 20.0
    pose = lambda k: (*STILL, {R_SHOULDER: amp * (1 if (k // 25) % 2 else -1),  # noqa: E731
                               L_SHOULDER: -amp * (1 if (k // 25) % 2 else -1)})  # mirrored axes: both forward
    _, s = style_of(pose)
    assert s.arm_swing_deg == pytest.approx(2 * amp, abs=0.05)
    assert s.arm_hang_deg == pytest.approx(90.0, abs=0.05)  # a swing in the horizontal plane: still a T-pose


@pytest.mark.parametrize("chest, lean", [(-20.0, 20.0), (10.0, -10.0)])
def test_the_trunk_leans_forward_positive_and_the_arms_hang_relative_to_it(chest, lean):
    _, s = style_of(lambda k: (*STILL, {CHEST_PITCH: chest}))
    assert s.trunk_lean_deg == pytest.approx(lean, abs=0.05)
    assert s.arm_hang_deg == pytest.approx(90.0, abs=0.05)  # the arms lean with the chest they hang from
    assert s.heading_deg == pytest.approx(0.0, abs=0.01)


def test_a_body_pitched_forward_whole_leans_by_the_pitch():
    pitch = 10.0  # about +y: the top goes forward (+x); lifted clear of the ground
    _, s = style_of(lambda k: ((0.0, math.radians(pitch), 0.0), (0.0, 0.0, 0.05), {}))
    assert s.trunk_lean_deg == pytest.approx(pitch, abs=0.01)
    assert s.heading_deg == pytest.approx(0.0, abs=0.01) and s.arm_hang_deg == pytest.approx(90.0, abs=0.01)


@pytest.mark.parametrize("turn", [270.0, -90.0])
def test_the_root_turned_by_a_known_yaw_is_the_heading_counter_clockwise_positive(turn):
    pose = lambda k: ((0.0, 0.0, math.radians(turn) * min(k, 200) / 200), (0.0, 0.0, 0.0), {})  # noqa: E731
    _, s = style_of(pose)
    assert s.heading_deg == pytest.approx(turn, abs=0.01)  # unwrapped: 270 is not -90
    assert s.trunk_lean_deg == pytest.approx(0.0, abs=0.01) and s.arm_hang_deg == pytest.approx(90.0, abs=0.01)


def test_a_base_translated_sideways_and_forward_drifts_and_moves_at_a_known_speed():
    pose = lambda k: ((0, 0, 0), (0.6 * min(k, 200) / 200, 0.3 * min(k, 200) / 200, 0.0), {})  # noqa: E731
    m, s = style_of(pose)
    assert s.lateral_m == pytest.approx(0.3, abs=1e-3) and m.forward_m == pytest.approx(0.6, abs=1e-3)
    assert s.speed_mps == pytest.approx(0.6 / 3.0, abs=1e-3)
    assert s.heading_deg == pytest.approx(0.0, abs=0.01)


def test_only_the_upright_part_counts():
    fall = 150  # pitched 90° forward about the base: the head at ~0.6 of its height

    def pose(k):
        if k < fall:
            return (0, 0, 0), (0.0, 0.002 * k, 0.0), {}
        return (0, math.pi / 2, 0), (0.0, 0.002 * k, 0.0), {R_ARM_UP: -80, L_ARM_UP: -80}

    m, s = style_of(pose)
    assert m.upright_s == pytest.approx(fall * 0.01)
    assert s.lateral_m == pytest.approx(0.002 * (fall - 1), abs=1e-4)  # the last upright step's
    assert s.heading_deg == pytest.approx(0.0, abs=0.01) and s.arm_hang_deg == pytest.approx(90.0, abs=0.01)
    assert s.trunk_lean_deg == pytest.approx(0.0, abs=0.01)


def swing_rise(hip: float, knee: float) -> float:
    """m the humanoid's right foot rises, kept level, with the thigh forward by ``hip`` and
    the knee flexed by ``knee`` (deg): the rest geometry (file units: hip, knee, ankle)."""

    def rot(v, a):  # about +y (world): + turns the bottom of a hanging segment backwards
        return np.array([v[0] * math.cos(a) + v[1] * math.sin(a), -v[0] * math.sin(a) + v[1] * math.cos(a)])

    hip_p, knee_p, ankle_p = np.array([0.2, -2.5]), np.array([0.1, -7.7]), np.array([0.1, -13.3])
    knee2 = hip_p + rot(knee_p - hip_p, -math.radians(hip))
    ankle2 = knee2 + rot(ankle_p - knee_p, math.radians(knee - hip))
    return float(ankle2[1] - ankle_p[1]) * UNIT


def test_a_scripted_knee_flexion_of_known_amplitude_is_the_swing_peak():
    hip, knee = 20.0, 40.0
    period, swing = 50, 20  # each foot swings 0.2 s every 0.5 s, the left half a period after the right

    def lift(k, offset):
        t = (k - offset) % period
        return 0.0 if k < offset or t >= swing else 1.0 - abs(t - swing / 2) / (swing / 2)  # 0 → 1 → 0

    def pose(k):
        r, l = lift(k, 10), lift(k, 35)
        return (*STILL, {R_HIP: hip * r, R_KNEE: knee * r, R_ANKLE: (knee - hip) * r,  # the foot kept level
                         L_HIP: -hip * l, L_KNEE: knee * l, L_ANKLE: -(knee - hip) * l})

    m, s = style_of(pose)
    assert m.gait.touchdowns == {"8": 6, "11": 5}  # every completed swing (the last left one lands after 3 s)
    assert s.knee_flexion_deg == pytest.approx(knee, abs=0.05)
    assert s.foot_clearance_m == pytest.approx(swing_rise(hip, knee), abs=5e-4)
    assert s.stride_m == pytest.approx(0.0, abs=1e-3)  # each foot comes back where it was
    assert s.step_width_m == pytest.approx(2 * 1.45 * UNIT, abs=1e-3)  # the feet's rest distance
    assert s.cadence_hz == pytest.approx(11 / 3.0)
    # the knee's flexion is the rotation of the shin relative to the thigh, read from world transforms
    ep = episode("humanoid")
    ep.bw.skeleton.setPositions(pose_q(ep, *pose(20)))  # the right swing's peak
    nodes = dict(zip(ep.body.order, ep.bw.body_nodes))
    thigh, shin = (nodes[i].getWorldTransform().rotation() for i in (6, 7))
    assert math.degrees(math.acos((np.trace(thigh.T @ shin) - 1) / 2)) == pytest.approx(knee, abs=1e-9)
    ep.reset()


@pytest.mark.parametrize("sideways", [False, True])
def test_hops_along_or_across_the_facing_give_stride_width_and_clearance(sideways):
    hops, d, dz = 4, 0.1, 0.05

    def pose(k):
        n = min(max(0, (k - 40) // 60 + 1), hops)  # hops at 40, 100, 160, 220: 10 steps in the air each
        up = 40 <= k < 40 + 60 * hops and (k - 40) % 60 < 10
        return (0, 0, 0), (0.0 if sideways else d * n, d * n if sideways else 0.0, dz if up else 0.0), {}

    m, s = style_of(pose)
    assert m.gait.touchdowns == {"8": hops, "11": hops}
    assert m.gait.mean_stride_m == pytest.approx(d, abs=1e-3)  # the gait's stride: any direction
    assert s.stride_m == pytest.approx(0.0 if sideways else d, abs=1e-3)  # the style's: along the facing
    assert s.lateral_m == pytest.approx(hops * d if sideways else 0.0, abs=1e-3)
    assert s.foot_clearance_m == pytest.approx(dz - FALL, abs=1e-6)  # measured after its step's fall
    assert s.step_width_m == pytest.approx(2 * 1.45 * UNIT, abs=1e-3)
    assert s.knee_flexion_deg == pytest.approx(0.0, abs=0.01)  # straight legs
    assert s.cadence_hz == pytest.approx(2 * hops / 3.0)


def test_the_quadruped_and_the_small_body_measure_what_they_have():
    for name in ("quadruped", "small"):
        for ctl in (HoldController(), NoneController()):
            s = run(episode(name), ctl).measurements.style
            assert tuple(s.to_dict()) == STYLE_KEYS and s.arm_hang_deg is None and s.arm_swing_deg is None
    hop = lambda k: ((0, 0, 0), (0.1 * ((k - 50) // 100 + 1) if k >= 50 else 0.0, 0.0,  # noqa: E731
                                 0.04 if k >= 50 and (k - 50) % 100 < 10 else 0.0), {})
    for name, width, knee in (("quadruped", 2 * 0.8 * UNIT, 0.0), ("small", None, None)):
        m, s = style_of(hop, name)
        assert sum(m.gait.touchdowns.values()) == 3 * len(body(name).feet)
        assert s.stride_m == pytest.approx(0.1, abs=1e-3) and s.foot_clearance_m == pytest.approx(0.04 - FALL, abs=1e-6)
        assert s.step_width_m == (None if width is None else pytest.approx(width, abs=1e-3))
        assert s.knee_flexion_deg == (None if knee is None else pytest.approx(knee, abs=0.01))
        assert s.arm_hang_deg is None


def test_the_facing_is_the_x_axis_of_darts_exponential_map_of_the_root():
    import dartpy as dart

    from sim.measure import _facing

    w = np.random.default_rng(0).normal(size=(50, 3)) * 2.0
    fx, fy = _facing(np.vstack([w, np.zeros(3)]))
    want = np.array([dart.math.expMapRot(v)[:2, 0] for v in w] + [[1.0, 0.0]])
    assert np.allclose(np.column_stack([fx, fy]), want, atol=1e-12)


def test_style_dicts_round_trip_and_average_per_key():
    a = Style(*[float(i) for i in range(len(STYLE_KEYS))])
    assert Style.from_dict(json.loads(json.dumps(a.to_dict()))) == a
    assert Style.from_dict(None) is None
    assert Style.from_dict({"arm_hang_deg": 90, "newer_key": 1}).arm_hang_deg == 90.0  # unknown keys left out
    b = Style(**{**a.to_dict(), "arm_hang_deg": None, "stride_m": 3.0})
    m = mean_style([a, None, b])
    assert tuple(m) == STYLE_KEYS and m["stride_m"] == (a.stride_m + 3.0) / 2 and m["arm_hang_deg"] == a.arm_hang_deg
    assert mean_style([]) is None


# ---- everywhere metrics go ----------------------------------------------------------------
def test_simulate_json_reports_the_style():
    d = json.loads(evolab("simulate", "humanoid", "--controller", "hold", "--seconds", 1, "--json").stdout)
    assert tuple(d["style"]) == STYLE_KEYS and d["style"]["arm_hang_deg"] == pytest.approx(90.0, abs=0.01)


def test_run_json_statistics_and_the_store_carry_every_heads_style(tmp_path):
    out = json.loads(evolab("run", "--body", "small", "--preset", "smoke", "--variant", "cpg", "--generations", 2,
                            "--seed", 3, "--data", tmp_path, "--backend", "serial", "--json").stdout)
    store = Store(tmp_path)
    try:
        for gen in out["generations"]:
            g = gen["generation"]
            heads = store.heads(out["run_id"], g)
            assert all(tuple(h.style) == STYLE_KEYS for h in heads)
            assert gen["elite_style"] == heads[gen["elite_index"]].style
            standing = [Style.from_dict(h.style) for h in heads if h.outcome not in ("dropped", "failed")]
            assert gen["upright_style"] == mean_style(standing)
            inds = store.head_individuals(out["run_id"], g)
            assert [i.evaluation.style.to_dict() for i in inds] == [h.style for h in heads]
        assert out["generations"][-1]["elite_style"]["arm_hang_deg"] is None  # the small body has no arms
    finally:
        store.close()


def test_an_older_store_gains_the_style_column_and_reads_none(tmp_path):
    old_store_with_one_head(tmp_path)
    store = Store(tmp_path)
    try:
        assert "style" in [r[1] for r in store._db.execute("PRAGMA table_info(heads)")]
        assert store.heads(1, 0)[0].style is None and store.head_individuals(1, 0)[0].evaluation.style is None
    finally:
        store.close()


def test_the_api_serves_every_individuals_style(tmp_path):
    with small_lab(tmp_path, seed=7) as lab, api_client(lab) as client:
        run_id = completed(client)["id"]
        inds = client.get(f"/api/runs/{run_id}/generations/0/individuals").json()
        views = lab.individuals(run_id, 0)
        assert [i["style"] for i in inds] == [v.style for v in views]
        for i in inds:
            assert tuple(i["style"]) == STYLE_KEYS and i["style"]["arm_hang_deg"] is None
            assert i["style"]["speed_mps"] == pytest.approx(i["forward_m"] / i["upright_s"])
