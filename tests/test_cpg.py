"""The force-animation variants (§8.6.4): cpg and hybrid (evolution.controllers.cpg)."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest

from app.runs.config import RunConfig
from app.runs.headless import run_headless
from app.runs.store import Store
from evolution.controllers.factory import make_controller
from evolution.controllers.cpg import FEATURES, REFLEXES, CpgController, CpgLayout, HybridController
from evolution.settings import MODELS, VARIANTS, ControllerSettings, EvolutionSettings
from sim.controllers import HoldController
from sim.episode import Episode
from sim.parser import load_body
from sim.rollout import run
from sim.settings import PhysicsSettings
from support import REPO

PHYS = PhysicsSettings(episode_steps=300)


@lru_cache(maxsize=None)
def body(name: str):
    return load_body(REPO / "bodies" / f"{name}.body")


@lru_cache(maxsize=None)
def episode(name: str) -> Episode:
    return Episode(body(name), PHYS)


def genes(ctl, **named) -> np.ndarray:
    g = np.zeros(ctl.genome_length)
    for k, v in named.items():
        g[int(k[1:])] = v
    return g


def test_the_humanoid_cpg_genome_layout_matches_the_readme():
    lay = CpgLayout(body("humanoid"))
    kinds = {grp: [o.kind for o in lay.oscillators if o.group == grp] for grp in ("legs", "knees", "trunk", "arms")}
    # legs: hips 3 + ankle 3 pairs; waist -> pelvis and waist -> lower chest: pitch
    # symmetric, roll and yaw antisymmetric; the knees a group of their own
    legs = kinds["legs"]
    assert legs.count("pair") == 6 and legs.count("symmetric") == 2 and legs.count("antisymmetric") == 4
    assert kinds["knees"] == ["pair"] and [o.dof for o in lay.oscillators if o.group == "knees"] == [24]
    assert lay.legacy_length == 2 + 7 * 3 + 2 * 3 + 4 * 2 + len(REFLEXES) == 45
    # trunk: lower -> upper chest, upper chest -> neck, neck -> head; arms: shoulder 3, elbow 1, wrist 3
    assert kinds["trunk"].count("symmetric") == 3 and kinds["trunk"].count("antisymmetric") == 6
    assert kinds["arms"] == ["pair"] * 7
    assert lay.turn_length == 45 + 3 * 3 + 6 * 2 + 7 * 3 + 1 == 88  # + the turn gene
    assert lay.turn_gene == 87 and sorted(lay.turn_dofs.tolist()) == [11, 14, 33, 36]  # hip and ankle yaw
    assert lay.swing_genes == (88, 89, 90) and lay.swing_length == 91  # knee, hip pitch, duration
    assert lay.place_genes == (91, 92, 93, 94, 95) and lay.length == 96  # c_d, c_v, c_d', c_v', v_ref
    assert lay.place_roll.tolist() == [10, 13] and lay.place_roll_sign.tolist() == [1.0, -1.0]  # antisymmetric
    assert lay.earlier_lengths == (45, 88, 91)
    assert lay.swing_knee.tolist() == [24, 25] and lay.swing_knee_sign.tolist() == [1.0, 1.0]  # knees flex +
    assert lay.swing_hip.tolist() == [9, 12] and lay.swing_hip_sign.tolist() == [1.0, -1.0]  # mirrored pitch
    hybrid = HybridController(body("humanoid"))
    text = (REPO / "README.md").read_text()
    rows = dict(re.findall(r"^\|\s*`(cpg|hybrid)`\s*\|\s*[^|]*\|\s*(\d+)\s*\|", text, flags=re.M))
    assert rows == {"cpg": str(lay.length), "hybrid": str(hybrid.genome_length)}


def test_amplitude_zero_reproduces_hold_exactly():
    ep = episode("humanoid")
    hold = run(ep, HoldController(), record_every=1)
    ctl = CpgController(body("humanoid"), PHYS)
    # any frequency, no amplitude, offsets at rest, no reflexes, the hold gain: hold, bit for bit
    ctl.set_genome(genes(ctl, g0=0.7))
    cpg = run(ep, ctl, record_every=1)
    assert np.array_equal(cpg.positions, hold.positions)
    assert ctl.gain == HoldController().gain


def test_the_hybrid_with_zero_correction_equals_cpg():
    b = body("humanoid")
    ep = episode("humanoid")
    cpg = CpgController(b, PHYS)
    rng = np.random.default_rng(3)
    g = rng.normal(0.0, 0.3, cpg.genome_length)
    cpg.set_genome(g)
    a = run(ep, cpg, record_every=1)
    hyb = HybridController(b, PHYS)
    hyb.set_genome(np.concatenate([g, np.zeros(hyb.genome_length - len(g))]))  # a zero network outputs 0
    assert np.array_equal(run(ep, hyb, record_every=1).positions, a.positions)
    off = HybridController(b, PHYS, ControllerSettings(hybrid_correction=0.0))
    off.set_genome(np.concatenate([g, rng.normal(0.0, 1.0, off.genome_length - len(g))]))  # any network, scaled 0
    assert np.array_equal(run(ep, off, record_every=1).positions, a.positions)
    noisy = HybridController(b, PHYS)
    noisy.set_genome(np.concatenate([g, rng.normal(0.0, 1.0, noisy.genome_length - len(g))]))
    assert not np.array_equal(run(ep, noisy, record_every=1).positions, a.positions)  # it does correct


def targets_at(ctl, ep, step):
    ep.reset()
    ctl.reset(ep)
    ep.steps = step
    return ctl.targets(ep).copy()


def test_left_and_right_are_mirror_images_half_a_period_apart():
    b = body("humanoid")
    ctl = CpgController(b, PHYS)
    lay = ctl.layout
    pair = {o.dof: o for o in lay.oscillators if o.kind == "pair"}
    hip, knee = pair[9], pair[24]  # right hip pitch (left 12, sign -1), right knee (left 25, +1)
    g = genes(ctl)
    g[0] = math.log(1.25 / ctl.settings.cpg_frequency) / 0.3  # f = 1.25 Hz: half a period is 40 steps
    g[list(hip.genes)] = (0.5, 1.0, -0.4)
    g[list(knee.genes)] = (0.4, 0.16, 0.06)  # knees: 0.5 rad per unit
    ctl.set_genome(g)
    ep = episode("humanoid")
    half = 40
    assert ctl.omega == pytest.approx(2 * math.pi * 1.25)
    for step in (0, 7, 23):
        now, later = targets_at(ctl, ep, step), targets_at(ctl, ep, step + half)
        t = step * PHYS.control_dt
        right_hip = 0.1 * (0.5 + 1.0 * math.sin(ctl.omega * t) - 0.4 * math.cos(ctl.omega * t))
        assert now[9] == pytest.approx(right_hip)
        # the left is the right's mirror image (sign -1 for hip pitch) half a period later
        assert later[12] == pytest.approx(-now[9], abs=1e-9)
        assert later[25] == pytest.approx(now[24], abs=1e-9)
        assert now[0] == 0.0 and now[19] == 0.0  # their genes 0: held at rest


def test_arms_hang_and_swing_mirrored_and_the_turn_gene_is_antisymmetric():
    b = body("humanoid")
    ctl = CpgController(b, PHYS)
    lay = ctl.layout
    arm = {o.dof: o for o in lay.oscillators if o.group == "arms"}
    shoulder = arm[19]  # the right shoulder's up/down DOF; its mirror is 22
    assert shoulder.left == 22
    g = genes(ctl)
    g[shoulder.genes[0]] = -2.25  # offset: 0.9 rad down (arms: 0.4 rad per unit)
    g[shoulder.genes[1]] = 0.75  # and a swing of 0.3 rad
    g[lay.turn_gene] = 2.0
    ctl.set_genome(g)
    ep = episode("humanoid")
    now = targets_at(ctl, ep, 0)
    assert now[19] == pytest.approx(-0.9) and now[22] == pytest.approx(shoulder.sign * -0.9)
    t = 0.1
    later = targets_at(ctl, ep, 10)
    assert later[19] == pytest.approx(-0.9 + 0.3 * math.sin(ctl.omega * t))
    assert later[22] == pytest.approx(shoulder.sign * (-0.9 - 0.3 * math.sin(ctl.omega * t)))
    # the turn: the same world-yaw offset on both hips (their mirror sign is -1), 0.05 rad per unit
    assert now[11] == pytest.approx(0.1) and now[14] == pytest.approx(0.1)
    # the layout of the legs-only genome is this one's prefix: padded, knee genes rescaled, the same motion
    short = np.random.default_rng(0).normal(0.0, 0.3, lay.legacy_length)
    long = lay.extend(short)
    knee = [k for o in lay.oscillators if o.group == "knees" for k in o.genes]
    rest = [k for k in range(45) if k not in knee]
    assert np.array_equal(long[rest], short[rest]) and not np.any(long[45:])
    assert np.array_equal(long[knee] * 0.5, short[knee] * 0.1)  # bit for bit the same targets


class FeetUp:
    """An episode stand-in for the swing: the real episode's state, chosen feet in the air."""

    def __init__(self, ep: Episode, up: set[int]):
        self._ep, self.up = ep, up

    def feet_down(self):
        return tuple(k not in self.up for k in range(len(self._ep.feet)))

    def __getattr__(self, name):
        return getattr(self._ep, name)


