"""Body edits that keep a gait: evolution/remap/cpg.py (cpg and hybrid genomes), the bundled
walker on an edited humanoid, ``evolab fork --body`` on a cpg run and ``evolab run --from-genome``."""

import json
import re
from functools import lru_cache

import numpy as np
import pytest

from app.cli.runs import from_genome
from app.cli.simulate import simulate
from app.runs.bodies import resolve_genome
from app.runs.config import RunConfig
from app.runs.errors import UserError
from app.runs.genome_file import genome_on, read_genome_file
from app.runs.store import Store
from evolution.controllers.cpg import CpgController, HybridController
from evolution.genome import GenomeSpace, unpack_genome
from evolution.remap.cpg import dof_keys
from evolution.remap.plan import plan_remap, remap_genome
from evolution.strategies.cmaes import CmaesStrategy
from sim.episode import Episode
from sim.parser import load_body, parse_body
from sim.settings import PhysicsSettings
from support import REPO, evolab
from test_remap import HUMANOID, HUMANOID_TEXT, block

PHYS = PhysicsSettings(episode_steps=300)
WALKER = read_genome_file(str(resolve_genome("walker")))
SMALL = REPO / "bodies" / "small.body"
SERIAL = ("--backend", "serial")


def scaled(text: str, comments: tuple[str, ...], axis: int, f: float) -> str:
    """Segments ``comments`` scaled by ``f`` along file ``axis``: dimensions, positions and the
    positions of the joints they hang their children on."""
    def vec(m):
        v = [float(x) for x in m.group(2).split(",")]
        v[axis] *= f
        return m.group(1) + ", ".join(f"{x:.4f}" for x in v)

    for c in comments:
        a, b = block(text, c)
        text = text[:a] + re.sub(r"((?:segmentDimension|segmentPosition|jointPosition)\s+)([-\d., ]+?)(?=\n)",
                                 vec, text[a:b]) + text[b:]
    return text


def longer_legs(f: float) -> str:
    return scaled(HUMANOID_TEXT, ("right upper leg", "right lower leg", "left upper leg", "left lower leg"), 1, f)


def without_right_arm(text: str) -> str:
    """The right arm (upper arm 12, lower arm 13, hand 14) and the shoulder 2 → 12 removed."""
    for c in ("right upper arm", "right lower arm", "right hand"):
        a, b = block(text, c)
        text = text[:a] + text[b:]
    shoulder = re.search(r"  child\n    childID       12\n(    .*\n)+?(?=  child\n)", text)
    return text[:shoulder.start()] + text[shoulder.end():]


def short_right_foot(text: str) -> str:
    """The right foot 20 % shorter: its shape has no mirror image, its ankle joint still has."""
    return scaled(text, ("right foot",), 2, 0.8)


def forward_right_ankle(text: str) -> str:
    """The right ankle 0.1 file units (8 mm) further forward on its shank: no mirror image of
    the left one any more (the ankles unpaired)."""
    a, b = block(text, "right lower leg")
    moved = text[a:b].replace("jointPosition     0.0, -2.8, 0.0", "jointPosition     0.0, -2.8, 0.1")
    assert moved != text[a:b]
    return text[:a] + moved + text[b:]


TAIL = """
# tail
segment
segmentID      18
segmentType    0
segmentDimension 0.2, 0.2, 0.8
segmentPosition 0.0, 0.0, 0.9
"""


def with_tail(text: str) -> str:
    """A new segment on the sagittal plane: a tail hinged (pitch) behind the hip: a new DOF."""
    a, b = block(text, "hip")
    hip = text[a:b].replace("segmentChildren\n", "segmentChildren\n  child\n    childID      18\n    jointType    1\n"
                            "    jointPosition 0.0, 0.0, -1.0\n    jointAxis    1.0, 0.0, 0.0\n"
                            "    jointConstraint -20, 20\n", 1)
    return text[:a] + hip + text[b:] + TAIL


