"""Statistics of a bench over seeds (scipy.stats): bootstrap intervals, one-sided Mann-Whitney U, the
area under the best-so-far curve, and the ordering verdicts of the report (tables).

- ``bootstrap_interval``: percentile bootstrap of the mean, ``BOOTSTRAP_RESAMPLES`` resamples from a
  generator seeded with ``BOOTSTRAP_SEED``, so a report is the same every time it is drawn.
- ``greater_p_value``: one-sided Mann-Whitney U test, H1 "a tends to be larger than b", with the
  exact null distribution of U.  Without ties that is scipy's ``method='exact'``; with ties (two
  methods whose runs never improved on their seeds' shared initial population tie exactly) it is
  the exact permutation distribution of U over every split of the pooled values, which
  ``method='exact'`` does not give (it makes no correction for ties).
- ``stratified_greater_p_value``: the same test over several tasks at once, stratified by task: the
  statistic is the sum over tasks of each task's U, and its null distribution is that of independent
  splits within every task (each task's exact split distribution, convolved), so fitness scales that
  differ between tasks do not matter.
- ``area_under_curve``: the mean of the best-so-far fitness over the budget's evaluations.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections import Counter
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats

BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95
SIGNIFICANCE = 0.05   # p below this: "significant"
MAX_SPLITS = 200_000  # per task, for the stratified test's enumeration (10 vs 10 is 184,756)

HOLDS = 'holds'
HOLDS_NOT_SIGNIFICANT = 'holds, not significant'
DOES_NOT_HOLD = 'does not hold'


def mean_std(values: Sequence[float]):
    """(mean, std with ddof=1); std is 0 for one value."""
    v = np.asarray(values, dtype=float)
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def bootstrap_interval(values: Sequence[float], resamples: int = BOOTSTRAP_RESAMPLES,
                       seed: int = BOOTSTRAP_SEED, confidence: float = CONFIDENCE):
    """Percentile bootstrap interval (low, high) of the mean; (nan, nan) for fewer than two values."""
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return math.nan, math.nan
    result = stats.bootstrap((v,), np.mean, n_resamples=resamples, confidence_level=confidence,
                             method='percentile', rng=np.random.default_rng(seed))
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def _checked_samples(a: Sequence[float], b: Sequence[float]):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size < 2 or b.size < 2:  # (one seed a side: p is at least 1/2, it could tell nothing)
        raise ValueError(f'a Mann-Whitney test needs two or more values on each side, got {a.size} and {b.size}')
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError('a Mann-Whitney test needs finite values')
    return a, b


def greater_p_value(a: Sequence[float], b: Sequence[float]) -> float:
    """Exact one-sided Mann-Whitney U p-value of H1 "a is stochastically greater than b"."""
    a, b = _checked_samples(a, b)
    pooled = np.concatenate([a, b])
    tied = np.unique(pooled).size < pooled.size
    method = stats.PermutationMethod(n_resamples=np.inf) if tied else 'exact'  # inf: every split, exactly
    return float(stats.mannwhitneyu(a, b, alternative='greater', method=method).pvalue)


def _doubled_u(a: np.ndarray, b: np.ndarray) -> int:
    """2 U of a (pairs where a is larger, ties counting half), doubled so that it is an integer."""
    diff = a[:, None] - b[None, :]
    return int(2 * np.count_nonzero(diff > 0) + np.count_nonzero(diff == 0))


def can_stratify(pairs: Sequence[tuple]) -> bool:
    """Whether every stratum is small enough for ``stratified_greater_p_value`` to enumerate its splits."""
    return all(math.comb(len(a) + len(b), len(a)) <= MAX_SPLITS for a, b in pairs)


def _split_distribution(a: np.ndarray, b: np.ndarray) -> tuple:
    """((2U, number of splits), ...) over every way of splitting the pooled values into groups of len(a),
    len(b).  It depends only on the pooled values' ranks (ties as their mean rank), so it is enumerated once
    per rank pattern: a bench's tasks, links and metrics with the same seeds and no ties share one."""
    if not can_stratify([(a, b)]):
        raise ValueError(f'{a.size} vs {b.size} values have {math.comb(a.size + b.size, a.size):,} splits, more '
                         f'than the {MAX_SPLITS:,} the stratified test enumerates')
    doubled_ranks = tuple(sorted(int(round(r)) for r in 2 * stats.rankdata(np.concatenate([a, b]))))
    return _rank_split_distribution(doubled_ranks, a.size)


@functools.lru_cache(maxsize=None)
def _rank_split_distribution(doubled_ranks: tuple, n_a: int) -> tuple:
    """2U of the first group is twice its rank sum less n_a (n_a + 1), over every choice of its n_a ranks."""
    counts = Counter(sum(chosen) - n_a * (n_a + 1) for chosen in itertools.combinations(doubled_ranks, n_a))
    return tuple(sorted(counts.items()))


