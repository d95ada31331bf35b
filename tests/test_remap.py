"""Body edits that keep what was learned: evolution/remap/network.py."""

import re

import numpy as np
import pytest

from evolution.controllers.neural import NeuralController
from evolution.controllers.network import unpack
from evolution.controllers.output import NODES_PER_JOINT
from evolution.remap.plan import REMAPPABLE_VARIANTS, plan_remap as plan_any
from evolution.remap.network import NETWORK_VARIANTS, input_elements, joint_key, plan_remap, remap_genome, remap_population
from evolution.settings import ANIMATION_VARIANTS, VARIANTS, ControllerSettings
from evolution.controllers.inputs import Variant
from sim.episode import Episode
from sim.parser import parse_body
from sim.rollout import run
from sim.settings import PhysicsSettings
from support import REPO

HUMANOID_TEXT = (REPO / "bodies" / "humanoid.body").read_text()
HUMANOID = parse_body(HUMANOID_TEXT, "humanoid.body")


def block(text: str, comment: str) -> tuple[int, int]:
    """Start and end (exclusive) of the segment block that follows ``# comment``."""
    start = text.index(f"# {comment}\n")
    nxt = text.find("\n# ", start + 1)
    return start, (len(text) if nxt < 0 else nxt + 1)


def shorter_neck(text: str) -> str:
    """A geometry-only edit: the neck is 0.2 instead of 0.3 half-units tall, the head sits lower."""
    a, b = block(text, "neck")
    neck = text[a:b]
    neck = neck.replace("segmentDimension 1.0,  0.3,  1.0", "segmentDimension 1.0,  0.2,  1.0")
    neck = neck.replace("segmentPosition  0.0, -0.4,  0.0", "segmentPosition  0.0, -0.3,  0.0")
    neck = neck.replace("jointPosition  0.0,  0.4,  0.5", "jointPosition  0.0,  0.3,  0.5")
    assert neck != text[a:b]
    return text[:a] + neck + text[b:]


def without_right_hand(text: str) -> str:
    """Remove the right hand (segment 14, a leaf) and its wrist joint (13 → 14)."""
    a, b = block(text, "right hand")
    text = text[:a] + text[b:]
    a, b = block(text, "right lower arm")
    arm = re.sub(r"segmentChildren\n  child\n    childID      14\n(    .*\n)+", "", text[a:b])
    assert "childID" not in arm
    return text[:a] + arm + text[b:]


NECK = parse_body(shorter_neck(HUMANOID_TEXT), "neck.body")
HANDLESS = parse_body(without_right_hand(HUMANOID_TEXT), "handless.body")


def genome_for(body, variant, seed=0):
    return NeuralController(body, variant).random_genome(np.random.default_rng(seed))


def test_every_variant_is_remapped():
    assert set(REMAPPABLE_VARIANTS) == set(VARIANTS)
    assert set(NETWORK_VARIANTS) | set(ANIMATION_VARIANTS) == set(VARIANTS)
    assert not set(NETWORK_VARIANTS) & set(ANIMATION_VARIANTS)


@pytest.mark.parametrize("variant", ANIMATION_VARIANTS)
def test_the_animation_variants_remap_onto_a_body_but_not_onto_a_network_variant(variant):
    assert plan_any(HUMANOID, NECK, variant).summary()["unit"] == "genes"  # tests/test_remap_cpg.py
    with pytest.raises(ValueError, match=f"cannot remap variant '{variant}' genomes onto variant 'sin'"):
        plan_any(HUMANOID, NECK, variant, new_variant="sin")
    with pytest.raises(ValueError, match=f"cannot remap variant 'quant-joint' genomes onto variant '{variant}'"):
        plan_any(HUMANOID, HUMANOID, "quant-joint", new_variant=variant)
    with pytest.raises(ValueError, match=f"cannot remap variant '{variant}' genomes as a network"):
        plan_remap(HUMANOID, NECK, variant)


def test_the_edited_bodies_are_what_the_tests_say():
    assert [joint_key(j) for j in NECK.joints] == [joint_key(j) for j in HUMANOID.joints]
    assert NECK.segment(1).half_extents != HUMANOID.segment(1).half_extents
    assert 14 not in HANDLESS.by_id and len(HANDLESS.joints) == len(HUMANOID.joints) - 1
    assert all(j.child != 14 for j in HANDLESS.joints)


@pytest.mark.parametrize("variant", NETWORK_VARIANTS)
def test_identical_bodies_give_the_identical_genome(variant):
    g = genome_for(HUMANOID, variant)
    r = remap_genome(g, HUMANOID, HUMANOID, variant)
    assert r.new == 0 and r.carried == g.size
    assert np.array_equal(r.genome, g) and r.genome is not g


@pytest.mark.parametrize("variant", NETWORK_VARIANTS)
def test_a_geometry_only_edit_carries_every_weight(variant):
    g = genome_for(HUMANOID, variant, 1)
    plan = plan_remap(HUMANOID, NECK, variant)
    assert plan.identity
    r = plan.apply(g)  # no rng needed: nothing is new
    assert (r.carried, r.new, plan.dropped) == (g.size, 0, 0)
    assert np.array_equal(r.genome, g)


