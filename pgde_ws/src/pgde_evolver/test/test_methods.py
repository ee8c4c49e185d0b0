"""Methods as data: a new method is one row of METHODS, and the loop runs it without a change."""

import math

import pytest

from pgde_evolver.config import EvolutionConfig
from pgde_evolver.loop import run_evolution
from pgde_evolver.methods import METHODS, Method
from pgde_evolver.ratio import AdaptiveRatio, FixedRatio, NoRatio, allocate


def origins(summary):
    return [r.candidate.origin for r in summary.offspring]


def test_a_new_row_of_existing_sources_runs_through_the_loop(fakes, monkeypatch):
    # Random bodies instead of mutants next to diffusion, with the adaptive ratio and binary labels.
    monkeypatch.setitem(METHODS, 'random-diffusion', Method(
        'Random + Diffusion', 'random bodies for N_m, diffusion for N_d', sources=('random', 'diffusion'),
        label_mode='binary', use_confidence=False))
    cfg = EvolutionConfig(method='random-diffusion', budget=70, seed=3, window=1, run_id='row')
    gen, ev = fakes.FakeGenerator(), fakes.Evaluator()
    result = run_evolution(cfg, ev.evaluate, gen, progress=None)
    assert result.evaluations_used == 70 == len({c.id for c in ev.calls})
    for prev, s in zip(result.summaries, result.summaries[1:]):
        assert s.p_m == AdaptiveRatio().next_p_m(prev.p_m, prev.delta, prev.index, cfg)
    assert len({s.p_m for s in result.summaries}) > 1
    for s in result.summaries[1:]:
        assert (s.n_m, s.n_d) == allocate(10, s.p_m)
        assert origins(s).count('random') == s.n_m and origins(s).count('diffusion') == s.n_d
    assert [c['count'] for c in gen.calls] == [s.n_d for s in result.summaries[1:]]
    assert all(c['label_mode'] == 'binary' and c['use_confidence'] is False for c in gen.calls)


def test_a_row_without_diffusion_needs_no_generator(fakes, monkeypatch):
    monkeypatch.setitem(METHODS, 'mutation-random', Method(
        'Mutation + Random', 'mutants for N_m, random bodies for N_d', sources=('mutation', 'random'),
        ratio=FixedRatio(0.3)))
    assert not METHODS['mutation-random'].diffusion
    cfg = EvolutionConfig(method='mutation-random', budget=40, seed=1, run_id='row')
    result = run_evolution(cfg, fakes.Evaluator().evaluate, None, progress=None)
    for s in result.summaries[1:]:
        assert s.p_m == 0.3 and (s.n_m, s.n_d) == (3, 7)
        assert origins(s).count('mutation') == 3 and origins(s).count('random') == 7


@pytest.mark.parametrize('row, why', [
    (dict(sources=('mutation', 'nope')), 'one or two of'),
    (dict(sources=('mutation', 'diffusion', 'random')), 'one or two of'),
    (dict(sources=('mutation', 'diffusion'), ratio=NoRatio()), 'need a ratio'),
    (dict(sources=('random',), ratio=AdaptiveRatio()), 'one source makes all N'),
    (dict(label_mode='ternary'), 'label_mode')])
def test_rows_that_cannot_run_are_refused(row, why):
    with pytest.raises(ValueError, match=why):
        Method('Bad', 'a row that cannot run', **row)


def test_every_row_names_what_its_method_does():
    expected = {'pgde': ('mutation', 'diffusion'), 'cdmeo': ('mutation', 'diffusion'), 'ga': ('mutation',),
                'random': ('random',), 'cppn-neat': ('cppn',)}
    for name, sources in expected.items():
        assert METHODS[name].sources == sources
    assert [m for m, row in METHODS.items() if isinstance(row.ratio, NoRatio)] == ['random', 'cppn-neat']
    cfg = EvolutionConfig(method='ga')
    assert cfg.settings.ratio.initial_p_m(cfg) == 1.0 and math.isnan(METHODS['random'].ratio.initial_p_m(cfg))
