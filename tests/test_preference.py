"""The taste model: Bradley–Terry on standardised style measures, standing preferences, the blend."""

import numpy as np
import pytest

from evolution.strategies.preference import (STYLE_KEYS, Taste, blended_scores, fit_bradley_terry, informative_pair,
                                             rank_fraction, standardise, style_matrix)

K = len(STYLE_KEYS)


def cosine(a, b):
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


def test_it_learns_a_hidden_taste_from_simulated_answers():
    rng = np.random.default_rng(1)
    hidden = np.zeros(K)
    hidden[STYLE_KEYS.index("knee_flexion_deg")] = 2.0
    hidden[STYLE_KEYS.index("arm_hang_deg")] = -1.0
    taste = Taste()
    for _ in range(40):  # 40 answers, each from the hidden Bradley–Terry model (with its noise)
        a, b = rng.standard_normal(K), rng.standard_normal(K)
        p = 1.0 / (1.0 + np.exp(-(hidden @ (a - b))))
        taste.compare(a, b) if rng.random() < p else taste.compare(b, a)
    beta = taste.beta()
    assert cosine(beta, hidden) > 0.9
    # and it ranks a fresh population the way the hidden taste does
    z = rng.standard_normal((16, K))
    agree = np.corrcoef(z @ beta, z @ hidden)[0, 1]
    assert agree > 0.9


def test_a_favour_points_the_model_at_the_favoured_individuals_style():
    rng = np.random.default_rng(2)
    raw = rng.standard_normal((16, K))
    raw[5, STYLE_KEYS.index("stride_m")] = 4.0  # the favoured one stands out by its stride
    eligible = np.ones(16, bool)
    z = standardise(raw, eligible)
    taste = Taste()
    taste.favour(z, 5, eligible)
    beta = taste.beta()
    assert int(np.argmax(beta)) == STYLE_KEYS.index("stride_m")
    assert int(np.argmax(z @ beta)) == 5


def test_no_answers_no_preference_and_ties_pull_towards_zero():
    assert not np.any(Taste().beta())
    assert not Taste()
    d = np.eye(K)[0]
    one = fit_bradley_terry(d[None, :], np.ones(1))
    assert one[0] > 0 and np.allclose(one[1:], 0)
    t = Taste()
    t.compare(d, np.zeros(K))
    t.compare(d, np.zeros(K), same=True)
    assert 0 < t.beta()[0] < one[0]


def test_a_standing_preference_adds_its_direction_until_cleared():
    z = np.zeros(K)
    z[STYLE_KEYS.index("heading_deg")] = 3.0
    more, less = Taste(), Taste()
    more.stand("4-3", z, +1)
    less.stand("4-3", z, -1)
    h = STYLE_KEYS.index("heading_deg")
    assert more.beta()[h] > 0 > less.beta()[h]
    assert np.allclose(more.beta(), -less.beta())
    again = Taste.from_dict(more.to_dict())  # the checkpoint's form
    assert np.array_equal(again.beta(), more.beta())
    assert again.unstand("4-3") and not again and not again.unstand("4-3")


def test_a_standing_preference_follows_what_sets_the_head_apart():
    """*More like this* on a head that stands out in its arms (−2.5 and +2 SD) and is ordinary
    elsewhere (|z| < 1) steers the arms only; a head ordinary in every measure, its whole style."""
    hang, swing = STYLE_KEYS.index("arm_hang_deg"), STYLE_KEYS.index("arm_swing_deg")
    z = np.full(K, 0.8) * np.where(np.arange(K) % 2, 1, -1)
    z[hang], z[swing] = -2.5, 2.0
    t = Taste()
    t.stand("2-5", z, +1)
    d = t.directions["2-5"]
    assert np.count_nonzero(d) == 2 and d[hang] < 0 < d[swing] and np.linalg.norm(d) == pytest.approx(1.0)
    assert -d[hang] / d[swing] == pytest.approx(1.5 / 1.0)  # each beyond 1 SD by this much
    plain = Taste()
    plain.stand("2-6", np.full(K, 0.5), -1)
    assert np.allclose(plain.directions["2-6"], -np.full(K, 0.5) / np.linalg.norm(np.full(K, 0.5)))


