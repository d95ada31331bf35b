"""Per-episode measurements (sim.measure): upright time, forward metres, gait; pushes; feet.

The tracker's arithmetic is checked exactly on a scripted fake episode; DART's contacts
and the physics on the reference controllers and on a scripted stepping motion.
"""

from __future__ import annotations

from functools import lru_cache
from types import SimpleNamespace

import numpy as np
import pytest

from sim.controllers import HoldController, NoneController
from sim.episode import PUSH_DIRECTIONS, Episode
from sim.measure import DROP_HEIGHT, MIN_SWING_S, Tracker
from sim.parser import load_body
from sim.rollout import run
from sim.settings import PhysicsSettings
from support import REPO



@lru_cache(maxsize=None)
def body(name: str):
    return load_body(REPO / "bodies" / f"{name}.body")


@lru_cache(maxsize=None)
def episode(name: str, steps: int = 500) -> Episode:
    return Episode(body(name), PhysicsSettings(episode_steps=steps))


def test_feet_are_the_segments_touching_the_ground_at_rest():
    assert body("humanoid").feet == (8, 11)
    assert body("small").feet == (0,)
    assert body("quadruped").feet == (4, 6, 8, 10)


class FakeEpisode:
    """A scripted stand-in: per step the head height, the COM x and which feet are down."""

    def __init__(self, heights, com_x, down, foot_x):
        self.feet = (7, 9)
        self.settings = SimpleNamespace(control_dt=0.01)
        self.script = (heights, com_x, down, foot_x)
        self.steps = 0

    @property
    def height(self):
        return self.script[0][self.steps]

    @property
    def time(self):
        return self.steps * 0.01

    def com(self):
        return np.array([self.script[1][self.steps], 0.0, 1.0])

    def foot_com(self, k):
        return np.array([self.script[3][self.steps][k], 0.1 * k, 0.05])

    def feet_down(self):
        return tuple(self.script[2][self.steps])


def test_tracker_counts_touchdowns_strides_and_flight_exactly():
    n = 60
    heights = [1.0] * n
    heights[50] = 0.7  # drops below 75 % at step 50: nothing after it counts
    heights[51:] = [1.0] * (n - 51)
    com_x = [0.01 * k for k in range(n)]
    gap = round(MIN_SWING_S / 0.01)
    down, foot_x = [], []
    for k in range(n):
        # foot 0 lifts for `gap` steps at 10 and at 30 (two touchdowns, at 10 + gap and 30 + gap),
        # foot 1 chatters off for a single step at 20 (no touchdown); both up at 40 .. 40 + gap
        d0 = not (10 <= k < 10 + gap or 30 <= k < 30 + gap or 40 <= k < 40 + gap)
        d1 = not (k == 20 or 40 <= k < 40 + gap)
        down.append((d0, d1))
        foot_x.append((0.2 * (k >= 10 + gap) + 0.3 * (k >= 30 + gap), 0.0))
    ep = FakeEpisode(heights, com_x, down, foot_x)
    tr = Tracker(ep, style=False)  # a stand-in without a DART world: no style
    for k in range(n):
        ep.steps = k
        if k:
            tr.observe()
    m = tr.result()
    upright_steps = 49  # steps 1 .. 49 observed upright, 50 dropped
    assert m.upright_s == pytest.approx(upright_steps * 0.01)
    assert m.forward_m == pytest.approx(com_x[49] - com_x[0])
    g = m.gait
    # foot 0: touchdowns at 10+gap, 30+gap, 40+gap; foot 1: at 40+gap (the 1-step gap is chatter)
    assert g.touchdowns == {"7": 3, "9": 1}
    assert g.cadence_hz == pytest.approx(4 / (upright_steps * 0.01))
    strides = [0.2, 0.3, 0.0, 0.0]  # foot 0 moved 0.2 then 0.3 then stayed; foot 1 stayed
    assert g.mean_stride_m == pytest.approx(sum(strides) / 4)
    assert g.airborne_fraction == pytest.approx(gap / upright_steps)
    assert m.to_dict()["gait"]["touchdowns"] == {"7": 3, "9": 1}


def test_none_measures_its_fall_and_hold_stands_still():
    ep = episode("humanoid")
    r = run(ep, NoneController())
    m = r.measurements
    assert r.fell_at is not None and m.upright_s == pytest.approx(r.fell_at - 0.01)
    assert m.upright_s < 0.5 and abs(m.forward_m) < 0.1
    assert m.gait is not None and set(m.gait.touchdowns) == {"8", "11"}
    r = run(ep, HoldController())
    m = r.measurements
    assert r.fell_at is None and m.upright_s == pytest.approx(5.0)
    assert abs(m.forward_m) < 1e-4
    assert m.gait.touchdowns == {"8": 0, "11": 0} and m.gait.airborne_fraction == 0.0
    assert m.gait.cadence_hz == 0.0 and m.gait.mean_stride_m == 0.0


