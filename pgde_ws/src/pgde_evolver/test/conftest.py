"""Test doubles of the loop's injected callables: a deterministic synthetic fitness, an
evaluator that can fail, return garbage or crash after M evaluations, and a tiny generator."""

from types import SimpleNamespace

import numpy as np
import pytest

from pgde_core import sample_random_body
from pgde_evolver.loop import EvalResult


def synthetic_fitness(body) -> float:
    """Deterministic, smooth enough for selection to make progress: actuators up, holes down."""
    body = np.asarray(body)
    return float((body == 3).sum() + 0.5 * (body == 4).sum() + 0.2 * (body == 1).sum() - 0.1 * (body == 0).sum())


class Crash(Exception):
    """Raised by Evaluator(crash_after=M) to simulate the process dying mid-run."""


class Evaluator:
    """evaluate_batch doubles.  ``bad``: candidate index in run order -> 'fail' | 'nan' | 'huge'.

    ``evaluate`` reports each result through on_result as it finishes (like the ROS side);
    ``evaluate_plain`` has the bare signature evaluate_batch(candidates).
    """

    def __init__(self, crash_after=None, bad=None):
        self.calls = []          # every candidate evaluated, in order
        self.crash_after = crash_after
        self.bad = dict(bad or {})

    def _one(self, cand):
        if self.crash_after is not None and len(self.calls) >= self.crash_after:
            raise Crash(f'crash after {self.crash_after} evaluations')
        kind = self.bad.get(len(self.calls))
        self.calls.append(cand)
        if kind == 'fail':
            return EvalResult(cand, 0.0, False, error='simulated evaluator failure', evaluator='fake')
        value = {'nan': float('nan'), 'huge': 1e9}.get(kind, synthetic_fitness(cand.body))
        return EvalResult(cand, value, True, evaluator='fake', wall_time_s=0.01, env_steps=100)

    def evaluate(self, candidates, on_result=None):
        out = []
        for c in candidates:
            out.append(self._one(c))
            if on_result is not None:
                on_result(out[-1])
        return out

    def evaluate_plain(self, candidates):
        return [self._one(c) for c in candidates]


class FakeGenerator:
    """generate double: random valid bodies from ``seed``; records each call's arguments."""

    def __init__(self, fail=False, junk=0):
        self.calls = []
        self.fail = fail
        self.junk = junk  # how many invalid bodies to put first in each answer

    def __call__(self, run_id, generation, history, seen, count, seed, label_mode, binary_top_fraction,
                 use_confidence, use_guidance, shape, regressor_seed):
        self.calls.append(dict(run_id=run_id, generation=generation, history=history, seen=set(seen), count=count,
                               seed=seed, label_mode=label_mode, binary_top_fraction=binary_top_fraction,
                               use_confidence=use_confidence, use_guidance=use_guidance, shape=shape,
                               regressor_seed=regressor_seed))
        if self.fail:
            raise RuntimeError('generator is down')
        rng = np.random.default_rng(seed)
        bodies = [np.zeros(shape, np.uint8) for _ in range(self.junk)]
        bodies += [sample_random_body(rng, shape) for _ in range(count - self.junk)]
        return SimpleNamespace(bodies=bodies, preference=[0.5] * count, confidence=[0.0] * count,
                               regressor_loss=0.25, mean_confidence=0.1, valid_raw_fraction=0.9)


class EventLog:
    """Observer recording the order of events."""

    def __init__(self):
        self.events = []

    def on_run_start(self, config, run_id, versions):
        self.events.append(('start', run_id))

    def on_candidates(self, generation, candidates):
        self.events.append(('candidates', generation, len(candidates)))

    def on_evaluation(self, result):
        self.events.append(('evaluation', result.candidate.generation, result.candidate.id))

    def on_generator_report(self, generation, report):
        self.events.append(('report', generation, report['failed']))

    def on_generation(self, summary):
        self.events.append(('generation', summary.index))


@pytest.fixture(scope='session')
def fakes():
    return SimpleNamespace(fitness=synthetic_fitness, Evaluator=Evaluator, FakeGenerator=FakeGenerator,
                           EventLog=EventLog, Crash=Crash)