def test_standardise_per_generation_ignores_missing_and_ineligible():
    raw = style_matrix([{"knee_flexion_deg": 10.0}, {"knee_flexion_deg": 20.0}, None,
                        {"knee_flexion_deg": 1000.0}])
    eligible = np.array([True, True, True, False])
    z = standardise(raw, eligible)
    k = STYLE_KEYS.index("knee_flexion_deg")
    assert z[0, k] == pytest.approx(-1.0) and z[1, k] == pytest.approx(1.0)
    assert z[2, k] == 0.0  # no style: the generation's mean
    assert np.all(z[:, STYLE_KEYS.index("stride_m")] == 0.0)  # measured nowhere


def test_the_blend_goes_from_fitness_alone_to_the_model_alone():
    fitness = np.array([5.0, 4.0, 3.0, 2.0])
    utility = np.array([0.0, 1.0, 2.0, 3.0])
    eligible = np.array([True, True, True, False])
    f_only = blended_scores(fitness, utility, eligible, 0.0)
    m_only = blended_scores(fitness, utility, eligible, 1.0)
    assert list(np.argsort(-f_only)) == [0, 1, 2, 3]
    assert list(np.argsort(-m_only)) == [2, 1, 0, 3]  # the one that fell is last whatever its style
    half = blended_scores(fitness, utility, eligible, 0.5)
    assert half[3] == min(half)
    assert np.allclose(rank_fraction(np.array([3.0, 1.0, 2.0]), np.zeros(3)), [1.0, 0.0, 0.5])


def test_pairs_are_informative():
    rng = np.random.default_rng(3)
    z = rng.standard_normal((8, K))
    fitness = np.arange(8, 0, -1).astype(float)
    eligible = np.ones(8, bool)
    a, b = informative_pair(z, fitness, eligible, np.zeros(K))
    pool = range(4)  # the fitter half
    dists = {(i, j): np.linalg.norm(z[i] - z[j]) for i in pool for j in pool if i < j}
    assert (a, b) == max(dists, key=dists.get)  # no answer yet: the most different pair
    beta = rng.standard_normal(K)
    a, b = informative_pair(z, fitness, eligible, beta)
    u = z @ beta
    ratio = {(i, j): abs(u[i] - u[j]) / np.linalg.norm(z[i] - z[j]) for (i, j) in dists}
    assert (a, b) == min(ratio, key=ratio.get)
    assert informative_pair(z[:1], fitness[:1], eligible[:1], beta) is None