def test_forward_m_is_the_centre_of_mass_displacement_while_upright():
    ep = episode("humanoid")
    seen = []  # after every step: head height, COM x

    def monitor(e):
        seen.append((e.height, float(e.com()[0])))
        return False

    r = run(ep, NoneController(), monitor=monitor)
    fall = next(k for k, (h, _) in enumerate(seen) if h < DROP_HEIGHT)
    assert r.measurements.forward_m == seen[fall - 1][1] - float(ep.rest_com[0])  # the last upright step
    assert r.measurements.upright_s == pytest.approx(fall * 0.01)


class Hops:
    """A scripted motion: the hold controller, and at each hop the whole body is lifted
    ``dz`` and moved ``dx`` forward (generalised coordinates set directly), then falls back
    onto both feet: one touchdown per foot per hop, a stride of dx, about sqrt(2 dz / g) of
    flight."""

    def __init__(self, hop_steps, dx: float, dz: float):
        self.hop_steps = set(hop_steps)
        self.dx, self.dz = dx, dz
        self.hold = HoldController()

    def reset(self, ep):
        self.hold.reset(ep)

    def act(self, ep):
        if ep.steps in self.hop_steps:
            skel = ep.bw.skeleton
            q = np.array(skel.getPositions())
            q[3] += self.dx  # the free root's translation: world x, y, z
            q[5] += self.dz
            skel.setPositions(q)
            skel.setVelocities(np.zeros(len(q)))
        return self.hold.act(ep)


def test_a_scripted_hopping_motion_is_measured_hop_by_hop():
    ep = episode("humanoid", 500)
    hops, dx, dz = 4, 0.1, 0.05
    r = run(ep, Hops(range(50, 450, 100), dx, dz))
    m = r.measurements
    assert m.upright_s == pytest.approx(5.0)
    assert m.gait.touchdowns == {"8": hops, "11": hops}
    assert m.gait.cadence_hz == pytest.approx(2 * hops / 5.0)
    assert m.gait.mean_stride_m == pytest.approx(dx, abs=0.01)
    assert m.forward_m == pytest.approx(hops * dx, abs=0.02)
    flight = (2 * dz / 9.81) ** 0.5  # about 0.10 s per hop, both feet off the ground
    assert m.gait.airborne_fraction == pytest.approx(hops * flight / 5.0, abs=hops * 0.03 / 5.0)


def test_a_push_changes_the_whole_body_velocity_backwards_at_its_time():
    ep = episode("humanoid")
    ep.reset()
    hold = HoldController()
    hold.reset(ep)
    for _ in range(20):
        ep.step(hold.act(ep))
    v0 = ep.com_velocity().copy()
    ep.push(0.5)
    dv = ep.com_velocity() - v0
    assert dv == pytest.approx([-0.5, 0.0, 0.0], abs=1e-6)  # facing +x: backwards is -x
    for name, want in (("forward", [0.3, 0.0]), ("left", [0.0, 0.3]), ("right", [0.0, -0.3]), ("back", [-0.3, 0.0])):
        v0 = ep.com_velocity().copy()
        ep.push(0.3, PUSH_DIRECTIONS[name])
        assert (ep.com_velocity() - v0) == pytest.approx([*want, 0.0], abs=1e-6), name
    turned = episode("small")  # a body facing another way: the directions turn with it
    turned.reset()
    q = turned.positions().copy()
    q[2] += np.pi / 2  # the free joint's rotation (exp map; zero at rest) about z: facing +y
    turned._skel.setPositions(q)
    assert turned.heading() == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)
    v0 = turned.com_velocity().copy()
    turned.push(0.4, 90.0)  # to its left: -x
    assert (turned.com_velocity() - v0) == pytest.approx([-0.4, 0.0, 0.0], abs=1e-6)
    v0 = turned.com_velocity().copy()
    turned.push(0.4, -45.0)  # forward-right: (+x, +y) / sqrt 2
    assert (turned.com_velocity() - v0) == pytest.approx([0.4 / np.sqrt(2), 0.4 / np.sqrt(2), 0.0], abs=1e-6)
    pushed = run(ep, HoldController(), pushes=[(1.0, 0.4)]).measurements
    still = run(ep, HoldController()).measurements
    assert pushed.forward_m < -0.05 < still.forward_m  # it is carried backwards
    early = run(ep, HoldController(), 110, pushes=[(1.0, 0.4)])
    late = run(ep, HoldController(), 110, pushes=[(1.05, 0.4)])
    assert early.measurements.forward_m < late.measurements.forward_m  # applied at its own time


def test_measurements_do_not_change_the_physics():
    ep = episode("small")
    a = run(ep, HoldController(), record_every=1, pushes=[(0.5, 0.3)])
    b = run(ep, HoldController(), record_every=1, pushes=[(0.5, 0.3)])
    assert np.array_equal(a.positions, b.positions)
    assert a.measurements == b.measurements