@lru_cache(maxsize=None)
def body(name: str):
    text = {"legs+10": longer_legs(1.1), "armless": without_right_arm(HUMANOID_TEXT),
            "short-foot": short_right_foot(HUMANOID_TEXT), "forward-ankle": forward_right_ankle(HUMANOID_TEXT), "tail": with_tail(HUMANOID_TEXT)}[name]
    return parse_body(text, f"{name}.body")


def random_cpg(b, seed=0) -> np.ndarray:
    return CpgController(b).random_genome(np.random.default_rng(seed))


def motion(b, genome, steps=(0, 17, 40, 63)) -> dict:
    """Every DOF's target angles at these steps (from rest: the reflexes add 0), by DOF key."""
    ctl = CpgController(b, PHYS)
    ctl.set_genome(genome)
    ep = Episode(b, PHYS)
    rows = []
    for s in steps:
        ep.reset()
        ctl.reset(ep)
        ep.steps = s
        rows.append(ctl.targets(ep).copy())
    return dict(zip(dof_keys(ctl.layout), np.array(rows).T))


def test_the_edited_bodies_are_what_the_tests_say():
    legs = body("legs+10")
    assert [j.child for j in legs.joints] == [j.child for j in HUMANOID.joints]
    assert legs.segment(6).half_extents[1] == pytest.approx(1.1 * HUMANOID.segment(6).half_extents[1])
    armless = body("armless")
    assert {12, 13, 14} & set(armless.by_id) == set() and armless.dof == HUMANOID.dof - 7
    assert body("tail").dof == HUMANOID.dof + 1


@pytest.mark.parametrize("name", ["humanoid", "quadruped", "small"])
@pytest.mark.parametrize("variant", ["cpg", "hybrid"])
def test_a_genome_on_the_same_body_is_returned_bit_for_bit(variant, name):
    b = load_body(REPO / "bodies" / f"{name}.body")
    ctl = CpgController(b) if variant == "cpg" else HybridController(b)
    g = ctl.random_genome(np.random.default_rng(4))
    plan = plan_remap(b, parse_body(b.source, "copy.body"), variant)
    r = plan.apply(g)
    assert plan.identity and r.genome.tobytes() == g.tobytes() and r.genome is not g
    assert plan.summary()["carried"] == g.size and plan.new == 0 and plan.dropped == 0


def test_longer_legs_keep_every_gene():
    g = random_cpg(HUMANOID)
    r = remap_genome(g, HUMANOID, body("legs+10"), "cpg")
    assert r.genome.tobytes() == g.tobytes() and r.carried == g.size and r.new == 0
    hybrid = HybridController(HUMANOID).random_genome(np.random.default_rng(1))
    plan = plan_remap(HUMANOID, body("legs+10"), "hybrid")
    assert plan.apply(hybrid).genome.tobytes() == hybrid.tobytes() and plan.dropped == 0


def test_an_arm_removed_drops_that_arm_and_the_rest_moves_as_before():
    armless = body("armless")
    g = random_cpg(HUMANOID, 2)
    plan = plan_remap(HUMANOID, armless, "cpg")
    r = plan.apply(g)
    before, after = motion(HUMANOID, g), motion(armless, r.genome)
    assert set(after) == set(before) - {k for k in before if k[0][2] in (12, 13, 14)}  # the arm's 7 DOFs gone
    for k, v in after.items():  # the left arm, unpaired now, moves as the pair's mirror image did
        assert np.array_equal(v, before[k]), k
    # the arm's pair genes now drive the left arm alone: nothing of the cpg genome is lost
    assert plan.new == 0 and plan.dropped == 0 and r.genome.size == g.size
    # the hybrid's network drops exactly the arm's weights (the 3 joints' inputs and outputs)
    hp = plan_remap(HUMANOID, armless, "hybrid")
    n_old, n_new = HybridController(HUMANOID).genome_length, HybridController(armless).genome_length
    assert hp.new == 0 and hp.dropped == n_old - n_new > 0 and hp.summary()["network"]["joints_dropped"] == 3


