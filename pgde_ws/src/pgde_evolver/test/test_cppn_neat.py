"""CPPN-NEAT as an offspring source of the one loop: decoding, determinism, resume, invalid genomes."""

import math
import random

import numpy as np
import pytest

from pgde_core import body_hash, is_valid
from pgde_evolver import cppn_neat
from pgde_evolver.bag import read_run
from pgde_evolver.config import METHODS, EvolutionConfig
from pgde_evolver.cppn_neat import CppnNeat, CppnNeatMismatch
from pgde_evolver.loop import RunState, run_evolution
from pgde_evolver.ratio import NoRatio
from pgde_evolver.recording import BagRecorder

CFG = dict(method='cppn-neat', budget=60, seed=9, run_id='cppn')


def run(fakes, evaluator=None, resume=None, observers=(), **params):
    cfg = EvolutionConfig(**dict(CFG, **params))
    evaluator = evaluator or fakes.Evaluator()
    return cfg, run_evolution(cfg, evaluator.evaluate, None, observers=observers, resume=resume, progress=None)


def key(summaries):
    """What must be equal between two runs (wall times and notes aside; repr: NaN equals NaN)."""
    return [(s.index, [c.id for c in s.population], list(s.population_fitness), repr(s.p_m), s.n_m, s.n_d,
             s.evaluations_used, [(r.candidate.id, r.candidate.origin, r.candidate.seed, r.ok, repr(r.fitness))
                                  for r in s.offspring])
            for s in summaries]


def test_method_row():
    s = METHODS['cppn-neat']
    assert s.sources == ('cppn',) and isinstance(s.ratio, NoRatio) and not s.diffusion and not s.adaptive


def test_neat_config_follows_the_loop():
    cfg = cppn_neat.make_neat_config(7)
    assert cfg.pop_size == 7 and cfg.no_fitness_termination and cfg.reset_on_extinction
    g = cfg.genome_config
    assert (g.num_inputs, g.num_outputs, g.num_hidden) == (3, 5, 1) and g.feed_forward
    assert g.initial_connection == 'partial_direct' and g.connection_fraction == 0.5
    assert cfg.species_set_config.compatibility_threshold == 3.0
    assert 'pop_size = 7' in cppn_neat.neat_config_text(7)


def test_cppn_inputs_are_row_column_distance():
    p = cppn_neat.cppn_inputs((5, 5))
    assert p.shape == (25, 3)
    assert list(p[0]) == [0.0, 0.0, pytest.approx(np.sqrt(8))] and list(p[12]) == [2.0, 2.0, 0.0]
    assert list(p[7]) == [1.0, 2.0, 1.0]  # row-major: index 7 = row 1, column 2
    q = cppn_neat.cppn_inputs((3, 4))
    assert q.shape == (12, 3) and q[:, 2].min() == pytest.approx(0.5)  # centre (1, 1.5)


@pytest.mark.parametrize('shape', [(5, 5), (3, 7)])
def test_decoded_bodies_are_voxel_grids(shape):
    cfg = cppn_neat.make_neat_config(30)
    import neat
    with cppn_neat.seeded_random(1):
        genomes = neat.Population(cfg).population
    bodies = [cppn_neat.decode(g, cfg, shape) for g in genomes.values()]
    assert all(b.shape == shape and b.dtype == np.uint8 and b.min() >= 0 and b.max() <= 4 for b in bodies)
    again = [cppn_neat.decode(g, cfg, shape) for g in genomes.values()]
    assert all(np.array_equal(a, b) for a, b in zip(bodies, again))
    valid = [cppn_neat.body_of_genome(g, cfg, shape) for g in genomes.values()]
    assert any(v is not None for v in valid) and all(v is None or is_valid(v, shape) for v in valid)
    assert len({body_hash(b) for b in bodies}) > 1


def test_seeded_random_puts_the_callers_state_back():
    random.seed(123)
    expected = [random.random() for _ in range(3)]
    random.seed(123)
    got = [random.random()]
    with cppn_neat.seeded_random(5):
        inside = random.random()
    with cppn_neat.seeded_random(5):
        assert random.random() == inside
    got += [random.random(), random.random()]
    assert got == expected


def test_run_uses_the_budget_and_only_cppn_offspring(fakes):
    gen = fakes.FakeGenerator()
    ev = fakes.Evaluator()
    cfg = EvolutionConfig(**dict(CFG, budget=37))
    result = run_evolution(cfg, ev.evaluate, gen, progress=None)
    assert gen.calls == [] and result.evaluations_used == 37 == len(ev.calls)
    ids = [c.id for c in ev.calls]
    assert len(set(ids)) == len(ids), 'a body was evaluated twice'
    assert all(is_valid(c.body, cfg.shape) and body_hash(c.body) == c.id for c in ev.calls)
    assert [r.candidate.origin for r in result.summaries[0].offspring] == ['init'] * 10
    for s in result.summaries[1:]:
        assert {r.candidate.origin for r in s.offspring} == {'cppn'}
        assert math.isnan(s.p_m) and (s.n_m, s.n_d) == (0, 0) and len(s.population) == cfg.population_size
    assert len(result.summaries[-1].offspring) == 7  # the short last generation takes the first 7 offers
    best = [s.best_fitness for s in result.summaries]
    assert best == sorted(best) and best[-1] > best[0]