def _stratified_test(pairs: Sequence[tuple]) -> tuple:
    """(the observed sum over strata of 2U, its exact one-sided p): see ``stratified_greater_p_value``."""
    if not pairs:
        raise ValueError('a stratified test needs at least one stratum')
    observed, null = 0, Counter({0: 1})
    for a, b in pairs:
        a, b = _checked_samples(a, b)
        observed += _doubled_u(a, b)
        stratum = _split_distribution(a, b)
        total = Counter()
        for u, n in null.items():
            for v, m in stratum:
                total[u + v] += n * m
        null = total
    return observed, sum(n for u, n in null.items() if u >= observed) / sum(null.values())


def stratified_greater_p_value(pairs: Sequence[tuple]) -> float:
    """Exact one-sided p of H1 "a tends to be larger than b" over several strata (tasks), each a pair
    (a's values, b's values): P(sum of U >= the observed sum) when, within every stratum independently,
    each split of its pooled values is equally likely.  One stratum gives ``greater_p_value``'s p."""
    return _stratified_test(pairs)[1]


def area_under_curve(curve: Sequence[float], budget: int) -> float:
    """Mean best-so-far fitness over evaluations 1..budget: the area under the step curve / budget.

    ``curve`` is the best-so-far fitness after each evaluation (NaN before the first successful
    one).  Those leading NaNs count as the first successful fitness: in a bench they are failures
    inside the initial population, which every method of a seed shares, so they shift every
    method's area alike.  NaN when the curve has no successful evaluation or is shorter than the budget.
    """
    if budget < 1:
        raise ValueError(f'budget must be at least 1, got {budget}')
    c = np.asarray(curve, dtype=float)[:budget]
    finite = np.flatnonzero(np.isfinite(c))
    if c.size < budget or finite.size == 0:
        return math.nan
    c = c.copy()
    c[:finite[0]] = c[finite[0]]
    return float(c.mean())


@dataclass(frozen=True)
class Summary:
    """One method on one task over its seeds."""
    values: tuple          # per seed, seeds ascending
    mean: float
    std: float
    low: float             # bootstrap interval of the mean
    high: float

    @classmethod
    def of(cls, values: Sequence[float]) -> 'Summary':
        mean, std = mean_std(values)
        low, high = bootstrap_interval(values)
        return cls(tuple(float(x) for x in values), mean, std, low, high)


@dataclass(frozen=True)
class Comparison:
    """Is method a at least as good as method b (mean), and is a > b significant (one-sided U test)?"""
    difference: float      # mean(a) - mean(b)
    p_value: float
    verdict: str           # HOLDS, HOLDS_NOT_SIGNIFICANT or DOES_NOT_HOLD


def compare(a: Sequence[float], b: Sequence[float]) -> Comparison:
    """"holds" = mean(a) >= mean(b) with p < SIGNIFICANCE; "holds, not significant" = the means in
    that order, p >= SIGNIFICANCE or no p (NaN: a side with one value); "does not hold" = mean(a) < mean(b)."""
    difference = mean_std(a)[0] - mean_std(b)[0]
    p = greater_p_value(a, b) if min(len(a), len(b)) >= 2 else math.nan
    if difference < 0:
        verdict = DOES_NOT_HOLD
    else:
        verdict = HOLDS if p < SIGNIFICANCE else HOLDS_NOT_SIGNIFICANT
    return Comparison(difference, p, verdict)


@dataclass(frozen=True)
class PooledComparison:
    """Is method a ahead of method b over several tasks (the stratified U test)?"""
    tasks: int
    tasks_ahead: int       # tasks where mean(a) >= mean(b)
    u_excess: float        # sum over tasks of U - len(a) len(b) / 2 (its value when neither tends to be larger)
    p_value: float
    verdict: str


def compare_over_tasks(pairs: Sequence[tuple]) -> PooledComparison:
    """``pairs``: (a's values, b's values) per task.  "holds" = a's runs are the larger ones more often
    than not (u_excess >= 0) with stratified p < SIGNIFICANCE; "holds, not significant" = u_excess >= 0;
    "does not hold" = u_excess < 0.  Fitness scales differ between tasks, so the direction is read from
    U, not from a difference of means."""
    doubled_u, p = _stratified_test(pairs)
    u_excess = (doubled_u - sum(len(a) * len(b) for a, b in pairs)) / 2
    if u_excess < 0:
        verdict = DOES_NOT_HOLD
    else:
        verdict = HOLDS if p < SIGNIFICANCE else HOLDS_NOT_SIGNIFICANT
    ahead = sum(mean_std(a)[0] >= mean_std(b)[0] for a, b in pairs)
    return PooledComparison(len(pairs), ahead, u_excess, p, verdict)


def ranks(x: np.ndarray) -> np.ndarray:
    """Ranks 0..n-1, ties sharing their mean rank (as Spearman's rho needs)."""
    x = np.asarray(x, dtype=float)
    order = np.argsort(x, kind='mergesort')
    r = np.empty(len(x))
    r[order] = np.arange(len(x))
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    sums = np.bincount(inverse, weights=r)
    return (sums / counts)[inverse]


def spearman(a, b) -> float:
    """Spearman's rank correlation; nan when either side is constant."""
    ra, rb = ranks(a), ranks(b)
    if ra.std() == 0 or rb.std() == 0:
        return float('nan')
    return float(np.corrcoef(ra, rb)[0, 1])
