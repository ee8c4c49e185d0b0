#!/usr/bin/env python3
"""Speed of the simulator against its own earlier version, in one process, as a ratio.

    python tools/sim_speed_ratio.py REV [--repeats 5] [--steps 1000]

Loads pgde_evaluator/sim.py as it was at git revision REV beside the present one and steps the same
bodies (bench_sim's three) with the same random actions, alternately, on Walker-v0's terrain, timing
CPU time of World.step only.  Prints each model's steps/s (medians over the repeats) and present/REV.
On a machine whose speed drifts between runs (this project's, by +-25 %), the ratio is the figure to
trust; bench_sim's absolute figures are not.  Run it in the project's environment
(``source pgde_ws/install/setup.bash``).
"""

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pgde_evaluator import bench_sim, sim
from pgde_evaluator.terrain import load_world

SIM_PATH = 'pgde_ws/src/pgde_evaluator/pgde_evaluator/sim.py'


def load_sim_at(rev: str):
    """sim.py at ``rev`` as a module of its own (it imports only pgde_core, pymunk and numpy)."""
    source = subprocess.run(['git', 'show', f'{rev}:{SIM_PATH}'], check=True, capture_output=True, text=True,
                            cwd=Path(__file__).resolve().parent.parent).stdout
    path = Path(tempfile.mkdtemp()) / 'sim_at_rev.py'
    path.write_text(source)
    spec = importlib.util.spec_from_file_location('sim_at_rev', path)
    module = importlib.util.module_from_spec(spec)
    sys.modules['sim_at_rev'] = module      # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('rev', help='git revision of the baseline, e.g. f7dcec0 or HEAD~3')
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--steps', type=int, default=1000)
    args = parser.parse_args(argv)
    models = {args.rev: load_sim_at(args.rev), 'present': sim}
    terrain = load_world('Walker-v0').terrain_boxes()
    for name, body in bench_sim.BODIES.items():
        seconds = {label: [] for label in models}
        for repeat in range(args.repeats):
            for label, model in models.items():
                world = model.World(model.crop(body), (1, 1), terrain_boxes=terrain)
                actions = np.random.default_rng(repeat).uniform(0.6, 1.6, (args.steps, world.n_actuators))
                t0 = time.process_time()
                for action in actions:
                    world.step(action)
                seconds[label].append(time.process_time() - t0)
        base, now = np.median(seconds[args.rev]), np.median(seconds['present'])
        print(f'{name:14s} {args.rev} {args.steps / base:7.0f} steps/s   present {args.steps / now:7.0f} steps/s'
              f'   present/{args.rev} {base / now:.2f}')


if __name__ == '__main__':
    main()
