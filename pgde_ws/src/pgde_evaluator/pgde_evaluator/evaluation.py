"""One entry point for the fitness of a body: :func:`evaluate_body`.

Modes (``EVALUATION_MODES``):

- ``'ppo'`` - the paper's evaluation and the default: stable-baselines3 PPO trains
  a controller for the body within a budget of environment steps, and the
  fitness is the mean return of the trained policy on separate, seeded
  evaluation episodes (:mod:`pgde_evaluator.ppo`).
- ``'open_loop'`` - a cheap evaluation for tests and quick runs: an open-loop
  periodic controller (one sine wave, per-actuator phases from a travelling
  wave) whose period and phases are fitted by a few dozen rollouts
  (:mod:`pgde_evaluator.open_loop`).  It is a real evaluation of the body (it
  ranks bodies by how well they can move) but not the paper's, so it is never
  the default.

Both modes are deterministic in (body, task, mode, steps, seed).  This module
imports no rclpy and no torch (PPO and sb3 are imported only when asked for).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from pgde_core import check_valid, sample_random_body

from .episodes import CancelFn, SimClock, check_task, make_env, rollout, seed32
from .terrain import terrain_dir

EVALUATION_MODES = ('ppo', 'open_loop')
DEFAULT_MODE = 'ppo'
DEFAULT_TASK = 'pgde/Walker-v0'
# Default budget in environment steps per mode.  ppo: the paper-scale budget of
# this project (EvoGym's example trains 1e6 steps; 50k is what fits ~20 s here).
# open_loop: enough fitting rollouts for a stable ranking at ~1-3 s on Walker.
DEFAULT_STEPS = {'ppo': 50_000, 'open_loop': 12_000}
# Largest budget accepted (100x EvoGym's 1e6): guards against a typo or a hostile goal.
MAX_STEPS = 100_000_000
# Steps of the warm-up evaluation: one PPO rollout and update (16 envs x 32); open-loop: 5 screened
# gaits and one whole episode.
WARM_UP_STEPS = 512

ProgressFn = Callable[[int, int, float], None]
# Modules of this package that only measure or show the simulator: no fitness depends on them.
# Everything else (sim, tasks, terrain, episodes, the controllers' fitting) is in the fingerprint.
NOT_FITNESS_MODULES = ('bench_open_loop.py', 'bench_ppo.py', 'bench_sim.py', 'evaluate.py', 'node.py', 'render.py')


def simulator_fingerprint() -> str:
    """'sha256:' and 16 hex digits over the sources and terrain files that make a fitness.

    Two evaluations with the same fingerprint ran the same physics, tasks and controller fitting;
    a bench records it in every bag so that a run is never resumed, or reported, across a change of
    the simulator.  Conservative by construction: a module added to the package counts until it is
    named in NOT_FITNESS_MODULES, and a comment changed in sim.py changes the fingerprint too.
    """
    package = Path(__file__).parent
    files = [(f'pgde_evaluator/{p.relative_to(package).as_posix()}', p) for p in sorted(package.rglob('*.py'))
             if p.relative_to(package).as_posix() not in NOT_FITNESS_MODULES]
    files += [(f'terrain/{p.name}', p) for p in sorted(terrain_dir().glob('*.json'))]
    digest = hashlib.sha256()
    for name, path in files:
        digest.update(name.encode() + b'\0' + path.read_bytes() + b'\0')
    return 'sha256:' + digest.hexdigest()[:16]



@dataclass(frozen=True)
class EvaluationOutcome:
    fitness: float        # mean return of the fitted controller on the evaluation episodes
    env_steps: int        # every environment step simulated (fitting/training and evaluation)
    wall_time_s: float    # wall-clock seconds of the whole evaluation
    sim_time_s: float     # seconds spent inside env.reset/env.step (the simulator)
    learn_time_s: float   # the rest: policy inference, PPO updates, search bookkeeping
    # The fitted controller (reset(), __call__(obs) -> action), for rendering; not part of equality.
    controller: Optional[object] = field(default=None, compare=False, repr=False)


def check_request(body, task: str, mode: str, steps: int) -> np.ndarray:
    """Validate an evaluation request; returns the body as a uint8 grid or raises naming the reason."""
    body = check_valid(body)  # InvalidBodyError (a ValueError) naming what is wrong
    if mode not in EVALUATION_MODES:
        raise ValueError(f'unknown evaluation mode {mode!r}; modes: {", ".join(EVALUATION_MODES)}')
    check_task(task)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)):
        raise ValueError(f'steps must be an integer, got {steps!r}')
    if not 0 < steps <= MAX_STEPS:
        raise ValueError(f'steps must be in 1..{MAX_STEPS}, got {steps}')
    return body


def evaluate_body(body, task: str = DEFAULT_TASK, mode: str = DEFAULT_MODE, steps: Optional[int] = None,
                  seed: int = 0, progress: Optional[ProgressFn] = None,
                  should_cancel: Optional[CancelFn] = None, fit_options: Optional[dict] = None) -> EvaluationOutcome:
    """Fitness of ``body`` on ``task``: fit a controller with ``mode`` in ``steps`` env steps.

    ``steps`` None means ``DEFAULT_STEPS[mode]``.  ``progress(steps_done, total,
    mean_return)`` is called as fitting goes on; ``should_cancel()`` is polled and
    :class:`~pgde_evaluator.episodes.Cancelled` raised when it returns True.  Raises
    ``pgde_core.InvalidBodyError`` for a bad body and ``ValueError`` for an unknown
    task or mode or a non-positive budget.  ``fit_options`` go to the mode's fitter as keywords (the benches'
    baselines: ``make_envs`` for ppo, ``max_batch`` for open_loop).
    """
    if steps is None and mode in DEFAULT_STEPS:
        steps = DEFAULT_STEPS[mode]
    body = check_request(body, task, mode, steps)
    t0 = time.perf_counter()
    clock = SimClock()
    if mode == 'ppo':
        from . import ppo
        fitness, controller = ppo.train_and_evaluate(body, task, int(steps), int(seed), clock, progress,
                                                     should_cancel, **(fit_options or {}))
    else:
        from . import open_loop
        fitness, controller = open_loop.fit_and_evaluate(body, task, int(steps), int(seed), clock, progress,
                                                         should_cancel, **(fit_options or {}))
    wall = time.perf_counter() - t0
    return EvaluationOutcome(fitness=float(fitness), env_steps=clock.steps, wall_time_s=wall,
                             sim_time_s=clock.seconds, learn_time_s=max(0.0, wall - clock.seconds),
                             controller=controller)


def warm_up(task: str = DEFAULT_TASK, mode: str = DEFAULT_MODE) -> float:
    """Run one tiny evaluation in ``mode``; returns its seconds.

    A fresh process pays one-time costs in its first evaluation: imports (stable-baselines3 for
    PPO) and torch's first passes, about 3 s on top of a 4-s PPO evaluation of 20k steps in the
    evaluator node.  An evaluator calls this before it offers its action, so that none of that is
    timed as an evaluation or weighs on two evaluators against one.  Later evaluations do not
    depend on it: each one seeds everything it draws from.
    """
    t0 = time.perf_counter()
    evaluate_body(sample_random_body(np.random.default_rng(0)), task, mode, WARM_UP_STEPS, seed=0)
    return time.perf_counter() - t0


class RandomController:
    """Uniform random actions in the task's box (seeded): the baseline a trained controller must beat."""

    def __init__(self, action_space, seed: int):
        self.space, self.seed = action_space, seed
        self.rng = np.random.default_rng(seed)

    def reset(self):
        self.rng = np.random.default_rng(self.seed)

    def __call__(self, obs):
        return self.rng.uniform(self.space.low, self.space.high).astype(np.float32)


def random_policy_return(body, task: str = DEFAULT_TASK, seed: int = 0, episodes: int = 2) -> float:
    """Mean return of uniform random actions on ``episodes`` seeded episodes."""
    env = make_env(check_valid(body), task, SimClock())
    returns = [rollout(env, RandomController(env.action_space, seed32(seed, i)), seed32(seed, i))
               for i in range(episodes)]
    env.close()
    return float(np.mean(returns))