def test_the_pull_points_the_search_along_the_genes_that_make_the_taste():
    """A hidden link: knee flexion is gene 3 (spread 0.06) plus noise, arm hang gene 40
    (spread 0.45); a person who likes bent knees pulls the centre along gene 3, one who likes
    hanging arms along −gene 40, each w·PULL of the gene's spread; fallen heads and no taste do
    not pull."""
    from evolution.evaluation.fitness import Outcome
    from evolution.individual import Evaluation, Individual
    from evolution.strategies.preference import PULL, taste_pull
    from sim.measure import Style

    rng = np.random.default_rng(4)
    stds = np.full(91, 0.1)
    stds[3], stds[40] = 0.06, 0.45
    knees, hang = STYLE_KEYS.index("knee_flexion_deg"), STYLE_KEYS.index("arm_hang_deg")

    def generation(n=16):
        out = []
        for i in range(n):
            x = rng.standard_normal(91) * stds
            s = dict.fromkeys(STYLE_KEYS, 0.0) | {"knee_flexion_deg": 5 + 100 * x[3] + rng.normal(0, 1),
                                                  "arm_hang_deg": 60 + 40 * x[40] + rng.normal(0, 3)}
            s = {k: v + (rng.normal() if k not in ("knee_flexion_deg", "arm_hang_deg") else 0) for k, v in s.items()}
            outcome = Outcome.COMPLETED if i % 4 else Outcome.DROPPED
            out.append(Individual(x, Evaluation(1.0, outcome, 100, 0.1, style=Style(**s))))
        return out

    groups = [generation() for _ in range(3)]
    for key, gene, sign in ((knees, 3, +1), (hang, 40, -1)):
        taste = Taste()
        taste.stand("0-1", np.eye(K)[key], sign)
        pull = taste_pull(groups, taste, 0.5)
        # in the search's own spread: the gene's step is most of w·PULL of its spread (0.06 or 0.45;
        # the rest of the step goes to genes that chance correlates with the taste)
        assert 0.5 < sign * pull[gene] / (0.5 * PULL * stds[gene]) < 1.2, (gene, pull[gene])
        assert sign * pull[gene] > 0.8 * np.linalg.norm(pull), (gene, pull[gene], np.linalg.norm(pull))
    assert taste_pull(groups, Taste(), 0.5) is None
    assert taste_pull(groups, taste, 0.0) is None
    fallen = [[Individual(i.genome, Evaluation(1.0, Outcome.DROPPED, 100, 0.1, style=i.evaluation.style)) for i in g]
              for g in groups]
    assert taste_pull(fallen, taste, 0.5) is None
    assert taste_pull([fallen[0]] + groups[1:], taste, 0.5) is None  # the newest generation stopped standing
    from evolution.strategies.preference import KEEP
    worse = [Individual(i.genome, Evaluation(KEEP * 0.9, i.evaluation.outcome, 100, 0.1, style=i.evaluation.style))
             for i in groups[0]]
    assert taste_pull([worse] + groups[1:], taste, 0.5) is None  # the taste cost the walk: the search first
    assert taste_pull([worse], taste, 0.5) is not None  # measured against the recent generations only


def test_a_pull_against_the_fitness_is_shortened_by_one_minus_the_weight():
    """Bent knees (gene 3) make the walk worse (fitness falls with gene 3): at weight 0.5 the
    pull along gene 3 is half as long, at weight 1 full; a taste along a gene the fitness does
    not care about (gene 40) keeps its whole length."""
    from evolution.evaluation.fitness import Outcome
    from evolution.individual import Evaluation, Individual
    from evolution.strategies.preference import PULL, taste_pull
    from sim.measure import Style

    rng = np.random.default_rng(5)
    knees, hang = STYLE_KEYS.index("knee_flexion_deg"), STYLE_KEYS.index("arm_hang_deg")

    def generation(n=24):
        out = []
        for _ in range(n):
            x = rng.standard_normal(20) * 0.1
            s = dict.fromkeys(STYLE_KEYS, 0.0) | {"knee_flexion_deg": 100 * x[3], "arm_hang_deg": 60 + 40 * x[14]}
            out.append(Individual(x, Evaluation(5.0 - 30 * x[3] + rng.normal(0, 0.1), Outcome.COMPLETED, 100, 0.1,
                                                style=Style(**s))))
        return out

    groups = [generation() for _ in range(3)]
    for key, gene, sign, weight, length in ((knees, 3, 1, 0.5, 0.25), (knees, 3, 1, 1.0, 1.0), (hang, 14, -1, 0.5, 0.5)):
        taste = Taste()
        taste.stand("0-1", np.eye(K)[key], sign)
        pull = taste_pull(groups, taste, weight)
        assert sign * pull[gene] > 0.9 * np.linalg.norm(pull)
        # every gene spreads 0.1: the step is length · PULL spreads of 0.1
        assert np.linalg.norm(pull) == pytest.approx(length * PULL * 0.1, rel=0.15), (key, weight, np.linalg.norm(pull))
