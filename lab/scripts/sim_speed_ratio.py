#!/usr/bin/env python3
"""How fast is the simulator against its own earlier version?  The ratio, measured in one process.

    python lab/scripts/sim_speed_ratio.py REV [--repeats 5] [--steps 1000]

Loads pgde_evaluator/sim.py (and the kernels it imports) as it was at git revision REV beside the
present one and steps the same bodies (bench_sim's three) with the same random actions, alternately, on
Walker-v0's terrain, timing CPU time of World.step only, after one untimed run of each (numba compiles).
Prints each model's steps/s (medians over the repeats) and present/REV.  On a machine whose speed drifts
between runs (this project's, by +-25 %), the ratio is the figure to trust; bench_sim's absolute figures are
not.  Run it in the project's environment (``source pgde_ws/install/setup.bash``).
"""

import argparse
import importlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pgde_evaluator import bench_sim, sim
from pgde_evaluator.terrain import load_world

PACKAGE_PATH = 'pgde_ws/src/pgde_evaluator/pgde_evaluator'
# sim.py and what it imports from its package (kernels since 45a9222, chipmunk_io since the batched worlds)
SIM_MODULES = ('sim.py', 'kernels.py', 'chipmunk_io.py')


def load_sim_at(rev: str):
    """sim.py at ``rev`` as a module of its own, in a package of its own beside the modules it imports
    from pgde_evaluator (those of ``SIM_MODULES`` that exist at ``rev``; otherwise only pgde_core, pymunk,
    numpy and numba)."""
    root = Path(__file__).resolve().parents[2]
    package = Path(tempfile.mkdtemp()) / 'sim_at_rev'
    package.mkdir()
    (package / '__init__.py').write_text('')
    for name in SIM_MODULES:
        shown = subprocess.run(['git', 'show', f'{rev}:{PACKAGE_PATH}/{name}'], capture_output=True, text=True,
                               cwd=root)
        if shown.returncode == 0:
            (package / name).write_text(shown.stdout)
        elif name == 'sim.py':
            raise SystemExit(f'no {PACKAGE_PATH}/sim.py at {rev}: {shown.stderr.strip()}')
    sys.path.insert(0, str(package.parent))
    try:
        return importlib.import_module('sim_at_rev.sim')
    finally:
        sys.path.pop(0)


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
        for repeat in range(-1, args.repeats):     # repeat -1 untimed: numba compiles a model's loops on first use
            for label, model in models.items():
                world = model.World(model.crop(body), (1, 1), terrain_boxes=terrain)
                actions = np.random.default_rng(max(repeat, 0)).uniform(0.6, 1.6, (args.steps, world.n_actuators))
                t0 = time.process_time()
                for action in actions:
                    world.step(action)
                if repeat >= 0:
                    seconds[label].append(time.process_time() - t0)
        base, now = np.median(seconds[args.rev]), np.median(seconds['present'])
        print(f'{name:14s} {args.rev} {args.steps / base:7.0f} steps/s   present {args.steps / now:7.0f} steps/s'
              f'   present/{args.rev} {base / now:.2f}')


if __name__ == '__main__':
    main()
