"""The adaptive mutation-diffusion ratio (eq. 9-12) against hand-computed sequences."""

import math

import pytest

from pgde_evolver.config import EvolutionConfig
from pgde_evolver.ratio import adapt, allocate, best_fitness, p_m_text, window_delta


def ratio_sequence(best, config):
    """p_m(0..len(best)) from b(0..) the way the loop applies eq. 10-11 (the method's ratio rule)."""
    rule = config.settings.ratio
    p = [rule.initial_p_m(config)]
    for g in range(len(best)):
        p.append(rule.next_p_m(p[-1], window_delta(best, g, config.window), g, config))
    return p


CFG = EvolutionConfig(window=3, p_m0=0.5, p_min=0.2, p_max=0.8, eta=0.1, epsilon=1e-3)


def test_warm_up_keeps_the_initial_ratio():
    # g < k: unchanged whatever b does; p_m(1..k) = p_m0.
    p = ratio_sequence([0.0, 5.0, 9.0], CFG)
    assert p == [0.5, 0.5, 0.5, 0.5]
    assert math.isnan(window_delta([0.0, 5.0, 9.0], 2, 3))


def test_stagnation_lowers_p_m_to_the_bound():
    # b constant: Delta(3) = 0 < eps -> p_m(4) = 0.4, then 0.3, 0.2, and p_min holds.
    p = ratio_sequence([1.0] * 8, CFG)
    assert p == [0.5, 0.5, 0.5, 0.5, 0.4, 0.3, 0.2, 0.2, 0.2]


def test_steady_improvement_raises_p_m_to_the_bound():
    p = ratio_sequence([0.1 * g for g in range(8)], CFG)
    assert p == [0.5, 0.5, 0.5, 0.5, 0.6, 0.7, 0.8, 0.8, 0.8]


def test_mixed_sequence_by_hand():
    # b:      0    1    1    1    1    2    2    2    2
    # Delta:  -    -    -    1    0    1    1    1    0   (b(g) - b(g-3))
    # p(g+1): .5   .5   .5   .6   .5   .6   .7   .8   .7
    best = [0, 1, 1, 1, 1, 2, 2, 2, 2]
    assert ratio_sequence(best, CFG) == [0.5, 0.5, 0.5, 0.5, 0.6, 0.5, 0.6, 0.7, 0.8, 0.7]


def test_epsilon_is_the_threshold():
    assert adapt(0.5, 1e-3, 5, CFG) == 0.6           # Delta >= eps: improvement
    assert adapt(0.5, 0.999e-3, 5, CFG) == 0.4       # Delta < eps: stagnation
    assert adapt(0.5, math.nan, 5, CFG) == 0.4       # no fitness in the window: stagnation


def test_b_is_the_best_of_the_population():
    assert best_fitness([1.0, 3.5, 2.0]) == 3.5 and math.isnan(best_fitness([]))  # eq. 9


@pytest.mark.parametrize('method', ['cdmeo', 'pgde-fixed-ratio', 'ga'])
def test_fixed_ratio_methods_never_change_p_m(method):
    cfg = EvolutionConfig(method=method)
    p = ratio_sequence([0.1 * g for g in range(10)], cfg)
    assert len(set(p)) == 1
    assert p[0] == {'ga': 1.0}.get(method, cfg.p_m0)


@pytest.mark.parametrize('method', ['random', 'cppn-neat'])
def test_methods_without_a_ratio_record_none(method):
    cfg = EvolutionConfig(method=method)
    assert all(math.isnan(p) for p in ratio_sequence([0.1 * g for g in range(10)], cfg))
    assert cfg.settings.ratio.split(10, math.nan) == (0, 0)
    assert p_m_text(math.nan) == 'none' and p_m_text(0.0) == '0.00' and p_m_text(0.3) == '0.30'


def test_allocation_floor_on_the_eta_grid():
    # eq. 12 with N = 10 on every value the +-eta steps reach (0.3 is 0.30000000000000004 in floats).
    p = 0.5
    for _ in range(3):
        p = max(0.2, round(p - 0.1, 12))
    assert allocate(10, p) == (2, 8) == allocate(10, 0.2)
    assert [allocate(10, x / 10)[0] for x in range(11)] == list(range(11))
    assert allocate(7, 0.5) == (3, 4) and allocate(10, 1.0) == (10, 0) and allocate(10, 0.0) == (0, 10)
    assert allocate(10, 0.1 + 0.2) == (3, 7)
