#!/usr/bin/env python3
"""Is the open-loop fitness's ceiling at a task's first obstacle EvoGym's too, or only our simulator's?

Replays, in our simulator, the bodies and open-loop gaits of a file that ``tools/evogym_measure.py
gait-search`` measured in EvoGym, and prints per body, for both simulators: the best return over the
gaits, the furthest x (voxels) that best gait's robot reached, and the furthest any gait reached.

    /tmp/evogym-venv/bin/python tools/evogym_measure.py gait-search UpStepper-v0 --out evo-up.json
    source pgde_ws/install/setup.bash && source .venv/bin/activate
    python tools/open_loop_ceiling.py evo-up.json [--json] [--extra-gaits N]

``--extra-gaits N``: N more random gaits (seed 1) per body in ours alone, and the furthest x any of them reached:
whether a gait of the family climbs the obstacle where the file's few did not.
"""

import argparse
import json
import sys
from pathlib import Path

import gymnasium
import numpy as np

import pgde_evaluator.tasks  # noqa: F401  (registers the pgde/* tasks)
from pgde_evaluator.episodes import rollout
from pgde_evaluator.open_loop import PeriodicGait
from pgde_evaluator.sim import VOXEL


class FurthestX(gymnasium.Wrapper):
    """Keeps the largest x (voxels) the robot's centre of mass reaches after any step."""

    def reset(self, **kwargs):
        self.x_max = -np.inf
        return self.env.reset(**kwargs)

    def step(self, action):
        out = self.env.step(action)
        self.x_max = max(self.x_max, float(self.env.unwrapped.com()[0]) / VOXEL)
        return out


def replay(task, body, z):
    env = FurthestX(gymnasium.make(f'pgde/{task}', body=body))
    total = rollout(env, PeriodicGait(body, z), seed=0)
    env.close()
    return {'return': total, 'x_max': env.x_max}


def check_gaits(body, gaits, first_actions):
    """Raises ValueError unless the EvoGym side drew our PeriodicGait for each gait (its first actions on
    ``body``): evogym_measure.py keeps its own copy of the formula, since it runs where ours is not installed."""
    for z, actions in zip(gaits, first_actions):
        gait = PeriodicGait(body, np.asarray(z))
        if not np.allclose([gait(None) for _ in actions], actions, atol=1e-5):
            raise ValueError("the EvoGym side's gaits are not PeriodicGait's formula (evogym_measure.py and "
                             'open_loop.py differ)')


def summary(per_gait):
    best = max(per_gait, key=lambda r: r['return'])
    return {'best_return': best['return'], 'x_max_of_best': best['x_max'], 'x_max_any': max(r['x_max'] for r in per_gait)}


def compare(data, extra_gaits=0):
    """Per body of a gait-search file: EvoGym's summary (from the file) and ours (replayed now), and with
    ``extra_gaits`` the furthest x of that many more random gaits in ours.  Raises ValueError when the file's
    gaits are not PeriodicGait's formula."""
    gaits = np.array(data['gaits'])
    check_gaits(np.array(data['bodies'][0]), gaits, data['first_actions'])
    extra = np.random.default_rng(1).random((extra_gaits, 4))
    rows = []
    for i, (body, evogym) in enumerate(zip(data['bodies'], data['results'])):
        row = {'body': 'speed_bot' if i == 0 else f'sampled{i}', 'evogym': summary(evogym),
               'ours': summary([replay(data['task'], np.array(body), z) for z in gaits])}
        if extra_gaits:
            row['ours_extra_x_max_any'] = max(replay(data['task'], np.array(body), z)['x_max'] for z in extra)
        rows.append(row)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('file', help="tools/evogym_measure.py gait-search's output")
    parser.add_argument('--json', action='store_true', help='print the table as one JSON object last')
    parser.add_argument('--extra-gaits', type=int, default=0, metavar='N', help='N more random gaits in ours alone')
    args = parser.parse_args(argv)
    data = json.loads(Path(args.file).read_text())
    try:
        rows = compare(data, args.extra_gaits)
    except ValueError as err:
        sys.exit(f'{args.file}: {err}')
    print(f"{data['task']}: {len(data['gaits'])} gaits per body, reset(seed=0), whole episodes; x in voxels")
    print(f"{'body':<10} {'EvoGym best':>11} {'its x_max':>9} {'any x_max':>9}   {'ours best':>9} {'its x_max':>9} "
          f"{'any x_max':>9}")
    for row in rows:
        e, o = row['evogym'], row['ours']
        print(f"{row['body']:<10} {e['best_return']:>11.3f} {e['x_max_of_best']:>9.1f} {e['x_max_any']:>9.1f}   "
              f"{o['best_return']:>9.3f} {o['x_max_of_best']:>9.1f} {o['x_max_any']:>9.1f}"
              + (f"   {args.extra_gaits} more gaits, any x_max {row['ours_extra_x_max_any']:.1f}" if args.extra_gaits else ''))
    if args.json:
        print(json.dumps({'task': data['task'], 'bodies': rows}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
