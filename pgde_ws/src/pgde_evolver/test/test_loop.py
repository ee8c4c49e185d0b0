"""The evolution loop in-process: budget, selection, methods, untrusted fitness, generator faults."""

import math

import numpy as np
import pytest

from pgde_core import body_hash, is_valid
from pgde_evolver.config import METHODS, PARAMETERS, EvolutionConfig
from pgde_evolver.loop import Candidate, EvalResult, GenerationSummary, RunResult, run_evolution
from pgde_evolver.ratio import allocate
from pgde_evolver.selection import select


def run(fakes, progress=None, evaluator=None, generator=None, observers=(), **params):
    cfg = EvolutionConfig(run_id='test', **params)
    evaluator = evaluator or fakes.Evaluator()
    generator = generator if generator is not None else fakes.FakeGenerator()
    result = run_evolution(cfg, evaluator.evaluate, generator, observers=observers, progress=progress)
    return cfg, result, evaluator, generator


def all_results(result):
    return [r for s in result.summaries for r in s.offspring]


@pytest.mark.parametrize('budget', [10, 37, 100])
def test_budget_is_respected_exactly(fakes, budget):
    cfg, result, ev, _ = run(fakes, budget=budget, seed=2)
    assert isinstance(result, RunResult) and result.evaluations_used == budget == len(ev.calls)
    assert [s.evaluations_used for s in result.summaries] == [10 + 10 * g for g in range(len(result.summaries) - 1)] \
        + [budget]
    assert len(result.summaries) == 1 + cfg.num_generations
    last = result.summaries[-1]
    if budget == 37:
        assert len(last.offspring) == 7 and (last.n_m, last.n_d) == allocate(7, last.p_m)


def test_in_process_run_improves_and_keeps_invariants(fakes):
    cfg, result, ev, gen = run(fakes, budget=100, seed=5)
    ids = [c.id for c in ev.calls]
    assert len(set(ids)) == len(ids), 'a body was evaluated twice'
    assert all(is_valid(c.body, cfg.shape) and body_hash(c.body) == c.id for c in ev.calls)
    assert len({c.seed for c in ev.calls}) == len(ids)
    best = [s.best_fitness for s in result.summaries]
    assert best == sorted(best), 'elitist selection: b(g) never decreases'
    assert best[-1] > best[0]
    for s in result.summaries:
        assert isinstance(s, GenerationSummary) and len(s.population) == cfg.population_size
        assert s.population_fitness == sorted(s.population_fitness, reverse=True)
        assert s.best is s.population[0] and s.mean_fitness == pytest.approx(np.mean(s.population_fitness))
        origins = [r.candidate.origin for r in s.offspring]
        if s.index == 0:
            assert origins == ['init'] * 10
        else:
            assert origins.count('mutation') == s.n_m and origins.count('diffusion') == s.n_d
            assert all(len(r.candidate.parent_ids) == 1 for r in s.offspring if r.candidate.origin == 'mutation')
    # the ratio actually recorded follows eq. 11-12
    for prev, cur in zip(result.summaries, result.summaries[1:]):
        assert cur.p_m == cfg.settings.ratio.next_p_m(prev.p_m, prev.delta, prev.index, cfg)
        assert (cur.n_m, cur.n_d) == allocate(10, cur.p_m)
    # the generator saw the latest evaluated batch last, and every earlier one, oldest first
    for call in gen.calls:
        g = call['generation']
        assert len(call['history']) == g
        bodies, fitness = call['history'][-1]
        latest = result.summaries[g - 1].offspring
        assert [body_hash(b) for b in bodies] == [r.candidate.id for r in latest]
        assert list(fitness) == [r.fitness for r in latest]
        assert {r.candidate.id for s in result.summaries[:g] for r in s.offspring} <= call['seen']


def test_selection_keeps_the_best():
    def cand(i):
        return Candidate(body=np.array([[3]], np.uint8), id=f'c{i}', origin='init')
    parents = [cand(0), cand(1)]
    kids = [EvalResult(cand(2), 5.0, True), EvalResult(cand(3), 9.0, False, error='x'),
            EvalResult(cand(4), 1.0, True), EvalResult(cand(5), 3.0, True)]
    pop, fit = select(parents, [3.0, 2.0], kids, 3)
    assert [c.id for c in pop] == ['c2', 'c0', 'c5'] and fit == [5.0, 3.0, 3.0]  # tie: parent first