@pytest.mark.parametrize("variant", NETWORK_VARIANTS)
def test_removing_a_hand_carries_every_weight_of_what_remains(variant):
    g = genome_for(HUMANOID, variant, 2)
    plan = plan_remap(HUMANOID, HANDLESS, variant)
    r = plan.apply(g)
    new_len = NeuralController(HANDLESS, variant).genome_length
    assert r.genome.shape == (new_len,)
    assert (r.carried, r.new) == (new_len, 0)
    assert plan.joints_dropped == 1 and plan.joints_new == 0
    assert plan.dropped == g.size - new_len > 0

    old_c, new_c = NeuralController(HUMANOID, variant), NeuralController(HANDLESS, variant)
    W1o, b1o, W2o, b2o = unpack(g, old_c.shape)
    W1n, b1n, W2n, b2n = unpack(r.genome, new_c.shape)
    assert np.array_equal(b1n, b1o)
    # each remaining joint keeps its 27 output rows and biases
    old_j = [joint_key(j) for j in HUMANOID.joints]
    for k, j in enumerate(HANDLESS.joints):
        o = old_j.index(joint_key(j))
        rows_n, rows_o = slice(k * NODES_PER_JOINT, (k + 1) * NODES_PER_JOINT), slice(o * NODES_PER_JOINT,
                                                                                   (o + 1) * NODES_PER_JOINT)
        assert np.array_equal(W2n[rows_n], W2o[rows_o]), j
        assert np.array_equal(b2n[rows_n], b2o[rows_o]), j
    # each remaining input keeps its column
    old_keys = input_elements(old_c.variant, HUMANOID)
    for i, key in enumerate(input_elements(new_c.variant, HANDLESS)):
        assert np.array_equal(W1n[:, i], W1o[:, old_keys.index(key)]), key


@pytest.mark.parametrize("variant", ["quant-vector", "qual-joint", "sin"])
def test_adding_a_hand_back_initialises_only_its_weights(variant):
    g = genome_for(HANDLESS, variant, 3)
    r1 = remap_genome(g, HANDLESS, HUMANOID, variant, np.random.default_rng(7))
    r2 = remap_genome(g, HANDLESS, HUMANOID, variant, np.random.default_rng(7))
    assert np.array_equal(r1.genome, r2.genome)  # seeded: reproducible
    hidden = ControllerSettings().hidden
    shape = NeuralController(HUMANOID, variant).shape
    inputs_new = shape.n_in - NeuralController(HANDLESS, variant).shape.n_in
    # the wrist's 27 outputs (W2 rows and biases) and the new inputs' W1 columns
    assert r1.new == NODES_PER_JOINT * (hidden + 1) + hidden * inputs_new
    assert r1.carried == g.size
    back = remap_genome(r1.genome, HUMANOID, HANDLESS, variant)
    assert np.array_equal(back.genome, g)  # and removing it again gives the original
    silent = remap_genome(g, HANDLESS, HUMANOID, variant, np.random.default_rng(7), scale=0.0)
    assert np.count_nonzero(silent.genome) == g.size  # the new genes are exactly zero


def test_no_rng_with_new_genes_is_a_clear_error():
    g = genome_for(HANDLESS, "sin")
    with pytest.raises(ValueError, match="rng"):
        remap_genome(g, HANDLESS, HUMANOID, "sin")
    with pytest.raises(ValueError, match="length"):
        remap_genome(g[:-1], HANDLESS, HUMANOID, "sin", np.random.default_rng(0))


@pytest.mark.parametrize("variant", ["quant-joint", "qual-joint", "quant-vector", "qual-vector"])
def test_shared_inputs_mean_the_same_in_both_bodies(variant):
    """The per-input element keys are right: at rest, with a previous output that differs
    per joint DOF, every carried input of the new body's network has the same value as the
    old input it was carried from. Removing the head keeps the vector variants' encoding
    ranges (the body's extent, set by the hands) and every joint's limits."""
    a, b = block(HUMANOID_TEXT, "head")
    text = HUMANOID_TEXT[:a] + HUMANOID_TEXT[b:]
    text = re.sub(r"segmentChildren\n  child\n    childID       0\n(    .*\n)+", "", text)
    headless = parse_body(text, "headless.body")
    assert headless.extent == HUMANOID.extent
    vals = {}
    for body in (HUMANOID, headless):
        v = Variant(variant, body)
        ep = Episode(body)
        prev = np.concatenate([np.full(j.dof, 0.1 * (j.parent + 2 * j.child) - 2.0) + 0.3 * np.arange(j.dof)
                               for j in body.joints])
        x = np.empty(v.size)
        v.build(ep, prev, x)
        vals[body.name] = dict(zip(input_elements(v, body), x))
    old, new = vals["humanoid"], vals["headless"]
    assert len(new) < len(old)
    for key, value in new.items():
        assert value == old[key], key
    # and the test has teeth: the values of different joints' inputs differ
    assert len({round(float(x), 12) for x in new.values()}) > 10


