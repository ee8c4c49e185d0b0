"""Statistics of a bench over seeds (scipy.stats): bootstrap intervals, one-sided Mann-Whitney U, the
area under the best-so-far curve, and the ordering verdicts of the report (bench_report).

- ``bootstrap_interval``: percentile bootstrap of the mean, ``BOOTSTRAP_RESAMPLES`` resamples from a
  generator seeded with ``BOOTSTRAP_SEED``, so a report is the same every time it is drawn.
- ``greater_p_value``: one-sided Mann-Whitney U test, H1 "a tends to be larger than b", with the
  exact null distribution of U.  Without ties that is scipy's ``method='exact'``; with ties (two
  methods whose runs never improved on their seeds' shared initial population tie exactly) it is
  the exact permutation distribution of U over every split of the pooled values, which
  ``method='exact'`` does not give (it makes no correction for ties).
- ``area_under_curve``: the mean of the best-so-far fitness over the budget's evaluations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats

BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95
SIGNIFICANCE = 0.05   # p below this: "significant"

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


def greater_p_value(a: Sequence[float], b: Sequence[float]) -> float:
    """Exact one-sided Mann-Whitney U p-value of H1 "a is stochastically greater than b"."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size < 2 or b.size < 2:  # (one seed a side: p is at least 1/2, it could tell nothing)
        raise ValueError(f'a Mann-Whitney test needs two or more values on each side, got {a.size} and {b.size}')
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError('a Mann-Whitney test needs finite values')
    pooled = np.concatenate([a, b])
    tied = np.unique(pooled).size < pooled.size
    method = stats.PermutationMethod(n_resamples=np.inf) if tied else 'exact'  # inf: every split, exactly
    return float(stats.mannwhitneyu(a, b, alternative='greater', method=method).pvalue)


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