def test_same_seed_same_run_other_seed_other_run(fakes):
    a = run(fakes, budget=40, seed=11)[1]
    b = run(fakes, budget=40, seed=11)[1]
    c = run(fakes, budget=40, seed=12)[1]
    key = lambda r: [(x.candidate.id, x.candidate.seed, x.fitness) for x in all_results(r)]  # noqa: E731
    assert key(a) == key(b) and key(a) != key(c)
    # every method starts from the same initial population for a seed
    d = run(fakes, budget=10, seed=11, method='ga')[1]
    assert [r.candidate.id for r in d.summaries[0].offspring] == [r.candidate.id for r in a.summaries[0].offspring]


def test_ga_never_calls_the_generator(fakes):
    cfg = EvolutionConfig(method='ga', budget=50, run_id='t')
    ev = fakes.Evaluator()
    result = run_evolution(cfg, ev.evaluate, None, progress=None)
    origins = {r.candidate.origin for s in result.summaries[1:] for r in s.offspring}
    assert origins == {'mutation'} and all(s.p_m == 1.0 and s.n_d == 0 for s in result.summaries)


def test_random_never_mutates_nor_generates(fakes):
    gen = fakes.FakeGenerator()
    _, result, _, _ = run(fakes, method='random', budget=50, generator=gen)
    assert gen.calls == []
    assert {r.candidate.origin for s in result.summaries[1:] for r in s.offspring} == {'random'}
    assert all(r.candidate.parent_ids == () for r in all_results(result))
    assert all(math.isnan(s.p_m) and (s.n_m, s.n_d) == (0, 0) for s in result.summaries)  # no ratio: p_m none


@pytest.mark.parametrize('method, label_mode, use_confidence, adaptive', [
    ('pgde', 'soft', True, True), ('cdmeo', 'binary', False, False), ('pgde-no-conf', 'soft', False, True),
    ('pgde-fixed-ratio', 'soft', True, False), ('pgde-binary', 'binary', True, True),
    ('cdmeo-adaptive-ratio', 'binary', False, True), ('cdmeo-conf', 'binary', True, False),
    ('cdmeo-soft-pref', 'soft', False, False)])
def test_method_table_reaches_the_generator(fakes, method, label_mode, use_confidence, adaptive):
    _, result, _, gen = run(fakes, method=method, budget=100, seed=4)
    assert gen.calls and all(c['label_mode'] == label_mode and c['use_confidence'] is use_confidence
                             and c['use_guidance'] is True and c['binary_top_fraction'] == 0.5
                             and c['regressor_seed'] == 4 for c in gen.calls)
    assert [c['count'] for c in gen.calls] == [s.n_d for s in result.summaries[1:]]
    ratios = {s.p_m for s in result.summaries}
    assert (len(ratios) > 1) is adaptive
    assert METHODS[method].adaptive is adaptive


def test_generate_is_required_for_diffusion_methods(fakes):
    with pytest.raises(ValueError, match='generate'):
        run_evolution(EvolutionConfig(method='pgde'), fakes.Evaluator().evaluate, None, progress=None)


def test_failed_nan_and_huge_fitness_are_failed_evaluations(fakes):
    bad = {1: 'fail', 3: 'nan', 12: 'huge', 15: 'nan', 17: 'fail'}
    ev = fakes.Evaluator(bad=bad)
    cfg, result, _, gen = run(fakes, evaluator=ev, budget=40, seed=3)
    results = all_results(result)
    assert result.evaluations_used == 40 == len(results)
    failed = [i for i, r in enumerate(results) if not r.ok]
    assert failed == sorted(bad)
    assert 'untrusted fitness' in results[3].error and 'untrusted' in results[12].error
    bad_ids = {results[i].candidate.id for i in bad}
    for s in result.summaries:
        assert not bad_ids & {c.id for c in s.population}
        assert all(math.isfinite(f) and abs(f) <= cfg.fitness_bound for f in s.population_fitness)
    for call in gen.calls:
        for bodies, fitness in call['history']:
            assert not bad_ids & {body_hash(b) for b in bodies} and np.all(np.isfinite(fitness))
    assert len(result.summaries[0].population) == 8  # two of the 10 initial bodies failed
    assert 'failed evaluation' in result.summaries[0].note


def test_every_evaluation_failing_still_ends_within_budget(fakes):
    ev = fakes.Evaluator(bad={i: 'fail' for i in range(30)})
    _, result, _, gen = run(fakes, evaluator=ev, budget=30)
    assert result.evaluations_used == 30 and result.best_body is None and math.isnan(result.best_fitness)
    assert all('random bodies' in s.note for s in result.summaries[1:])  # no parents: random fill