def test_the_swing_flexes_a_lifted_legs_knee_and_hip_and_ends_before_t_s():
    ctl = CpgController(body("humanoid"), PHYS)
    k, h, t = ctl.layout.swing_genes
    g = genes(ctl)
    g[[k, h, t]] = (0.5, 1.0, 0.0)  # K = 0.5 rad, H = 0.3 rad, T_s = 0.15 s = 15 control steps
    ctl.set_genome(g)
    ep = episode("humanoid")
    ep.reset()
    ctl.reset(ep)
    rest = ctl.targets(FeetUp(ep, set())).copy()  # both feet down: no swing
    lifted = FeetUp(ep, {1})  # the left foot in the air from now on
    seen = [ctl.targets(lifted).copy() for _ in range(16)]
    steps = 0.15 / PHYS.control_dt
    for n, tg in enumerate(seen, start=1):
        bump = math.sin(math.pi * n / steps) if n < steps else 0.0
        assert tg[25] == pytest.approx(rest[25] + 0.5 * bump, abs=1e-12)  # the left knee flexes (+)
        assert tg[12] == pytest.approx(rest[12] - 0.3 * bump, abs=1e-12)  # left hip pitch: mirror sign -1
        assert tg[24] == rest[24] and tg[9] == rest[9]  # the right leg stands
    assert max(s[25] for s in seen) == pytest.approx(rest[25] + 0.5, abs=0.01)  # the peak mid-swing
    assert np.array_equal(seen[-1], rest)  # over by T_s: the leg lands straight
    ctl.targets(FeetUp(ep, set()))  # touchdown: the next lift-off starts a new swing
    assert ctl.targets(lifted)[25] == pytest.approx(rest[25] + 0.5 * math.sin(math.pi / steps), abs=1e-12)


