"""A short PGDE run with the real pgde_generator (skipped when it or its prior weights are missing)."""

import dataclasses

import pytest

from pgde_evolver.config import EvolutionConfig
from pgde_evolver.loop import run_evolution


@pytest.mark.slow
def test_pgde_run_with_the_real_generator(fakes):
    generator_module = pytest.importorskip('pgde_generator.generator')
    try:
        gen = generator_module.OffspringGenerator()
    except FileNotFoundError as exc:
        pytest.skip(f'no prior weights: {exc}')
    cfg = EvolutionConfig(budget=25, population_size=5, offspring_per_generation=5, window=1, seed=3,
                          run_id='real')
    ev = fakes.Evaluator()
    result = run_evolution(cfg, ev.evaluate, gen.generate, progress=None)
    assert result.evaluations_used == 25 and len({c.id for c in ev.calls}) == 25
    later = result.summaries[1:]
    assert not any(s.generator_fallback for s in later), [s.note for s in later]
    assert sum(r.candidate.origin == 'diffusion' for s in later for r in s.offspring) == sum(s.n_d for s in later)

    # The run is a function of its seed: a fresh generator and another run id (the default one carries
    # the start time) give the same bodies and fitness.
    again = run_evolution(dataclasses.replace(cfg, run_id='real-again'), fakes.Evaluator().evaluate,
                          generator_module.OffspringGenerator().generate, progress=None)
    bodies = [[r.candidate.id for r in s.offspring] for s in result.summaries]
    assert [[r.candidate.id for r in s.offspring] for s in again.summaries] == bodies
    assert list(again.fitness) == list(result.fitness)