def test_generator_failure_falls_back_to_mutation(fakes):
    gen = fakes.FakeGenerator(fail=True)
    log = fakes.EventLog()
    cfg, result, _, _ = run(fakes, generator=gen, budget=40, generator_retries=2, observers=[log])
    later = result.summaries[1:]
    assert len(gen.calls) == 3 * len(later)
    assert all(s.generator_fallback and 'generator failed 3 time(s)' in s.note for s in later)
    assert all({r.candidate.origin for r in s.offspring} == {'mutation'} for s in later)
    assert [e for e in log.events if e[0] == 'report'] == [('report', g, True) for g in (1, 2, 3)]
    assert result.evaluations_used == 40


def test_invalid_generator_bodies_are_replaced(fakes):
    gen = fakes.FakeGenerator(junk=2)
    _, result, _, _ = run(fakes, generator=gen, budget=30)
    for s in result.summaries[1:]:
        origins = [r.candidate.origin for r in s.offspring]
        assert origins.count('diffusion') == s.n_d - 2 and origins.count('mutation') == s.n_m + 2
        assert 'generator bodies rejected (empty): 2' in s.note and not s.generator_fallback


def test_evaluator_breaking_the_contract_is_an_error(fakes):
    cfg = EvolutionConfig(budget=10, run_id='t')
    with pytest.raises(ValueError, match='returned 9 results for 10'):
        run_evolution(cfg, lambda cands: fakes.Evaluator().evaluate(cands)[:-1], fakes.FakeGenerator(),
                      progress=None)
    with pytest.raises(ValueError, match='order'):
        run_evolution(cfg, lambda cands: fakes.Evaluator().evaluate(cands)[::-1], fakes.FakeGenerator(),
                      progress=None)


def test_observer_events_in_order(fakes):
    log = fakes.EventLog()
    run(fakes, budget=20, observers=[log])
    kinds = [e[0] for e in log.events]
    assert kinds == (['start', 'candidates'] + ['evaluation'] * 10 + ['generation']
                     + ['report', 'candidates'] + ['evaluation'] * 10 + ['generation'])
    # plain evaluate_batch (no on_result): the same events, after the batch
    log2 = fakes.EventLog()
    cfg = EvolutionConfig(budget=20, run_id='test')
    run_evolution(cfg, fakes.Evaluator().evaluate_plain, fakes.FakeGenerator(), observers=[log2], progress=None)
    assert log2.events == log.events


def test_progress_lines_and_final_grid(fakes):
    lines = []
    _, result, _, _ = run(fakes, budget=30, progress=lines.append)
    assert len(lines) == len(result.summaries) + 1
    assert lines[1].startswith('gen   1 | evals   20/30 | best') and 'N_m/N_d 5/5' in lines[1] and 'ETA' in lines[1]
    final = lines[-1].splitlines()
    assert 'best fitness' in final[1] and len(final[2:]) == 5 and all(len(row) == 5 for row in final[2:])


@pytest.mark.parametrize('name, value', [
    ('method', 'nope'), ('budget', 5), ('p_m0', 0.9), ('p_min', 0.9), ('eta', 0.0), ('epsilon', -1.0),
    ('mutation_rate', 0.0), ('tournament_size', 0), ('window', 0), ('population_size', 0),
    ('offspring_per_generation', 0), ('fitness_bound', math.inf), ('budget', 10.5), ('run_id', 'a/b'),
    ('binary_top_fraction', 1.0), ('seed', -1)])
def test_validate_names_the_bad_parameter(name, value):
    with pytest.raises(ValueError, match=f'parameter {name}='):
        EvolutionConfig(**{name: value}).validate()


def test_config_dict_round_trip_and_parameter_table():
    cfg = EvolutionConfig(method='cdmeo', budget=150, seed=7)
    assert EvolutionConfig.from_dict(cfg.to_dict()) == cfg
    assert EvolutionConfig.from_dict({'eta': 1, 'budget': 100}).eta == 1.0  # ints from YAML become floats
    with pytest.raises(ValueError, match='unknown parameter'):
        EvolutionConfig.from_dict({'etta': 0.1})
    assert set(PARAMETERS) == set(cfg.to_dict()) and all(PARAMETERS.values())
    assert (EvolutionConfig().eta, EvolutionConfig().epsilon) == (0.10, 1e-3)  # paper defaults
