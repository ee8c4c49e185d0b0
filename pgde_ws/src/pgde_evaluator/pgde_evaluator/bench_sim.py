"""Simulator benchmark: env steps/s per task, single process, random actions.

    python -m pgde_evaluator.bench_sim [--json] [--tasks Walker-v0 ...] [--runs 3] [--steps 2000]
    python -m pgde_evaluator.bench_sim --batch 1 16 64 [--json]   # batched worlds (TaskBatch) per batch size
    python -m pgde_evaluator.bench_sim --stability 1000     # unstable episodes over N random bodies

With --batch: env steps/s of K worlds of one body stepped as one batch (tasks.TaskBatch: observations,
rewards, terminations; a world whose episode ends starts again), for speed_bot and the full mixed 5x5 on
Walker-v0 and on BridgeWalker-v0, each batch size's ratio to batch 1 (measured in the same run, the sizes
alternating), and how much of the time is Chipmunk's own step (``cpSpaceStep``, timed in a second, instrumented
run): the limit of any design on pymunk.  ``x chipmunk`` is the time per env step over Chipmunk's alone, so a
batch is at most batch 1's ``x chipmunk`` times faster than batch 1.

Each figure is the median of ``--runs`` runs of ``--steps`` env steps through ``gymnasium.make`` (the
wrappers PPO sees; resets at episode ends included), actions drawn beforehand so that only the env is
timed.  Time is this process's CPU time (one thread), so figures from a shared machine stay comparable.  With --json
the last line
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

from . import chipmunk_io, sim
from .tasks import TASKS, task_class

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


BATCH_CASES = (('Walker-v0', 'speed_bot'), ('Walker-v0', 'full_mixed'), ('BridgeWalker-v0', 'speed_bot'),
               ('BridgeWalker-v0', 'full_mixed'))


def batch_steps_per_second(task: str, body: np.ndarray, n_worlds: int, steps: int, seed: int = 0,
                           chipmunk_clock: list | None = None) -> float:
    """Env steps/s (process time) of ``n_worlds`` worlds of ``body`` in one TaskBatch, about ``steps`` env steps in
    all; with ``chipmunk_clock`` ([seconds]) the time inside Chipmunk's step is added to it (an instrumented run:
    its own steps/s are not the figure)."""
    tasks = task_class(task)(body, n_worlds)
    rounds = max(1, steps // n_worlds)
    actions = np.random.default_rng(seed).uniform(sim.ACTION_LOW, sim.ACTION_HIGH,
                                                  (rounds, n_worlds, tasks.n_actuators))
    lengths = np.zeros(n_worlds, dtype=np.int64)
    step = chipmunk_io.space_step
    if chipmunk_clock is not None:
        def timed_step(space, dt):
            t = time.process_time()
            step(space, dt)
            chipmunk_clock[0] += time.process_time() - t
        chipmunk_io.space_step = timed_step
    try:
        t0 = time.process_time()
        for a in actions:
            _, _, terminated = tasks.step(a)
            lengths += 1
            for k in np.flatnonzero(terminated | (lengths >= tasks.max_steps)).tolist():
                tasks.reset_world(k)
                lengths[k] = 0
        return rounds * n_worlds / (time.process_time() - t0)
    finally:
        chipmunk_io.space_step = step


def batch_table(sizes, runs: int, steps: int) -> dict:
    """bench_sim --batch: steps/s per batch size and case, ratios to the first size, Chipmunk's share.  The sizes
    alternate within each of the ``runs`` rounds, so that a change of the machine's speed meets them all alike;
    each figure is the median over the rounds."""
    out = {}
    print(f'median of {runs} rounds of ~{steps} env steps, the batch sizes alternating; ratio to batch {sizes[0]}; '
          f'chipmunk = share of the time in Chipmunk\'s step (an instrumented run); x chipmunk = 1 / that share')
    print(f'{"task/body":30s} {"batch":>6s} {"steps/s":>9s} {"ratio":>6s} {"chipmunk":>9s} {"x chipmunk":>10s}')
    for task, name in BATCH_CASES:
        body = BODIES[name]
        batch_steps_per_second(task, body, 2, 20)          # warm-up: the kernels compiled or loaded, caches filled
        sps, share = {k: [] for k in sizes}, {k: [] for k in sizes}
        for r in range(runs):
            for k in sizes:
                sps[k].append(batch_steps_per_second(task, body, k, steps, seed=r))
                clock = [0.0]
                t0 = time.process_time()
                batch_steps_per_second(task, body, k, steps, seed=r, chipmunk_clock=clock)
                share[k].append(clock[0] / (time.process_time() - t0))
        base = statistics.median(sps[sizes[0]])
        for k in sizes:
            rate, part = statistics.median(sps[k]), statistics.median(share[k])
            row = dict(steps_per_s=round(rate), ratio=round(rate / base, 2), chipmunk_share=round(part, 3),
                       over_chipmunk=round(1.0 / part, 2))
            out[f'{task}/{name}/batch{k}'] = row
            print(f'{task + "/" + name:30s} {k:6d} {rate:9.0f} {row["ratio"]:6.2f} {part:9.1%} '
                  f'{row["over_chipmunk"]:10.2f}', flush=True)
    return out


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
    parser.add_argument('--batch', type=int, nargs='+', metavar='K',
                        help='instead: batched worlds at these batch sizes (the first is the ratios\' base)')
    parser.add_argument('--stability', type=int, metavar='N', default=0,
                        help='instead: count unstable episodes over N random bodies on every task')
    args = parser.parse_args(argv)

    if args.batch:
        if min(args.batch) < 1:
            parser.error('--batch sizes must be >= 1')
        result = batch_table(args.batch, args.runs, args.steps)
        if args.json:
            print(json.dumps(result))
        return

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
