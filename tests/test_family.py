"""The family model (§6.2, §7.1.3) and human selection (docs/design.md §7), pinned with small hand-made cases."""

import numpy as np
import pytest

from evolution.strategies.marks import Marks, NoPicks
from evolution.strategies.breeding import breed, breed_aesthetic, crossover, ranked_pool, shares, tickets
from evolution.strategies.family import Generation
from evolution.evaluation.fitness import Outcome
from evolution.individual import Evaluation, Individual
from evolution.settings import PRESETS, EvolutionSettings

L = 6


def ev(f: float, outcome=Outcome.COMPLETED) -> Evaluation:
    return Evaluation(f, outcome, 10, 0.0)


def ind(value: float, fitness: float | None = None) -> Individual:
    return Individual(np.full(L, value), None if fitness is None else ev(fitness))


def rng(seed=0):
    return np.random.default_rng(seed)


# ---- tickets and shares ---------------------------------------------------------------
def test_tickets_are_one_for_the_worst_up_to_n_for_the_best():
    assert tickets(5).tolist() == [1, 2, 3, 4, 5]


def test_thesis_shares_are_1_elite_30_carried_10_random_59_children():
    sh = shares(100, PRESETS["thesis"].evolution)
    assert (sh.elite, sh.carried, sh.random, sh.children) == (1, 30, 10, 59)


def test_shares_of_a_small_generation_round_and_sum_to_n():
    s = EvolutionSettings(families=8)
    sh = shares(8, s)
    assert (sh.elite, sh.carried, sh.random, sh.children) == (1, 2, 1, 4)
    for n in range(1, 30):
        sh = shares(n, s, extra_elites=3)
        assert sh.elite + sh.carried + sh.random + sh.children == n
        assert min(sh.elite, sh.carried, sh.random, sh.children) >= 0


def test_ranked_pool_orders_worst_first():
    heads = [ind(0, 3.0), ind(1, 1.0), ind(2, 2.0)]
    pool = ranked_pool(heads, None)
    assert [p.fitness for p in pool] == [1.0, 2.0, 3.0]


def test_lottery_draws_in_proportion_to_tickets():
    heads = [ind(k, float(k)) for k in range(4)]  # fitness 0 < 1 < 2 < 3 -> tickets 1..4
    s = EvolutionSettings(families=2000, carry_fraction=1.0, random_fraction=0.0)
    nxt = breed(heads, s, rng(1))
    carried = [int(i.genome[0]) for i in nxt if i.origin == "carried"]
    freq = np.bincount(carried, minlength=4) / len(carried)
    assert np.allclose(freq, np.array([1, 2, 3, 4]) / 10, atol=0.03)


def test_breed_carries_the_elite_unchanged_with_its_evaluation():
    heads = [ind(k, float(k)) for k in range(10)]
    s = EvolutionSettings(families=10)
    nxt = breed(heads, s, rng(2))
    assert len(nxt) == 10
    assert nxt[0].origin == "elite" and nxt[0].genome is heads[9].genome and nxt[0].evaluation is heads[9].evaluation
    origins = [i.origin for i in nxt]
    assert origins.count("carried") == 3 and origins.count("random") == 1 and origins.count("child") == 5
    for i in nxt:
        if i.origin == "carried":
            assert any(i.genome is h.genome for h in heads) and i.evaluation is not None
        if i.origin in ("random", "child"):
            assert i.evaluation is None


def test_random_heads_are_standard_normal():
    heads = [ind(k, float(k)) for k in range(3)]
    s = EvolutionSettings(families=400, carry_fraction=0.0, random_fraction=1.0)
    genomes = np.array([i.genome for i in breed(heads, s, rng(3)) if i.origin == "random"])
    assert abs(genomes.mean()) < 0.05 and abs(genomes.std() - 1.0) < 0.05


def test_crossover_takes_75_percent_of_genes_from_the_dominant_parent():
    a, b = np.zeros(20000), np.ones(20000)
    child = crossover(a, b, 0.75, rng(4))
    assert set(np.unique(child)) <= {0.0, 1.0}
    assert abs((child == 0).mean() - 0.75) < 0.01