def test_same_seed_same_run_and_the_global_random_is_untouched(fakes):
    random.seed(77)
    before = random.getstate()
    a = run(fakes)[1]
    assert random.getstate() == before
    b = run(fakes)[1]
    c = run(fakes, seed=10)[1]
    assert key(a.summaries) == key(b.summaries) and key(a.summaries) != key(c.summaries)
    # the initial population is the loop's, the same as every other method's for the seed
    ga = run_evolution(EvolutionConfig(method='ga', budget=10, seed=9), fakes.Evaluator().evaluate, None,
                       progress=None)
    assert [r.candidate.id for r in a.summaries[0].offspring] == [r.candidate.id for r in ga.summaries[0].offspring]


def test_a_fresh_neat_replays_the_recorded_generations(fakes):
    cfg, full = run(fakes)
    neat = CppnNeat(cfg)
    offers = neat.offspring(4, full.summaries[:4])  # replays generations 1-3, checking each
    assert [o.id for o in offers] == [r.candidate.id for r in full.summaries[4].offspring]
    tampered = list(full.summaries[:4])
    bad = full.summaries[2].offspring[0]
    tampered[2] = type(full.summaries[2])(**dict(vars(full.summaries[2]), offspring=[
        type(bad)(**dict(vars(bad), candidate=type(bad.candidate)(**dict(vars(bad.candidate), id='0' * 16))))]
        + full.summaries[2].offspring[1:]))
    with pytest.raises(CppnNeatMismatch, match='generation 2'):
        CppnNeat(cfg).offspring(4, tampered)


@pytest.mark.parametrize('after', [1, 3, 5])
def test_resume_from_summaries_equals_uninterrupted(fakes, after):
    cfg, full = run(fakes)
    state = RunState.from_summaries(cfg, 'cppn', full.summaries[:after])
    second = fakes.Evaluator()
    resumed = run_evolution(cfg, second.evaluate, None, resume=state, progress=None)
    assert key(resumed.summaries) == key(full.summaries)
    assert len(second.calls) == cfg.budget - full.summaries[after - 1].evaluations_used


@pytest.mark.parametrize('crash_after', [10, 27, 40])
def test_resume_from_a_crashed_bag_equals_uninterrupted(fakes, tmp_path, crash_after):
    cfg, full = run(fakes)
    bag = tmp_path / 'run.mcap'
    first = fakes.Evaluator(crash_after=crash_after)
    rec = BagRecorder(bag)  # never closed: the process "died"
    with pytest.raises(fakes.Crash):
        run_evolution(cfg, first.evaluate, None, observers=[rec], progress=None)
    state = read_run(bag).resume_state()
    second = fakes.Evaluator()
    resumed = run_evolution(cfg, second.evaluate, None, resume=state, progress=None)
    assert key(resumed.summaries) == key(full.summaries)
    assert not {c.id for c in first.calls} & {c.id for c in second.calls}, 'an evaluation was redone'
    assert len(first.calls) + len(second.calls) == cfg.budget


def test_failed_evaluations_do_not_stop_neat(fakes):
    ev = fakes.Evaluator(bad={12: 'fail', 13: 'nan', 25: 'huge'})
    cfg, result = run(fakes, evaluator=ev)
    assert result.evaluations_used == cfg.budget and sum(not r.ok for s in result.summaries for r in s.offspring) == 3
    again = run(fakes, evaluator=fakes.Evaluator(bad={12: 'fail', 13: 'nan', 25: 'huge'}))[1]
    assert key(again.summaries) == key(result.summaries)


def test_invalid_genomes_cost_no_evaluation(fakes, monkeypatch):
    real = cppn_neat.decode

    def half_invalid(genome, neat_config, shape):  # every odd genome draws an empty grid
        return np.zeros(shape, np.uint8) if genome.key % 2 else real(genome, neat_config, shape)

    monkeypatch.setattr(cppn_neat, 'decode', half_invalid)
    ev = fakes.Evaluator()
    cfg, result = run(fakes, evaluator=ev)
    assert result.evaluations_used == cfg.budget == len(ev.calls)
    assert all(is_valid(c.body, cfg.shape) for c in ev.calls)
    later = [r for s in result.summaries[1:] for r in s.offspring]
    assert {r.candidate.origin for r in later} == {'cppn'} and len(later) == cfg.budget - 10
    assert all('invalid' in s.note for s in result.summaries[1:])


def test_no_valid_genome_falls_back_to_random_bodies(fakes, monkeypatch):
    monkeypatch.setattr(cppn_neat, 'decode', lambda genome, neat_config, shape: np.zeros(shape, np.uint8))
    monkeypatch.setattr(cppn_neat, 'CPPN_FRESH_GENOMES', 25)
    ev = fakes.Evaluator()
    cfg, result = run(fakes, evaluator=ev, budget=40)
    assert result.evaluations_used == 40 == len(ev.calls)
    for s in result.summaries[1:]:
        assert {r.candidate.origin for r in s.offspring} == {'random'}
        assert '25 fresh genome(s) drawn' in s.note and '10 cppn slot(s) filled with random bodies' in s.note
        assert 'only 0 of 10 genomes' in s.note