class Shoved(FeetUp):
    """The same stand-in with the centre of mass moved by ``dcom`` and moving at ``vcom``."""

    def __init__(self, ep: Episode, up: set[int], dcom=(0.0, 0.0, 0.0), vcom=(0.0, 0.0, 0.0)):
        super().__init__(ep, up)
        self.dcom, self.vcom = np.array(dcom), np.array(vcom)

    def com(self):
        return self._ep.com() + self.dcom

    def com_velocity(self):
        return self.vcom


def test_placement_moves_only_a_swinging_hip_by_the_com_offset_and_velocity():
    ctl = CpgController(body("humanoid"), PHYS)
    cd, cv, ld, lv, vr = ctl.layout.place_genes
    g = genes(ctl)
    g[[cd, cv, ld, lv, vr]] = (0.5, 1.0, 2.0, 1.0, 1.0)  # 0.5 rad/m, 0.2 rad per m/s, 2 rad/m, 0.2, 0.5 m/s
    ctl.set_genome(g)
    ep = episode("humanoid")
    ep.reset()
    ctl.reset(ep)
    f = ep.base_rotation()[:, 0]
    assert abs(f[0] - 1.0) < 1e-6  # the rest pose faces +x: forward is x, left is y
    still = ctl.targets(Shoved(ep, set(), (0.04, 0.02, 0), (0.8, 0.1, 0))).copy()  # both feet down: none
    rest = ctl.targets(FeetUp(ep, set())).copy()
    assert np.array_equal(still, rest)
    tg = ctl.targets(Shoved(ep, {1}, (0.04, 0.02, 0), (0.8, 0.1, 0))).copy()  # the left foot swings
    pitch = 0.5 * 0.04 + 0.2 * (0.8 - 0.5)  # c_d·d + c_v·(v − v_ref)
    roll = 2.0 * 0.02 + 0.2 * 0.1  # d from the right foot, the one on the ground, less its offset at rest
    assert tg[12] == pytest.approx(rest[12] - pitch, abs=1e-9)  # left hip pitch: mirror sign -1
    assert tg[13] == pytest.approx(rest[13] - roll, abs=1e-9)  # left hip roll: the antisymmetric response
    assert tg[9] == rest[9] and tg[10] == rest[10]  # the standing leg is not placed
    tg = ctl.targets(Shoved(ep, {0}, (0.04, 0.02, 0), (0.8, 0.1, 0))).copy()  # now the right foot swings
    assert tg[9] == pytest.approx(rest[9] + pitch, abs=1e-9) and tg[10] == pytest.approx(rest[10] + roll, abs=1e-9)
    assert np.array_equal(ctl.targets(Shoved(ep, {0, 1}, (0.04, 0.02, 0), (0.8, 0.1, 0))), rest)  # in flight: none


