"""Lineage: evolution/lineage.py — origins of heads and their ancestor tree."""

import numpy as np
import pytest

from evolution.strategies.breeding import breed
from evolution.strategies.family import Generation
from evolution.evaluation.fitness import Outcome
from evolution.individual import Evaluation, Individual
from evolution.lineage import COPIES, ORIGINS, Origin, ancestor_tree, describe, generation_origins
from evolution.settings import EvolutionSettings

SETTINGS = EvolutionSettings(families=10, members=4, rounds=3, generations=3)
TARGET = np.linspace(-1, 1, 12)


def evaluate(batch):
    """A cheap deterministic fitness (no physics): closeness to a target genome."""
    return [Evaluation(float(np.exp(-np.sum((i.genome - TARGET) ** 2) / 12)), Outcome.COMPLETED, 1, 0.0)
            for i in batch]


def run_generation(heads, rng):
    gen = Generation(heads, SETTINGS, rng)
    while not gen.done:
        gen.tell(evaluate(gen.ask()))
    return gen


def crossover_parents(child: np.ndarray, pool: list[Individual]) -> tuple[str, str]:
    """Test-side stand-in for breeding recording its parents: the two pool genomes that
    supply every gene of an (unmutated) crossover child, the one supplying more first."""
    match = np.array([p.genome == child for p in pool])
    a = int(np.argmax(match.sum(axis=1)))
    rest = ~match[a]
    b = next(j for j in range(len(pool)) if j != a and match[j][rest].all()) if rest.any() else a
    return pool[a].key, pool[b].key


def test_origins_of_a_real_generation_follow_breeding_and_the_rounds():
    rng = np.random.default_rng(3)
    g0 = run_generation([Individual(rng.standard_normal(12)) for _ in range(SETTINGS.families)], rng)
    heads0 = g0.heads
    where0 = {h.key: (0, i) for i, h in enumerate(heads0)}
    starts = breed(heads0, SETTINGS, rng)
    kinds = [s.origin for s in starts]
    assert {"elite", "carried", "random", "child"} <= set(kinds)
    parents = []
    for s in starts:
        if s.origin in COPIES:
            parents.append((s.key,))
        elif s.origin == "child":
            parents.append(crossover_parents(s.genome, heads0))
        else:
            parents.append(())
    start_keys = [s.key for s in starts]
    g1 = run_generation(starts, rng)
    origins = generation_origins(kinds, parents, start_keys, [h.key for h in g1.heads], g1.learned,
                                 where0.get)
    assert len(origins) == SETTINGS.families
    for f, (o, s, h) in enumerate(zip(origins, starts, g1.heads)):
        assert o.kind == s.origin
        assert o.member == (h.key != s.key)
        assert o.mimicked == (o.member and g1.learned[f])
        if o.kind in COPIES:
            (p,) = o.parents
            assert np.array_equal(heads0[p[1]].genome, s.genome) and p[0] == 0
        if o.kind == "child":
            a, b = (heads0[i].genome for _, i in o.parents)
            assert np.all((s.genome == a) | (s.genome == b))
            assert np.mean(s.genome == a) >= np.mean(s.genome == b)
    assert any(o.member for o in origins), "some family should have had a member win"
    assert origins[0].kind == "elite" and origins[0].parents == (where0[heads0[int(np.argmax(
        [h.fitness for h in heads0]))].key],)


def test_an_unknown_parent_is_a_clear_error():
    with pytest.raises(LookupError, match="not a stored head"):
        generation_origins(["carried"], [("nope",)], ["k"], ["k"], [False], {}.get)


def test_origin_checks_its_shape_and_round_trips():
    with pytest.raises(ValueError, match="unknown origin"):
        Origin("cloned")
    with pytest.raises(ValueError, match="2 parent"):
        Origin("child", ((0, 1), (0, 2), (0, 3)))
    with pytest.raises(ValueError, match="1 parent"):
        Origin("carried")
    with pytest.raises(ValueError, match="member"):
        Origin("random", mimicked=True)
    o = Origin("child", ((3, 12), (3, 40)), member=True, mimicked=True)
    assert Origin.from_dict(o.to_dict()) == o
    assert describe(o) == ("crossover of 3-12 (dominant) and 3-40, then a family member that mimicked its head"
                           " and became head")
    assert describe(Origin("forked", ((7, 0),), run=2)) == "7-0 of run 2, forked"
    assert set(COPIES) <= set(ORIGINS)


def test_ancestor_tree_walks_parents_and_grandparents():
    store = {
        (2, 0): Origin("child", ((1, 0), (1, 1))),
        (1, 0): Origin("elite", ((0, 3),)),
        (1, 1): Origin("child", ((0, 3), (0, 5)), member=True),
        (0, 3): Origin("initial"),
        (0, 5): Origin("initial"),
    }
    lookup = lambda g, i: (store[(g, i)], {"fitness": g + i / 10}) if (g, i) in store else None  # noqa: E731
    t = ancestor_tree(lookup, 2, 0, depth=2)
    assert t["text"].startswith("crossover of 1-0 (dominant) and 1-1") and t["fitness"] == 2.0
    p0, p1 = t["parents"]
    assert (p0["generation"], p0["index"], p1["index"]) == (1, 0, 1)
    assert [(q["generation"], q["index"]) for q in p0["parents"]] == [(0, 3)]
    assert p0["parents"][0]["parents"] == []  # depth 2 stops at the grandparents
    assert p1["parents"][0].get("seen") is True  # 0-3 reached twice: expanded once
    assert "parents" in p1["parents"][1] and p1["parents"][1]["origin"]["kind"] == "initial"
    assert ancestor_tree(lookup, 2, 0, depth=0)["parents"] == []
    assert ancestor_tree(lookup, 9, 9)["missing"] is True
    fork = {(0, 0): Origin("forked", ((5, 2),), run=1)}
    t = ancestor_tree(lambda g, i: (fork[(g, i)], {}) if (g, i) in fork else None, 0, 0, run=4)
    assert t["parents"] == [{"generation": 5, "index": 2, "run": 1}]