@pytest.mark.parametrize("variant", NETWORK_VARIANTS)
def test_a_remapped_genome_drives_the_new_body(variant):
    physics = PhysicsSettings(episode_steps=20)
    g = genome_for(HUMANOID, variant, 4)
    (r,), plan = remap_population([g], HUMANOID, HANDLESS, variant, physics=physics)
    c = NeuralController(HANDLESS, variant, physics, genome=r.genome)
    out = run(Episode(HANDLESS, physics), c, 20)
    assert out.steps == 20 and not out.blown_up
    assert plan.summary()["carried"] == r.carried


@pytest.mark.parametrize("variant", ["quant-joint", "quant-vector"])
def test_input_keys_name_the_element_the_input_measures(variant):
    """Ground truth independent of the layout code: a plain input is its raw value mapped
    linearly onto [-1, 1], so with a previous output that differs per DOF each
    ``previous output`` input must equal prev[that joint's DOF] / ω_max, and each segment
    position input that segment's rest COM relative to the base (from the body file) / R."""
    from sim.frames import to_world

    physics = PhysicsSettings()
    v = Variant(variant, HUMANOID, physics)
    ep = Episode(HUMANOID, physics)
    prev = np.linspace(-4.0, 4.5, HUMANOID.dof)
    x = np.empty(v.size)
    v.build(ep, prev, x)
    start = dict(zip((joint_key(j) for j in HUMANOID.joints),
                     np.cumsum([0] + [j.dof for j in HUMANOID.joints])[:-1]))
    r = HUMANOID.extent * physics.unit_length
    base = np.array(HUMANOID.rest_com[HUMANOID.base])
    checked = 0
    for value, (part, element, slot) in zip(x, input_elements(v, HUMANOID)):
        if part.startswith("previous output"):
            assert value == pytest.approx(prev[start[element] + slot] / physics.max_joint_speed), (part, element)
            checked += 1
        elif part == "segment positions":
            rel = to_world(np.array(HUMANOID.rest_com[element[1]]) - base) * physics.unit_length
            assert value == pytest.approx(rel[slot] / r, abs=1e-6), element
            checked += 1
    assert checked == HUMANOID.dof + (3 * (len(HUMANOID.segments) - 1) if variant == "quant-vector" else 0)


@pytest.mark.parametrize("old, new, shared_inputs", [
    ("quant-vector", "quant-joint", "previous output"),  # plain previous output in both
    ("qual-joint", "qual-vector", "previous output"),  # the same qualitative encoding in both
    ("sin", "qual-joint", None),  # nothing in common on the input side
    ("quant-joint", "qual-joint", None),  # the same data, another encoding: not the same input
])
def test_a_fork_with_another_variant_keeps_hidden_and_output_layers(old, new, shared_inputs):
    g = genome_for(HUMANOID, old, 5)
    r = remap_genome(g, HUMANOID, HUMANOID, old, np.random.default_rng(1), new_variant=new)
    oc, nc = NeuralController(HUMANOID, old), NeuralController(HUMANOID, new)
    assert r.genome.shape == (nc.genome_length,)
    W1o, b1o, W2o, b2o = unpack(g, oc.shape)
    W1n, b1n, W2n, b2n = unpack(r.genome, nc.shape)
    assert np.array_equal(b1n, b1o) and np.array_equal(W2n, W2o) and np.array_equal(b2n, b2o)
    old_keys = input_elements(oc.variant, HUMANOID)
    carried_cols = 0
    for i, key in enumerate(input_elements(nc.variant, HUMANOID)):
        if shared_inputs and key[0].startswith(shared_inputs):
            assert np.array_equal(W1n[:, i], W1o[:, old_keys.index(key)]), key
            carried_cols += 1
    expect = HUMANOID.dof if shared_inputs and old.startswith("quant") else 0
    if shared_inputs and old.startswith("qual"):
        expect = sum(p["inputs"] for p in nc.variant.describe() if p["name"].startswith(shared_inputs))
    assert carried_cols == expect
    assert r.carried == b1o.size + W2o.size + b2o.size + carried_cols * b1o.size
    NeuralController(HUMANOID, new, genome=r.genome)


def test_an_input_part_of_unknown_meaning_is_carried_only_between_identical_structures(monkeypatch):
    """A part this module cannot tie to body elements (say a new variant's oscillator
    phases): carried one to one when the structure is the same, new otherwise — no guess."""
    real = Variant.describe

    def describe(self):
        return [dict(p, name="oscillator phases") if p["name"] == "joint angles (hinges)" else p for p in real(self)]

    monkeypatch.setattr(Variant, "describe", describe)
    g = genome_for(HUMANOID, "quant-joint", 6)
    same = plan_remap(HUMANOID, NECK, "quant-joint")
    assert same.identity and np.array_equal(same.apply(g).genome, g)
    other = plan_remap(HUMANOID, HANDLESS, "quant-joint")
    n_hinges = HANDLESS.n_hinge
    assert other.inputs_new == n_hinges  # one plain input per hinge angle, all treated as new