def test_a_foot_of_another_shape_keeps_its_ankle_mirrored_and_every_gene():
    short = body("short-foot")
    assert CpgController(short).layout.length == CpgController(HUMANOID).layout.length
    g = random_cpg(HUMANOID, 5)
    r = remap_genome(g, HUMANOID, short, "cpg")
    assert r.genome.tobytes() == g.tobytes() and r.carried == g.size and r.new == 0
    assert all(np.array_equal(v, motion(HUMANOID, g)[k]) for k, v in motion(short, r.genome).items())


def test_an_unpaired_ankle_is_dropped_onto_a_paired_body():
    short = body("forward-ankle")
    g = random_cpg(short, 3)
    g[CpgController(short).layout.turn_gene] = 0.0  # the turn's sign on an unpaired left yaw is +1
    plan = plan_remap(short, HUMANOID, "cpg")
    r = plan.apply(g)
    assert plan.dropped == 9 and plan.new == 0 and r.genome.size == g.size - 9  # the left ankle's 3 oscillators
    before, after = motion(short, g), motion(HUMANOID, r.genome)
    ankle = {k for k in after if k[0][2] == 11}  # the left ankle (10 -> 11) mirrors the right one now
    for k in set(after) - ankle:
        assert np.allclose(after[k], before[k], rtol=0, atol=1e-12), k
    # and back: the paired ankles' genes become two unpaired ankles that move exactly as before
    back = plan_remap(HUMANOID, short, "cpg").apply(r.genome).genome
    assert all(np.allclose(v, after[k], rtol=0, atol=1e-12) for k, v in motion(short, back).items())


def test_a_new_dof_starts_at_zero_and_holds_its_rest_angle():
    tail = body("tail")
    plan = plan_remap(HUMANOID, tail, "cpg")
    r = plan.apply(WALKER.genome)
    new = np.flatnonzero(plan.source < 0)
    assert plan.new == len(new) == 3 and plan.carried == WALKER.genome.size and plan.dropped == 0
    assert np.all(r.genome[new] == 0.0)
    tail_dof = [k for k in dof_keys(CpgController(tail).layout) if k[0][2] == 18]
    assert len(tail_dof) == 1 and np.all(motion(tail, r.genome)[tail_dof[0]] == 0.0)
    # cpg -> hybrid: the network is new, all 0: no correction
    h = plan_remap(HUMANOID, tail, "cpg", new_variant="hybrid").apply(WALKER.genome).genome
    assert h.size == HybridController(tail).genome_length and np.array_equal(h[:r.genome.size], r.genome)
    assert not h[r.genome.size:].any()


def test_cpg_onto_a_network_variant_is_refused_in_one_line():
    for old, new in (("cpg", "quant-joint"), ("quant-joint", "hybrid")):
        with pytest.raises(ValueError, match=f"cannot remap variant '{old}' genomes onto variant '{new}'") as e:
            plan_remap(HUMANOID, HUMANOID, old, new_variant=new)
        assert "\n" not in str(e.value)


def test_the_bundled_walker_walks_on_legs_ten_percent_longer():
    r = simulate(body("legs+10"), genome_file="walker")
    print(f"walker on legs +10 %: upright {r['upright_s']} s, forward {r['forward_m']:.2f} m,"
          f" fitness {r['fitness']:.2f}")  # measured: 10.0 s, 5.42 m, 36.37 (on the humanoid: 10.0 s, 5.01 m)
    assert r["remap"]["carried"] == 96 and r["remap"]["new"] == 0 and r["remap"]["unit"] == "genes"
    assert r["upright_s"] == 10.0 and r["forward_m"] > 4.0 and r["outcome"] == "completed"


def test_from_genome_starts_cmaes_at_the_remapped_walker():
    b = body("legs+10")
    cfg = from_genome(RunConfig.from_preset(b.name, b.source, "walk", seed=3), b, "walker")
    genome, summary = genome_on(WALKER, b)
    assert summary["carried"] == 96 and unpack_genome(cfg.evolution.start).tobytes() == genome.tobytes()
    assert RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg  # it is stored with the run
    space = GenomeSpace.of(CpgController(b, settings=cfg.controller), cfg.evolution)
    state = CmaesStrategy(cfg.evolution, space).init(cfg.seed)
    assert state["cmaes"]["mean"] == genome.tolist()
    with pytest.raises(UserError, match="variant 'hybrid'"):
        from_genome(RunConfig.from_preset(b.name, b.source, "walk", "hybrid"), b, "walker")
    with pytest.raises(UserError, match="model 'family' has none"):
        from_genome(RunConfig.from_preset(b.name, b.source, "interactive", "cpg"), b, "walker")


