"""Simulator benchmark: env steps/s per task, single process, random actions.

    python -m pgde_evaluator.bench_sim [--json] [--tasks Walker-v0 ...] [--runs 3] [--steps 2000]
    python -m pgde_evaluator.bench_sim --stability 1000     # unstable episodes over N random bodies

Each figure is the median of ``--runs`` runs of ``--steps`` env steps through ``gymnasium.make`` (the
wrappers PPO sees; resets at episode ends included), actions drawn beforehand so that only the env is
timed.  Time is this process's CPU time (one thread), so figures from a shared machine stay comparable.  With --json the last line
is one JSON object: {"<task>": steps/s of the full mixed 5x5 body, "<task>/<body>": steps/s, ...,
"substeps": physics substeps per env step}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import gymnasium
import numpy as np

from pgde_core import SPEED_BOT, sample_random_body

from . import sim
from .tasks import TASKS

BODIES = {
    # every voxel filled, all four types mixed
    'full_mixed': np.array([[1, 2, 3, 4, 3], [4, 3, 2, 1, 4], [3, 4, 4, 3, 2], [2, 1, 3, 4, 3], [4, 3, 2, 3, 1]]),
    # a sparse two-legged walker (11 voxels)
    'sparse_walker': np.array([[0, 0, 0, 0, 0], [0, 0, 0, 0, 0], [3, 3, 2, 3, 3], [4, 0, 0, 0, 4],
                               [4, 0, 0, 0, 4]]),
    'speed_bot': np.array(SPEED_BOT),
}


def steps_per_second(task: str, body: np.ndarray, steps: int, seed: int = 0) -> float:
    env = gymnasium.make(f'pgde/{task}', body=body)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(sim.ACTION_LOW, sim.ACTION_HIGH,
                                                  (steps, env.action_space.shape[0])).astype(np.float32)
    t0 = time.process_time()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.process_time() - t0)


TORN_STRAIN = 0.9   # an edge below 10 % or above 190 % of its length: the mesh has come apart


def stability(n_bodies: int, tasks, seed: int = 0) -> dict:
    """Unstable episodes per task over ``n_bodies`` random valid bodies x 1 episode of random actions:
    a non-finite observation, or a robot edge strained past ``TORN_STRAIN`` (a blow-up that stays
    finite).  Also the largest strain seen in any episode."""
    rng = np.random.default_rng(seed)
    bodies = [sample_random_body(rng) for _ in range(n_bodies)]
    out = {}
    for task in tasks:
        bad, worst = 0, 0.0
        for i, body in enumerate(bodies):
            env = gymnasium.make(f'pgde/{task}', body=body)
            env.reset(seed=i)
            env.action_space.seed(i)
            world = env.unwrapped.sim
            try:
                while True:
                    obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
                    if not np.isfinite(obs).all():
                        raise FloatingPointError('non-finite observation')
                    strain = world.max_strain()
                    worst = max(worst, strain)
                    if strain > TORN_STRAIN:
                        raise FloatingPointError(f'an edge strained {strain:.2f}')
                    if terminated or truncated:
                        break
            except FloatingPointError:
                bad += 1
        out[task] = {'unstable': bad, 'max_strain': round(worst, 3)}
        print(f'{task:24s} unstable episodes (non-finite or torn): {bad} / {n_bodies}; '
              f'largest edge strain {worst:.3f}', flush=True)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--json', action='store_true', help='end with one JSON line of the figures')
    parser.add_argument('--tasks', nargs='*', default=TASKS, choices=TASKS)
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--steps', type=int, default=2000)
    parser.add_argument('--stability', type=int, metavar='N', default=0,
                        help='instead: count unstable episodes over N random bodies on every task')
    args = parser.parse_args(argv)

    if args.stability:
        result = stability(args.stability, args.tasks)
        if args.json:
            print(json.dumps(result))
        return

    physics = sim.PHYSICS
    print(f'physics: {physics.substeps} substeps of {sim.ENV_DT / physics.substeps:.2e} s per env step, '
          f'{physics.iterations} solver iterations; median of {args.runs} x {args.steps} steps')
    print(f'{"task":24s}' + ''.join(f'{name:>15s}' for name in BODIES))
    result = {}
    for task in args.tasks:
        row = []
        for name, body in BODIES.items():
            sps = statistics.median(steps_per_second(task, body, args.steps, seed=r) for r in range(args.runs))
            result[f'{task}/{name}'] = round(sps)
            row.append(sps)
        result[task] = round(row[0])
        print(f'{task:24s}' + ''.join(f'{v:15.0f}' for v in row), flush=True)
    result['substeps'] = physics.substeps
    if args.json:
        print(json.dumps(result))


if __name__ == '__main__':
    main()