def test_a_genome_of_the_layout_before_the_swing_reads_as_the_same_motion(tmp_path):
    from app.runs.bodies import resolve_genome
    from app.runs.genome_file import read_genome_file
    import json

    lay = CpgLayout(body("humanoid"))
    d = json.loads(resolve_genome("walker").read_text())
    assert d["genome_length"] == lay.turn_length  # the bundled walker predates the swing genes
    gf = read_genome_file(str(resolve_genome("walker")))
    assert gf.genome.shape == (lay.length,) and not np.any(gf.genome[lay.turn_length:])
    ctl = CpgController(body("humanoid"), PHYS)
    ctl.set_genome(gf.genome)
    ep = episode("humanoid")
    ep.reset()
    ctl.reset(ep)
    assert ctl._swing == (0.0, 0.0)  # no swing: its targets are the oscillators' and reflexes'


def test_central_dofs_obey_the_mirror_rule():
    ctl = CpgController(body("humanoid"), PHYS)
    osc = {o.dof: o for o in ctl.layout.oscillators}
    g = genes(ctl)
    g[0] = math.log(1.25 / ctl.settings.cpg_frequency) / 0.3  # half a period: 40 steps
    g[list(osc[3].genes)] = (1.0, 1.0, 0.0)  # pelvis pitch: symmetric, at 2f
    g[list(osc[4].genes)] = (1.0, 0.0)  # pelvis roll: antisymmetric, at f, no offset
    ctl.set_genome(g)
    ep = episode("humanoid")
    a, b_, c = targets_at(ctl, ep, 11), targets_at(ctl, ep, 51), targets_at(ctl, ep, 31)
    assert b_[3] == pytest.approx(a[3], abs=1e-9) and c[3] != pytest.approx(a[3], abs=1e-3)  # at 2f
    assert b_[4] == pytest.approx(-a[4], abs=1e-9) and a[4] != 0.0  # q(t + T/2) = -q(t)


