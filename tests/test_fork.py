"""A fork's first population (the population half): evolution/remap/population.py."""

import numpy as np
import pytest

from evolution.controllers.neural import NeuralController
from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from evolution.remap.population import fork_population, same_body
from evolution.individual import Individual
from sim.parser import parse_body
from sim.settings import PhysicsSettings
from test_remap import HANDLESS, HUMANOID, HUMANOID_TEXT, NECK

PHYSICS = PhysicsSettings(episode_steps=30)


@pytest.fixture(scope="module")
def heads():
    ev = EpisodeEvaluator(EvalContext(HUMANOID_TEXT, "humanoid", "quant-joint", PHYSICS))
    rng = np.random.default_rng(0)
    out = []
    for _ in range(3):
        g = ev.controller.random_genome(rng)
        out.append(Individual(g, ev.evaluate(g, None, record=False), "child"))
    return out


def test_same_body_ignores_name_and_text_but_not_geometry():
    renamed = parse_body("# a comment\n" + HUMANOID_TEXT, "other.body")
    assert renamed.name != HUMANOID.name and same_body(HUMANOID, renamed)
    assert not same_body(HUMANOID, NECK) and not same_body(HUMANOID, HANDLESS)


def test_a_fork_with_nothing_changed_keeps_genomes_and_evaluations(heads):
    f = fork_population(heads, 7, 3, HUMANOID, "quant-joint", prev_best=1.25)
    assert f.reused_evaluations == 3 and f.remap is None and f.prev_best == 1.25
    for h, k in zip(heads, f.heads):
        assert k.genome is h.genome and k.evaluation is h.evaluation and k.origin == "forked"
    assert [o.parents for o in f.origins] == [((7, 0),), ((7, 1),), ((7, 2),)]
    assert all(o.run == 3 and o.kind == "forked" for o in f.origins)


def test_a_geometry_edit_keeps_every_weight_but_needs_new_evaluations(heads):
    f = fork_population(heads, 7, 3, HUMANOID, "quant-joint", new_body=NECK, prev_best=1.25)
    assert f.reused_evaluations == 0 and f.prev_best is None
    assert f.remap.carried == heads[0].genome.size and f.remap.new == 0
    for h, k in zip(heads, f.heads):
        assert np.array_equal(k.genome, h.genome) and k.evaluation is None and k.origin == "remapped"
    assert f.summary()["remap"]["carried"] == heads[0].genome.size


def test_a_fork_onto_a_handless_body_with_another_variant_drives_it(heads):
    f = fork_population(heads, 7, 3, HUMANOID, "quant-joint", new_body=HANDLESS, new_variant="quant-vector",
                        rng=np.random.default_rng(1))
    assert f.remap.new > 0 and f.remap.carried > 0
    c = NeuralController(HANDLESS, "quant-vector", PHYSICS)
    for k in f.heads:
        c.set_genome(k.genome)  # the right length and dtype for the new body and variant
    with pytest.raises(ValueError, match="complete generation"):
        fork_population([], 0, 1, HUMANOID, "sin")
