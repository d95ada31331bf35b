"""The fitness function and its early-outs, pinned with hand-made cases (§7.1.4, docs/design.md §5)."""

import math

import pytest

from evolution.evaluation.fitness import FitnessMonitor, FitnessRule, Outcome


def feed(monitor: FitnessMonitor, heights, distances=None, blown=None):
    """Feed per-step heights (and distances) until the monitor stops; returns steps fed."""
    distances = distances or [0.0] * len(heights)
    for k, (h, d) in enumerate(zip(heights, distances), start=1):
        if monitor.observe(k, h, d, bool(blown and k in blown)):
            return k
    return len(heights)


def test_increment_is_min_height_squared_times_distance_term():
    r = FitnessRule()
    assert r.increment(1.0, 0.0) == pytest.approx(0.01)
    assert r.increment(0.9, 10.0) == pytest.approx(0.81 * (0.001 * 10 + 0.01))
    assert r.increment(0.9, -5.0) == pytest.approx(0.81 * 0.01)  # d = max(0, ·)


def test_running_minimum_height_is_used():
    m = FitnessMonitor(10)
    feed(m, [1.0, 0.8, 0.95, 1.0], [0, 0, 0, 0])
    # h = min(h_prior, h): 1.0, 0.8, 0.8, 0.8
    assert m.fitness == pytest.approx(0.01 * (1.0 + 3 * 0.64))
    assert m.h_min == 0.8


def test_standing_still_for_the_whole_episode_completes():
    m = FitnessMonitor(500)
    n = feed(m, [1.0] * 500)
    assert n == 500 and m.outcome == Outcome.COMPLETED
    assert m.fitness == pytest.approx(5.0)


def test_dropped_below_75_percent_stops_and_keeps_fitness_so_far():
    m = FitnessMonitor(500)
    n = feed(m, [1.0] * 30 + [0.74] + [1.0] * 10)
    assert n == 31 and m.outcome == Outcome.DROPPED
    assert m.fitness == pytest.approx(30 * 0.01)  # the dropping step adds nothing


def test_exactly_75_percent_is_not_dropped():
    m = FitnessMonitor(10)
    feed(m, [0.75] * 10)
    assert m.outcome == Outcome.COMPLETED


def test_no_comparative_early_out_without_previous_generation():
    m = FitnessMonitor(100, prev_best=None)
    feed(m, [0.8] * 100)
    assert m.outcome == Outcome.COMPLETED


def test_comparative_early_out_starts_at_40_percent_and_scales():
    # prev best 5.0 over 100 steps; standing at h = 0.8 gives 0.0064 per step.
    # At step k the limit is 0.4 * 5.0 * k/100 = 0.02 k  >  0.0064 k: fails at the first check, step 40.
    m = FitnessMonitor(100, prev_best=5.0)
    n = feed(m, [0.8] * 100)
    assert n == 40
    assert m.outcome == Outcome.REJECTED
    assert m.fitness == pytest.approx(40 * 0.0064 * 100 / 40)  # scaled to the full episode


def test_early_out_before_70_percent_is_rejected_after_is_stopped_late():
    # fitness per step 0.01 (h = 1, d = 0) for the first 60 steps, then 0.0 is impossible (h >= .75),
    # so use distances: prev_best chosen so the test fails between 40 % and 70 % or after.
    rule = FitnessRule()
    # Case 1: fail at step 50 (< 70): standing gives 0.01 k; limit 0.4 * P * k / 100 > 0.01 k iff P > 2.5.
    m = FitnessMonitor(100, prev_best=2.6, rule=rule)
    n = feed(m, [1.0] * 100)
    assert n == 40 and m.outcome == Outcome.REJECTED
    # Case 2: a body that stands tall until 75 % of the episode and then only crouches at 0.76:
    # fitness 0.01 k up to 75, then + 0.0058 per step; with P = 2.45 the limit 0.0098 k stays below
    # until 0.75 k0 + ... => fails after 70 %.
    m = FitnessMonitor(100, prev_best=2.45, rule=rule)
    n = feed(m, [1.0] * 75 + [0.76] * 25)
    assert n > 70 and m.outcome == Outcome.STOPPED_LATE
    expected = (75 * 0.01 + (n - 75) * 0.76**2 * 0.01) * 100 / n
    assert m.fitness == pytest.approx(expected)


def test_reject_threshold_is_exactly_70_percent_of_steps():
    m = FitnessMonitor(500, prev_best=1.0)
    assert m.early_from_step == 200 and m.reject_before_step == 350


def test_blow_up_is_failed_with_zero_fitness():
    m = FitnessMonitor(100)
    assert feed(m, [1.0] * 50, blown={20}) == 20  # the monitor itself stops at the blow-up
    assert (m.fitness, m.outcome, m.steps) == (0.0, Outcome.FAILED, 20)  # the 19 good steps are forfeit
    assert m.finish(m.steps, False) == (0.0, Outcome.FAILED)  # whatever the caller then says
    healthy = FitnessMonitor(100)
    feed(healthy, [1.0] * 20)
    assert healthy.fitness > 0 and healthy.outcome is None


def test_distance_term_rewards_forward_motion():
    still = FitnessMonitor(10)
    feed(still, [1.0] * 10, [0.0] * 10)
    moving = FitnessMonitor(10)
    feed(moving, [1.0] * 10, [float(k) for k in range(10)])
    assert moving.fitness == pytest.approx(still.fitness + sum(0.001 * k for k in range(10)))
    assert math.isfinite(moving.fitness)