def test_reflexes_act_on_mirrored_dofs_as_mirror_images():
    b = body("humanoid")
    ctl = CpgController(b, PHYS)
    names = [r[0] for r in REFLEXES]
    g = genes(ctl)
    g[ctl.layout.reflex_genes[names.index("hip pitch ← trunk pitch")]] = 1.0
    g[ctl.layout.reflex_genes[names.index("hip roll ← trunk roll")]] = 1.0
    ctl.set_genome(g)
    ep = episode("humanoid")
    ep.reset()
    ctl.reset(ep)
    skel = ep.bw.skeleton
    q = np.array(skel.getPositions())
    q[0], q[1] = 0.05, 0.1  # tilt the base: rotation vector about world x (roll) and y (pitch)
    skel.setPositions(q)
    tg = ctl.targets(ep)
    f = dict(zip(FEATURES, ctl._features))
    # base pitched forward 0.1 rad, rolled 0.05 rad about +x (towards its right)
    assert f["pitch"] == pytest.approx(0.1, abs=0.01) and f["roll"] == pytest.approx(0.05, abs=0.01)
    assert tg[9] == pytest.approx(f["pitch"]) and tg[12] == pytest.approx(-f["pitch"])  # pitch: sign -1
    # roll is antisymmetric: the left responds opposite to its sign convention (+1): -response
    assert tg[10] == pytest.approx(f["roll"]) and tg[13] == pytest.approx(-f["roll"])
    skel.setPositions(ep.bw.rest_positions)


def test_cpg_and_hybrid_work_on_every_bundled_body():
    for name in ("small", "quadruped", "humanoid"):
        b = body(name)
        for variant in ("cpg", "hybrid"):
            ctl = make_controller(b, variant, PHYS)
            ctl.set_genome(ctl.random_genome(np.random.default_rng(1)))
            r = run(episode(name), ctl, 100)
            assert r.steps == 100 and not r.blown_up
    small = CpgLayout(body("small"))
    assert all(o.kind != "pair" for o in small.oscillators)  # no mirror pairs invented


TINY = {"family": EvolutionSettings(families=2, members=2, rounds=2, generations=2),
        "ga": EvolutionSettings(model="ga", families=3, members=1, rounds=1, generations=2),
        "cmaes": EvolutionSettings(model="cmaes", families=4, members=1, rounds=1, generations=2)}


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("variant", VARIANTS)
def test_every_model_evolves_every_variant(tmp_path, variant, model):
    b = body("small")
    cfg = replace(RunConfig.from_preset(b.name, b.source, "smoke", variant, 1, 2, model), evolution=TINY[model],
                  physics=PhysicsSettings(episode_steps=60), record_every=10)
    store = Store(tmp_path)
    run_id = store.create_run(cfg)
    assert run_headless(store, run_id, cfg) == "finished"
    gens = store.generations(run_id)
    assert len(gens) == 2 and all(g.evaluations > 0 for g in gens)
    heads = store.heads(run_id, 1)
    assert all(h.metrics["upright_s"] > 0 for h in heads)
    assert gens[1].elite_upright_s == heads[gens[1].elite_index].metrics["upright_s"]
    store.close()


@pytest.mark.parametrize("variant", ["cpg", "hybrid"])
def test_a_genome_of_an_earlier_layout_runs_as_it_ran(variant):
    """A run stored before the swing genes (its CMA-ES state 3 + 5 genes shorter) or before the
    placement genes (5 shorter) resumes and replays: the controller takes the shorter genome
    as the same genome padded with zeros."""
    b = body("small")
    ctl = make_controller(b, variant, PHYS)
    lay = ctl.layout if variant == "cpg" else ctl.cpg.layout
    for n in (lay.turn_length, lay.swing_length):
        g = ctl.random_genome(np.random.default_rng(2))
        g[n:lay.length] = 0.0  # none of the later genes
        old = np.concatenate([g[:n], g[lay.length:]])  # the earlier layout's genome
        runs = []
        for genome in (g, old):
            ctl.set_genome(genome)
            runs.append(run(episode("small"), ctl, 200, record_every=1).positions)
        assert np.array_equal(runs[0], runs[1])
    with pytest.raises(ValueError, match="length"):
        ctl.set_genome(g[:-1])
