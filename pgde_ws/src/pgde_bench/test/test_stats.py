"""stats on small hand-made data, against answers computed here another way: the exact
Mann-Whitney p by enumerating every split of the pooled values (and, for the test stratified by task,
every combination of one split per task), the bootstrap interval against the exact bootstrap
distribution (every one of the 5^5 resamples), the area under hand-drawn curves."""

import itertools
import math

import numpy as np
import pytest

from pgde_bench import stats


def u_statistic(a, b):
    """Mann-Whitney U of a: pairs where a wins, ties counted half."""
    return sum((x > y) + 0.5 * (x == y) for x in a for y in b)


def split_u_values(a, b):
    """U of the first group for every way of splitting the pooled values into groups of len(a), len(b)."""
    pooled = list(a) + list(b)
    values = []
    for chosen in itertools.combinations(range(len(pooled)), len(a)):
        left = [pooled[i] for i in chosen]
        right = [pooled[i] for i in range(len(pooled)) if i not in chosen]
        values.append(u_statistic(left, right))
    return values


def enumerated_p(a, b):
    """P(U >= U_observed) over every way of splitting the pooled values into groups of len(a), len(b)."""
    splits, observed = split_u_values(a, b), u_statistic(a, b)
    return sum(u >= observed - 1e-12 for u in splits) / len(splits)


def enumerated_stratified_p(pairs):
    """P(sum of U >= the observed sum) over every combination of one split per stratum."""
    observed = sum(u_statistic(a, b) for a, b in pairs)
    sums = [sum(us) for us in itertools.product(*(split_u_values(a, b) for a, b in pairs))]
    return sum(s >= observed - 1e-12 for s in sums) / len(sums)


def test_fully_separated_five_vs_five_is_one_in_252():
    a, b = [6.0, 7.0, 8.0, 9.0, 10.0], [1.0, 2.0, 3.0, 4.0, 5.0]
    assert stats.greater_p_value(a, b) == pytest.approx(1 / 252)
    assert stats.greater_p_value(b, a) == pytest.approx(1.0)  # one-sided: the other way is no evidence


@pytest.mark.parametrize('a, b', [
    ([6.0, 7.0, 8.0, 9.0, 4.5], [5.0, 1.0, 2.0, 3.0, 4.0]),   # one swap: U = 24
    ([2.0, 4.0, 6.0, 8.0, 10.0], [1.0, 3.0, 5.0, 7.0, 9.0]),  # interleaved: U = 15
    ([3.0, 3.0, 5.0, 6.0, 7.0], [1.0, 2.0, 3.0, 3.0, 4.0]),   # ties across the groups (a shared initial best)
    ([2.0, 2.0, 2.0, 2.0, 2.0], [2.0, 2.0, 2.0, 2.0, 2.0]),   # all tied: no evidence at all
    ([1.0, 5.0, 9.0], [2.0, 3.0, 4.0]),                       # 3 vs 3
])
def test_exact_p_matches_enumeration_of_every_split(a, b):
    assert stats.greater_p_value(a, b) == pytest.approx(enumerated_p(a, b))


def test_one_swap_by_hand():
    # U = 24 of 25: only the fully separated split (U = 25) and this one reach it: 2 of 252.
    assert stats.greater_p_value([6, 7, 8, 9, 4.5], [5, 1, 2, 3, 4]) == pytest.approx(2 / 252)


def test_bad_samples_are_refused():
    with pytest.raises(ValueError, match='two or more values on each side'):
        stats.greater_p_value([1.0], [0.0, 2.0])
    with pytest.raises(ValueError, match='finite'):
        stats.greater_p_value([1.0, math.nan], [0.0, 1.0])


def exact_bootstrap_quantiles(values, confidence=0.95):
    means = np.array([np.mean(r) for r in itertools.product(values, repeat=len(values))])
    tail = (1 - confidence) / 2
    return np.quantile(means, tail), np.quantile(means, 1 - tail)


