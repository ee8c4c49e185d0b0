"""Run configuration of the evolution loop: every parameter, its default and why.

One loop runs every method; a method is only a row of methods.METHODS (which sources make
offspring, the rule for p_m, how the generator is asked).  ``PARAMETERS`` describes each
field of :class:`EvolutionConfig`; the evolver node declares its ROS parameters from it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Dict, Mapping

from .methods import METHODS, Method


@dataclass
class EvolutionConfig:
    """Every parameter of a run (recorded in the bag's RunInfo as JSON)."""
    method: str = 'pgde'
    task: str = 'pgde/Walker-v0'
    seed: int = 0
    budget: int = 100
    population_size: int = 10
    offspring_per_generation: int = 10
    body_height: int = 5
    body_width: int = 5
    window: int = 3
    p_m0: float = 0.5
    p_min: float = 0.2
    p_max: float = 0.8
    eta: float = 0.10
    epsilon: float = 1e-3
    mutation_rate: float = 0.1
    mutation_max_tries: int = 50
    tournament_size: int = 2
    binary_top_fraction: float = 0.5
    fitness_bound: float = 1e4
    generator_retries: int = 2
    train_steps: int = 0
    run_id: str = ''
    record_dir: str = 'pgde_runs'

    @property
    def settings(self) -> Method:
        """The method's row."""
        return METHODS[self.method]

    @property
    def shape(self) -> tuple:
        return (self.body_height, self.body_width)

    @property
    def num_generations(self) -> int:
        """Generations after the initial population that the budget pays for (the last may be short)."""
        rest = max(0, self.budget - self.population_size)
        return math.ceil(rest / self.offspring_per_generation)

    def validate(self) -> 'EvolutionConfig':
        """Raise ValueError naming the first bad parameter; return self when all are good."""
        def bad(name, why):
            raise ValueError(f'parameter {name}={getattr(self, name)!r}: {why}')

        if self.method not in METHODS:
            bad('method', f'unknown method; known: {", ".join(METHODS)}')
        if not isinstance(self.task, str) or not self.task:
            bad('task', 'must be a non-empty task id such as "pgde/Walker-v0"')
        for name in ('seed', 'budget', 'population_size', 'offspring_per_generation', 'body_height',
                     'body_width', 'window', 'mutation_max_tries', 'tournament_size', 'generator_retries',
                     'train_steps'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                bad(name, 'must be an integer')
        if not 0 <= self.seed < 2 ** 63:
            bad('seed', 'must be in [0, 2^63)')
        if self.population_size < 1:
            bad('population_size', 'must be >= 1')
        if self.budget < self.population_size:
            bad('budget', f'must be at least population_size ({self.population_size}) to evaluate the '
                          'initial population')
        if self.offspring_per_generation < 1:
            bad('offspring_per_generation', 'must be >= 1')
        for name in ('body_height', 'body_width'):
            if not 2 <= getattr(self, name) <= 32:
                bad(name, 'must be in 2..32')
        if self.window < 1:
            bad('window', 'must be >= 1')
        for name in ('p_m0', 'p_min', 'p_max', 'eta', 'epsilon', 'mutation_rate', 'binary_top_fraction',
                     'fitness_bound'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                bad(name, 'must be a finite number')
        if not 0.0 <= self.p_min <= self.p_max <= 1.0:
            bad('p_min', f'need 0 <= p_min <= p_max <= 1 (p_max={self.p_max})')
        if not self.p_min <= self.p_m0 <= self.p_max:
            bad('p_m0', f'must lie in [p_min, p_max] = [{self.p_min}, {self.p_max}]')
        if not 0.0 < self.eta <= 1.0:
            bad('eta', 'must be in (0, 1]')
        if self.epsilon < 0:
            bad('epsilon', 'must be >= 0')
        if not 0.0 < self.mutation_rate <= 1.0:
            bad('mutation_rate', 'must be in (0, 1]')
        if self.mutation_max_tries < 1:
            bad('mutation_max_tries', 'must be >= 1')
        if self.tournament_size < 1:
            bad('tournament_size', 'must be >= 1')
        if not 0.0 < self.binary_top_fraction < 1.0:
            bad('binary_top_fraction', 'must be in (0, 1)')
        if self.fitness_bound <= 0:
            bad('fitness_bound', 'must be > 0')
        if self.generator_retries < 0:
            bad('generator_retries', 'must be >= 0')
        if self.train_steps < 0:
            bad('train_steps', 'must be >= 0 (0 = the evaluator default)')
        if not isinstance(self.run_id, str) or any(c in self.run_id for c in '/\\\0') or self.run_id in ('.', '..'):
            bad('run_id', 'must be a plain name (no path separators)')
        return self

    def to_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> 'EvolutionConfig':
        """Build from a mapping (e.g. ROS parameters or RunInfo JSON); unknown keys raise ValueError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f'unknown parameter(s) {", ".join(unknown)}; known: {", ".join(sorted(names))}')
        cfg = cls(**dict(values))
        # ROS parameters and YAML give 100 where a float is meant; keep floats as floats.
        for f in dataclasses.fields(cls):
            value = getattr(cfg, f.name)
            if f.type == 'float' and isinstance(value, int) and not isinstance(value, bool):
                setattr(cfg, f.name, float(value))
        return cfg.validate()


# Description of every parameter, with the reason for its default (the node declares ROS
# parameters from this table; docs/evolver.md repeats it).
PARAMETERS: Dict[str, str] = {
    'method': 'Method: ' + ', '.join(METHODS) + ' (see methods.METHODS).',
    'task': 'Task id passed to the evaluators, e.g. "pgde/Walker-v0".',
    'seed': 'Run seed; every random choice and every evaluation seed derive from it (and the generation).',
    'budget': 'Total fitness evaluations, initial population included; failed ones count. '
              'Paper: 100 / 150 / 200 for easy / medium / hard tasks.',
    'population_size': 'mu: initial population and survivors kept by (mu+lambda) selection. 10 keeps the '
                       'initial population at 10% of a 100-evaluation budget (EvoGym-style budgets leave '
                       'most evaluations for offspring).',
    'offspring_per_generation': 'N: offspring evaluated per generation (eq. 12). 10 gives 9/14/19 generations '
                                'for budgets 100/150/200, enough for a window of 3, and floor(N p_m) moves '
                                'by one body per eta = 0.1 step. Also the regressor batch size K, and '
                                'cppn-neat\'s NEAT population size.',
    'body_height': 'Rows of the body grid (paper: 5).',
    'body_width': 'Columns of the body grid (paper: 5).',
    'window': 'k: Delta(g) = b(g) - b(g-k) (eq. 10); the ratio is unchanged while g < k. 3 of 9-19 '
              'generations: long enough that one lucky offspring does not count as stagnation ending, '
              'short enough to adapt several times per run.',
    'p_m0': 'Initial mutation ratio p_m (also the fixed ratio of cdmeo and pgde-fixed-ratio): 0.5, '
            'no prior preference for either operator.',
    'p_min': 'Lower bound of p_m (eq. 11): 0.2 keeps some local refinement even when stagnating.',
    'p_max': 'Upper bound of p_m (eq. 11): 0.8 keeps some diffusion exploration even when improving '
             '(the paper\'s fixed-ratio ablation spans 0.3-0.7).',
    'eta': 'Update step of p_m (eq. 11). Paper default 0.10.',
    'epsilon': 'Stagnation threshold on Delta (eq. 11). Paper default 1e-3.',
    'mutation_rate': 'Probability that mutation resamples a voxel (EvoGym GA: 0.1).',
    'mutation_max_tries': 'Children drawn per parent for a valid, new one (EvoGym GA: 50).',
    'tournament_size': 'Parents for mutation are picked by tournament among the population; 2 (binary '
                       'tournament) adds mild selection pressure on top of the elitist survivors; 1 = '
                       'uniform among survivors as in EvoGym GA.',
    'binary_top_fraction': 'binary label mode (cdmeo, pgde-binary): fraction of the latest batch labelled 1 '
                           '(0.5: a median split, balanced classes; the generator\'s default too).',
    'fitness_bound': 'A fitness with |f| above this is untrusted (failed evaluation). EvoGym returns are '
                     'O(1-10); 1e4 only rejects garbage.',
    'generator_retries': 'Extra tries of a failing generate call before that generation\'s N_d is made by '
                         'mutation (recorded as generator_fallback).',
    'train_steps': 'PPO steps per evaluation sent to the evaluators (0 = the evaluator default; paper setup: '
                   '50000 here).',
    'run_id': 'Name of the run (bag file name); empty = <method>-<task>-s<seed>-<UTC time>.',
    'record_dir': 'Directory for the run\'s MCAP bag (the recorder writes <record_dir>/<run_id>.mcap).',
}

assert set(PARAMETERS) == {f.name for f in dataclasses.fields(EvolutionConfig)}
