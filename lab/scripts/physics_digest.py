#!/usr/bin/env python3
"""Do two versions of pgde_evaluator simulate the same physics, bit for bit?  One digest of fixed episodes.

One hash over every state, observation and reward of a fixed set of episodes: the same digest from two
versions of pgde_evaluator means that they simulate the same physics, bit for bit, on these episodes.

    python lab/scripts/physics_digest.py [--steps 300] [--tasks Walker-v0 ...]
    # the sources, not the install:
    PYTHONPATH=pgde_ws/src/pgde_evaluator:$PYTHONPATH python lab/scripts/physics_digest.py

bench_sim's three bodies (full mixed 5x5, sparse walker, speed_bot) on each task, reset with seed 3, random
actions of a generator seeded 5, ``--steps`` env steps each (an episode that ends is reset and goes on); the
digest covers each step's observation, reward and the whole simulator state (every point and rigid body).
A change meant to be a pure speed-up (the fingerprint changes, every fitness must not) is checked with it
against the revision before: run it once in a checkout of each (docs/simulator.md, "Measured speed").
"""

import argparse
import hashlib
import sys

import gymnasium
import numpy as np

import pgde_evaluator
from pgde_evaluator import bench_sim, sim
from pgde_evaluator.evaluation import simulator_fingerprint

# the reference file's six tasks: every kind of world (flat, steps, deck, box)
TASKS = ('Walker-v0', 'Pusher-v0', 'BridgeWalker-v0', 'UpStepper-v0', 'DownStepper-v0', 'ObstacleTraverser-v0')


def digest(tasks, steps: int) -> str:
    h = hashlib.sha256()
    for task in tasks:
        for body in bench_sim.BODIES.values():
            env = gymnasium.make(f'pgde/{task}', body=body)
            env.reset(seed=3)
            rng = np.random.default_rng(5)
            for _ in range(steps):
                action = rng.uniform(sim.ACTION_LOW, sim.ACTION_HIGH, env.action_space.shape[0]).astype(np.float32)
                obs, reward, terminated, truncated, _ = env.step(action)
                for part in (obs, np.float64(reward), env.unwrapped.sim.state):
                    h.update(part.tobytes())
                if terminated or truncated:
                    h.update(b'end')
                    env.reset()
    return h.hexdigest()[:32]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--steps', type=int, default=300, help='env steps per body and task (default 300)')
    p.add_argument('--tasks', nargs='+', default=list(TASKS), help='tasks (default: the reference file\'s six)')
    args = p.parse_args(argv)
    if args.steps < 1:
        p.error('--steps must be >= 1')
    print(f'pgde_evaluator from {pgde_evaluator.__file__}, fingerprint {simulator_fingerprint()}', file=sys.stderr)
    print(digest(args.tasks, args.steps))
    return 0


if __name__ == '__main__':
    sys.exit(main())