def test_bootstrap_interval_is_close_to_the_exact_bootstrap_distribution():
    values = [1.0, 2.13, 2.5, 4.07, 7.31]
    low, high = stats.bootstrap_interval(values)
    exact_low, exact_high = exact_bootstrap_quantiles(values)
    spread = max(values) - min(values)
    assert abs(low - exact_low) < 0.03 * spread and abs(high - exact_high) < 0.03 * spread
    assert low < np.mean(values) < high
    assert stats.bootstrap_interval(values) == (low, high)  # seeded: the same interval every time
    # The seed is used: on a sample whose resampled means are not on a coarse grid it moves the interval.
    many = list(np.random.default_rng(3).normal(size=12))
    assert stats.bootstrap_interval(many, seed=1) != stats.bootstrap_interval(many)


def test_bootstrap_interval_of_equal_values_and_of_one_value():
    assert stats.bootstrap_interval([3.0] * 5) == (3.0, 3.0)
    assert all(math.isnan(x) for x in stats.bootstrap_interval([3.0]))


def test_area_under_best_so_far_curve():
    assert stats.area_under_curve([1.0, 1.0, 3.0, 3.0], 4) == pytest.approx(2.0)
    # the curve after the budget is not counted
    assert stats.area_under_curve([1.0, 1.0, 3.0, 3.0, 9.0], 4) == pytest.approx(2.0)
    # failures before the first success count as the first success: (2 + 2 + 2 + 4) / 4
    assert stats.area_under_curve([math.nan, 2.0, 2.0, 4.0], 4) == pytest.approx(2.5)
    assert math.isnan(stats.area_under_curve([1.0, 2.0], 4))  # an unfinished run
    assert math.isnan(stats.area_under_curve([math.nan] * 4, 4))
    with pytest.raises(ValueError, match='budget'):
        stats.area_under_curve([1.0], 0)


def test_verdicts():
    separated = stats.compare([6, 7, 8, 9, 10], [1, 2, 3, 4, 5])
    assert separated.verdict == stats.HOLDS and separated.difference == pytest.approx(5.0)
    # 3 vs 3 fully separated: p = 1/20 = 0.05, not below 0.05
    three = stats.compare([4, 5, 6], [1, 2, 3])
    assert three.p_value == pytest.approx(0.05) and three.verdict == stats.HOLDS_NOT_SIGNIFICANT
    assert stats.compare([1, 2, 3, 4, 5], [6, 7, 8, 9, 10]).verdict == stats.DOES_NOT_HOLD
    tied = stats.compare([2, 2, 2], [2, 2, 2])  # equal means: the ordering (>=) holds, with no evidence
    assert tied.verdict == stats.HOLDS_NOT_SIGNIFICANT and tied.p_value == pytest.approx(1.0)
    one_seed = stats.compare([3.0], [3.0])  # a bench of one seed: the means, and no test
    assert one_seed.verdict == stats.HOLDS_NOT_SIGNIFICANT and math.isnan(one_seed.p_value)
    assert stats.compare([1.0], [3.0, 4.0]).verdict == stats.DOES_NOT_HOLD


def test_summary_of_seeds():
    s = stats.Summary.of([1.0, 2.0, 3.0])
    assert s.values == (1.0, 2.0, 3.0) and s.mean == pytest.approx(2.0) and s.std == pytest.approx(1.0)
    assert 1.0 <= s.low < 2.0 < s.high <= 3.0


SAMPLES = [
    ([6.0, 7.0, 8.0, 9.0, 4.5], [5.0, 1.0, 2.0, 3.0, 4.0]),
    ([2.0, 4.0, 6.0, 8.0, 10.0], [1.0, 3.0, 5.0, 7.0, 9.0]),
    ([3.0, 3.0, 5.0, 6.0, 7.0], [1.0, 2.0, 3.0, 3.0, 4.0]),
    ([1.0, 5.0, 9.0], [2.0, 3.0, 4.0]),
]