@pytest.fixture(scope="module")
def cpg_run(tmp_path_factory):
    """Run 1: one generation of the small body under the walk's variant and model (cpg, CMA-ES),
    smoke-sized; its elite exported."""
    data = tmp_path_factory.mktemp("cpg")
    out = json.loads(evolab("run", "--body", SMALL, "--preset", "smoke", "--variant", "cpg", "--model", "cmaes",
                            "--generations", 1, "--seed", 2, *SERIAL, "--data", data, "--json").stdout)
    assert out["run_id"] == 1
    evolab("export", 1, "--generation", 0, "--out", data / "g.genome.json", "--data", data)
    edited = data / "short-foot.body"
    edited.write_text(SMALL.read_text().replace("segmentDimension 0.8, 0.3, 1.6", "segmentDimension 0.8, 0.3, 1.4"))
    return data, edited


def test_fork_body_on_a_cpg_run(cpg_run):
    data, edited = cpg_run
    out = json.loads(evolab("fork", 1, "--generation", 0, "--body", edited, "--generations", 0, *SERIAL,
                            "--data", data, "--json").stdout)
    r = out["remap"]
    assert r["unit"] == "genes" and r["new"] == 0 and r["dropped"] == 0 and r["carried"] > 0
    assert out["reused_evaluations"] == 0 and len(out["generations"]) == 1  # simulated on the new body
    with Store(data) as store:
        kid, mum = store.head_individuals(out["run_id"], 0), store.head_individuals(1, 0)
        assert [h.genome.tobytes() for h in kid] == [h.genome.tobytes() for h in mum]  # a geometry edit
        assert store.get_run(out["run_id"]).config.body_text == edited.read_text()


def test_run_from_genome_starts_at_it_and_is_deterministic(cpg_run):
    data, edited = cpg_run
    gf = read_genome_file(str(data / "g.genome.json"))
    args = ("run", "--body", edited, "--preset", "smoke", "--variant", "cpg", "--model", "cmaes", "--generations", 1,
            "--from-genome", data / "g.genome.json", "--seed", 5, *SERIAL, "--data", data, "--json")
    a, b = json.loads(evolab(*args).stdout), json.loads(evolab(*args).stdout)
    with Store(data) as store:
        start, _ = genome_on(gf, parse_body(edited.read_text(), "short-foot"))
        for run in (a, b):
            cp = store.checkpoint(run["run_id"], 0)[1]
            assert cp["cmaes"]["mean"] == start.tolist()  # generation 0 was sampled around the genome
        heads = [[h.genome.tobytes() for h in store.head_individuals(r["run_id"], 0)] for r in (a, b)]
        assert heads[0] == heads[1]
        fresh = store.head_individuals(1, 0)  # the parent started at 0: its samples are elsewhere
        assert np.linalg.norm(np.mean([h.genome for h in store.head_individuals(a["run_id"], 0)], 0) - start) < \
            np.linalg.norm(np.mean([h.genome for h in fresh], 0) - start)
    assert [g["best"] for g in a["generations"]] == [g["best"] for g in b["generations"]]
    r = evolab("run", "--body", edited, "--preset", "smoke", "--variant", "cpg", "--from-genome", data / "g.genome.json",
               "--data", data, check=False)
    assert r.returncode == 1 and "model 'family' has none" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = evolab("run", "--body", edited, "--preset", "smoke", "--variant", "hybrid", "--model", "cmaes",
               "--from-genome", data / "g.genome.json", "--data", data, check=False)
    assert r.returncode == 1 and "pass --variant cpg" in r.stderr and len(r.stderr.strip().splitlines()) == 1