def test_children_have_two_distinct_parents():
    heads = [ind(0, 1.0), ind(1, 2.0)]
    s = EvolutionSettings(families=200, carry_fraction=0.0, random_fraction=0.0, dominance=0.5)
    for child in breed(heads, s, rng(5)):
        if child.origin == "child":
            # with two distinct parents of values 0 and 1 and 6 genes, a child is a mix (or, rarely, a copy)
            assert set(np.unique(child.genome)) <= {0.0, 1.0}
    mixed = [c for c in breed(heads, s, rng(5)) if c.origin == "child" and len(np.unique(c.genome)) == 2]
    assert len(mixed) > 150  # a child of one parent twice would never mix


# ---- one generation ---------------------------------------------------------------------
def test_generation_start_makes_members_head_plus_gaussian_noise():
    s = EvolutionSettings(families=1, members=5000 // L, mutation=0.1)
    head = ind(0.5, 1.0)
    gen = Generation([head], s, rng(6))
    fam = gen.families[0]
    assert fam[0] is head and len(fam) == s.members
    noise = np.array([m.genome - 0.5 for m in fam[1:]])
    assert abs(noise.std() - 0.1) < 0.01 and abs(noise.mean()) < 0.01


def test_round_best_becomes_head_old_head_takes_its_place_others_mimic():
    s = EvolutionSettings(families=1, members=3, rounds=2, imitation=0.5)
    head = ind(0.0, 1.0)  # already evaluated: not simulated again
    gen = Generation([head], s, rng(7))
    fam = gen.families[0]
    m1, m2 = fam[1], fam[2]
    batch = gen.ask()
    assert batch == [m1, m2]  # the head keeps its evaluation
    gen.tell([ev(5.0), ev(0.5)])  # member 1 is best
    fam = gen.families[0]
    assert fam[0] is m1  # best became head
    # the old head went into member 1's slot and mimicked: g + λ (head − g)
    assert np.allclose(fam[1].genome, head.genome + 0.5 * (m1.genome - head.genome))
    assert np.allclose(fam[2].genome, m2.genome + 0.5 * (m1.genome - m2.genome))
    assert fam[1].evaluation is None and fam[2].evaluation is None
    assert gen.learned == [False]  # the head changed in round 1: that is not mimicking yet
    gen.tell([ev(0.1), ev(6.0)])  # round 2: a member that had mimicked becomes head
    assert gen.done and gen.learned == [True]
    assert gen.heads[0].fitness == 6.0


def test_no_learning_when_the_head_stays_best():
    s = EvolutionSettings(families=1, members=3, rounds=3)
    gen = Generation([ind(0.0, 9.0)], s, rng(8))
    while not gen.done:
        gen.tell([ev(1.0) for _ in gen.ask()])
    assert gen.learned == [False] and gen.heads[0].fitness == 9.0
    assert gen.stats()["learned_by_mimicking"] == 0.0


def test_unchanged_genomes_are_not_simulated_again():
    s = EvolutionSettings(families=2, members=4, rounds=3)
    heads = [ind(0.0, 1.0), ind(1.0)]  # the first is carried (evaluated), the second new
    gen = Generation(heads, s, rng(9))
    first = gen.ask()
    assert len(first) == 3 + 4  # family 0: three members; family 1: head and members
    n = 0
    while not gen.done:
        batch = gen.ask()
        assert all(i.evaluation is None for i in batch)
        n += len(batch)
        gen.tell([ev(float(k)) for k in range(len(batch))])
    # rounds 2 and 3 re-simulate only the mimicking members, never the head
    assert n == 7 + 2 * 2 * 3
    assert gen.stats()["evaluations"] == n


def test_stats_fractions():
    s = EvolutionSettings(families=2, members=2, rounds=1)
    gen = Generation([ind(0.0), ind(1.0)], s, rng(10))
    batch = gen.ask()
    gen.tell([ev(1, Outcome.DROPPED), ev(2, Outcome.REJECTED), ev(3, Outcome.COMPLETED), ev(4, Outcome.DROPPED)])
    st = gen.stats()
    assert len(batch) == 4
    assert st["dropped"] == 0.5 and st["rejected"] == 0.25 and st["best"] == 4.0
    assert st["mean"] == pytest.approx((2 + 4) / 2)


def test_a_generation_is_deterministic_for_a_seed():
    s = EvolutionSettings(families=3, members=3, rounds=2)

    def run(seed):
        gen = Generation([ind(k, None) for k in range(3)], s, rng(seed))
        while not gen.done:
            batch = gen.ask()
            gen.tell([ev(float(np.sum(i.genome))) for i in batch])
        return np.array([h.genome for h in gen.heads])

    assert np.array_equal(run(11), run(11))
    assert not np.array_equal(run(11), run(12))


# ---- human marks -------------------------------------------------------------------------
def test_favour_gives_the_most_tickets():
    heads = [ind(k, float(k)) for k in range(4)]
    marks = Marks()
    marks.apply("favour", heads[0])  # the worst by fitness
    pool = ranked_pool(heads, marks)
    assert pool[-1] is heads[0]  # top rank: most tickets
    s = EvolutionSettings(families=3000, carry_fraction=1.0, random_fraction=0.0)
    carried = [i for i in breed(heads, s, rng(12), marks) if i.origin == "carried"]
    share = np.mean([i.genome is heads[0].genome for i in carried])
    assert abs(share - 4 / 10) < 0.03


def test_human_elite_is_carried_unchanged():
    heads = [ind(k, float(k)) for k in range(10)]
    marks = Marks()
    marks.apply("elite", heads[2])
    nxt = breed(heads, EvolutionSettings(families=10), rng(13), marks)
    assert nxt[0].genome is heads[9].genome
    assert nxt[1].origin == "human-elite" and nxt[1].genome is heads[2].genome
    assert [i.origin for i in nxt].count("child") == 4  # the human elite took a child's place


def test_veto_is_never_parent_carried_or_elite():
    heads = [ind(k, float(k)) for k in range(5)]
    marks = Marks()
    marks.apply("veto", heads[4])  # the best
    s = EvolutionSettings(families=500, carry_fraction=0.5, random_fraction=0.0, dominance=1.0)
    nxt = breed(heads, s, rng(14), marks)
    assert nxt[0].genome is heads[3].genome  # the elite is the best non-vetoed head
    for i in nxt:
        assert not np.array_equal(i.genome, heads[4].genome)


def test_clear_removes_a_mark_and_a_new_mark_replaces_the_old():
    h = ind(0, 1.0)
    m = Marks()
    m.apply("favour", h)
    m.apply("veto", h)
    assert m.mark_of(h) == "veto" and not m.favour
    m.apply("clear", h)
    assert m.mark_of(h) is None and not m
    with pytest.raises(ValueError):
        m.apply("kiss", h)


def test_marks_on_an_earlier_individual_bring_it_into_the_pool():
    heads = [ind(k, float(k)) for k in range(3)]
    outsider = ind(42, 0.5)
    m = Marks()
    m.apply("elite", outsider)
    nxt = breed(heads, EvolutionSettings(families=5), rng(15), m)
    assert any(i.genome is outsider.genome and i.origin == "human-elite" for i in nxt)


def test_aesthetic_breeding_uses_only_the_picks():
    picks = [ind(0.0, 1.0), ind(10.0, 0.1)]
    s = EvolutionSettings(families=20, mutation=0.0001, random_fraction=0.0)
    nxt = breed_aesthetic(picks, s, rng(16))
    assert len(nxt) == 20
    assert nxt[0].genome is picks[0].genome and nxt[1].genome is picks[1].genome
    for c in nxt[2:]:
        # every gene near a parent's value: 0 or 10 (plus tiny mutation)
        assert np.all((np.abs(c.genome) < 0.01) | (np.abs(c.genome - 10) < 0.01))
        assert not any(np.array_equal(c.genome, p.genome) for p in picks)
    with pytest.raises(NoPicks):
        breed_aesthetic([], s, rng(16))


def test_plain_ga_has_the_family_models_budget():
    t = PRESETS["thesis"].evolution
    ga = t.plain_ga()
    assert ga.model == "ga" and ga.members == 1 and ga.rounds == 1
    assert ga.families == t.evaluation_budget == 100 * (10 + 2 * 9)


def test_ga_children_are_mutated():
    heads = [ind(0.0, 1.0), ind(0.0, 2.0)]
    ga = EvolutionSettings(model="ga", families=10, members=1, rounds=1, mutation=0.1, random_fraction=0.0)
    children = [i for i in breed(heads, ga, rng(17)) if i.origin == "child"]
    assert children and all(np.std(c.genome) > 0 for c in children)