@pytest.mark.parametrize('a, b', SAMPLES)
def test_stratified_p_of_one_task_is_the_task_p(a, b):
    assert stats.stratified_greater_p_value([(a, b)]) == pytest.approx(stats.greater_p_value(a, b))


@pytest.mark.parametrize('pairs', [
    [([1.0, 5.0, 9.0], [2.0, 3.0, 4.0]), ([0.2, 0.1, 0.4], [0.3, 0.0, -1.0])],             # two tasks, other scales
    [([3.0, 3.0, 5.0], [1.0, 3.0, 3.0]), ([2.0, 2.0, 2.0], [2.0, 2.0, 2.0]),                # ties
     ([4.0, 1.0, 6.0], [5.0, 2.0, 3.0])],
    [([9.0, 8.0, 1.0], [2.0, 3.0, 4.0]), ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])],              # one task each way
    [([6.0, 7.0, 8.0, 9.0, 4.5], [5.0, 1.0, 2.0, 3.0, 4.0]), ([1.0, 5.0, 9.0], [2.0, 3.0, 4.0])],  # 5 vs 5 and 3 vs 3
])
def test_stratified_p_matches_enumeration_of_every_combination_of_splits(pairs):
    assert stats.stratified_greater_p_value(pairs) == pytest.approx(enumerated_stratified_p(pairs))


def test_stratified_p_by_hand():
    # two tasks, each 3 vs 3 fully separated: only one combination of the 20 x 20 splits reaches U = 9 + 9
    separated = ([4.0, 5.0, 6.0], [1.0, 2.0, 3.0])
    assert stats.stratified_greater_p_value([separated, separated]) == pytest.approx(1 / 400)
    # three such tasks: 1/8000, below 0.05 where no single 3 vs 3 task can be
    pooled = stats.compare_over_tasks([separated] * 3)
    assert pooled.p_value == pytest.approx(1 / 8000) and pooled.verdict == stats.HOLDS
    assert pooled.tasks == 3 and pooled.tasks_ahead == 3 and pooled.u_excess == pytest.approx(3 * 4.5)


def test_pooled_verdicts():
    ahead, behind = ([4.0, 5.0, 6.0], [1.0, 2.0, 3.0]), ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    mixed = stats.compare_over_tasks([ahead, ahead, behind])   # U: 9 + 9 + 0 against 13.5 expected
    assert mixed.verdict == stats.HOLDS_NOT_SIGNIFICANT and mixed.tasks_ahead == 2
    assert mixed.u_excess == pytest.approx(4.5) and mixed.p_value > stats.SIGNIFICANCE
    worse = stats.compare_over_tasks([ahead, behind, behind])
    assert worse.verdict == stats.DOES_NOT_HOLD and worse.u_excess == pytest.approx(-4.5)


def test_stratified_test_refuses_what_it_cannot_enumerate_or_test():
    with pytest.raises(ValueError, match='at least one stratum'):
        stats.stratified_greater_p_value([])
    with pytest.raises(ValueError, match='two or more values on each side'):
        stats.stratified_greater_p_value([([1.0, 2.0], [0.0, 1.0]), ([1.0], [0.0, 2.0])])
    many = (list(range(11)), list(range(11, 22)))   # 11 vs 11: 705,432 splits
    with pytest.raises(ValueError, match='splits'):
        stats.stratified_greater_p_value([many])


def test_spearman_and_ranks_against_hand_values():
    assert stats.spearman([1, 2, 3, 4], [1, 2, 4, 3]) == pytest.approx(0.8)      # 1 - 6*2/(4*15)
    assert stats.spearman([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)
    np.testing.assert_allclose(stats.ranks([5.0, 1.0, 5.0, 2.0]), [2.5, 0.0, 2.5, 1.0])
    assert math.isnan(stats.spearman([1, 1, 1], [1, 2, 3]))
