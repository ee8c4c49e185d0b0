#!/usr/bin/env python3
"""Is the open-loop fitness's ceiling at a task's first obstacle EvoGym's too, or only our simulator's?

Replays, in our simulator, the bodies and open-loop gaits of a file that ``lab/scripts/evogym_measure.py
gait-search`` measured in EvoGym, and prints per body, for both simulators: the best return over the
gaits, the furthest x (voxels) that best gait's robot reached, and the furthest any gait reached.

    /tmp/evogym-venv/bin/python lab/scripts/evogym_measure.py gait-search UpStepper-v0 --out evo-up.json
    source pgde_ws/install/setup.bash && source .venv/bin/activate
    python lab/scripts/open_loop_ceiling.py evo-up.json [--json] [--extra-gaits N]

``--extra-gaits N``: N more random gaits (seed 1) per body in ours alone, and the furthest x any of them reached:
whether a gait of the family climbs the obstacle where the file's few did not.

Then, for files that record x displacements, every (body, gait) pair in both simulators, over all pairs and per
bin of the gait's period: rank agreement, scale and mean return, as bench_fidelity reads the reference (whose
gaits are another family, 12-50 steps); ``gait-search --period-range`` draws the short periods the evaluator's
fits end at (lab/results/calibration/short-periods/).
"""

import argparse
import json
import sys
from pathlib import Path

import gymnasium
import numpy as np
from scipy.stats import spearmanr

import pgde_evaluator.tasks  # noqa: F401  (registers the pgde/* tasks)
from pgde_evaluator.episodes import rollout
from pgde_evaluator.open_loop import T_MAX, T_MIN, PeriodicGait
from pgde_evaluator.sim import VOXEL

sys.path.insert(0, str(Path(__file__).resolve().parent))   # the sibling script, also when loaded by path (tests)
from fidelity_ceiling import scale_on_top  # noqa: E402


class FurthestX(gymnasium.Wrapper):
    """Keeps the largest x (voxels) the robot's centre of mass reaches after any step, and its x displacement."""

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self.x_max, self.x_start = -np.inf, self._x()
        self.dx, self.steps = 0.0, 0
        return out

    def step(self, action):
        out = self.env.step(action)
        self.x_max = max(self.x_max, self._x())
        self.dx = self._x() - self.x_start
        self.steps += 1
        return out

    def _x(self):
        return float(self.env.unwrapped.com()[0]) / VOXEL


def replay(task, body, z):
    env = FurthestX(gymnasium.make(f'pgde/{task}', body=body))
    total = rollout(env, PeriodicGait(body, z), seed=0)
    env.close()
    return {'return': total, 'x_max': env.x_max, 'dx': env.dx, 'steps': env.steps}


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
    return {'best_return': best['return'], 'x_max_of_best': best['x_max'],
            'x_max_any': max(r['x_max'] for r in per_gait)}


def compare(data, extra_gaits=0):
    """Per body of a gait-search file: EvoGym's summary (from the file) and ours (replayed now), and with
    ``extra_gaits`` the furthest x of that many more random gaits in ours.  Raises ValueError when the file's
    gaits are not PeriodicGait's formula."""
    gaits = np.array(data['gaits'])
    check_gaits(np.array(data['bodies'][0]), gaits, data['first_actions'])
    extra = np.random.default_rng(1).random((extra_gaits, 4))
    rows = []
    for i, (body, evogym) in enumerate(zip(data['bodies'], data['results'])):
        ours = [replay(data['task'], np.array(body), z) for z in gaits]
        row = {'body': 'speed_bot' if i == 0 else f'sampled{i}', 'evogym': summary(evogym), 'ours': summary(ours),
               'pairs': [{'period': float(PeriodicGait(np.array(body), z).period), 'ours': o, 'evogym': e}
                         for z, o, e in zip(gaits, ours, evogym)]}
        if extra_gaits:
            row['ours_extra_x_max_any'] = max(replay(data['task'], np.array(body), z)['x_max'] for z in extra)
        rows.append(row)
    return rows


# Bins of a gait's period in env steps: the evaluator's fits end mostly below 12 steps, the calibration
# reference's shortest gait period (colwave12; lab/results/calibration/short-periods/ measures shorter ones).
PERIOD_BINS = (T_MIN, 8.0, 10.0, 14.0, T_MAX)
TOP_SHARE = 0.1    # the pairs that ours moves farthest: what selection on our simulator picks


def pair_figures(pairs) -> dict:
    """Ours against EvoGym over (body, gait) pairs, as bench_fidelity reads the reference: Spearman's rho of x
    displacement and of return, the scale (mean |dx| ours / EvoGym), the mean returns, and the scale on the
    tenth of the pairs that ours moves farthest."""
    if len(pairs) < 3:
        return {'n': len(pairs)}
    ours_dx, evogym_dx = (np.array([p[side]['dx'] for p in pairs]) for side in ('ours', 'evogym'))
    return {'n': len(pairs), 'rho_dx': float(spearmanr(ours_dx, evogym_dx)[0]),
            'rho_return': float(spearmanr([p['ours']['return'] for p in pairs],
                                          [p['evogym']['return'] for p in pairs])[0]),
            'scale': float(np.abs(ours_dx).mean() / np.abs(evogym_dx).mean()),
            'scale_top': scale_on_top(np.abs(ours_dx), np.abs(evogym_dx), TOP_SHARE),
            'return_ours': float(np.mean([p['ours']['return'] for p in pairs])),
            'return_evogym': float(np.mean([p['evogym']['return'] for p in pairs]))}


def by_period(rows) -> list:
    """pair_figures over all pairs whose episodes ended at the same step in both simulators (EvoGym ends one
    early where its solver goes unstable), then per bin of the gait's period (PERIOD_BINS); ``ended_apart``
    counts the pairs left out."""
    pairs = [p for row in rows for p in row['pairs']]

    def figures(cell):
        same = [p for p in cell if p['ours']['steps'] == p['evogym']['steps']]
        return dict(pair_figures(same), ended_apart=len(cell) - len(same))
    table = [dict(figures(pairs), period_from=T_MIN, period_to=T_MAX)]
    for lo, hi in zip(PERIOD_BINS[:-1], PERIOD_BINS[1:]):
        cell = [p for p in pairs if lo <= p['period'] < hi or (hi == T_MAX and p['period'] == hi)]
        table.append(dict(figures(cell), period_from=lo, period_to=hi))
    return table


def print_by_period(table) -> None:
    print(f"\nevery (body, gait) pair, ours vs EvoGym, by the gait's period (env steps); top: the {TOP_SHARE:.0%} "
          'of pairs ours moves farthest')
    print(f"{'period':>14} {'pairs':>5} {'ended apart':>11} {'rho_dx':>7} {'rho_return':>10} {'scale':>6} "
          f"{'scale top':>9} {'return ours':>11} {'EvoGym':>7}")
    for c in table:
        span = f"{c['period_from']:.0f}-{c['period_to']:.0f}"
        if 'rho_dx' not in c:
            print(f"{span:>14} {c['n']:>5} {c['ended_apart']:>11}")
            continue
        print(f"{span:>14} {c['n']:>5} {c['ended_apart']:>11} {c['rho_dx']:>7.3f} {c['rho_return']:>10.3f} "
              f"{c['scale']:>6.3f} {c['scale_top']:>9.3f} {c['return_ours']:>11.3f} {c['return_evogym']:>7.3f}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('file', help="lab/scripts/evogym_measure.py gait-search's output")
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
              + (f"   {args.extra_gaits} more gaits, any x_max {row['ours_extra_x_max_any']:.1f}"
                 if args.extra_gaits else ''))
    # files measured before gait-search recorded x displacements have returns and furthest x only
    periods = by_period(rows) if all('dx' in p['evogym'] for row in rows for p in row['pairs']) else None
    if periods:
        print_by_period(periods)
    if args.json:
        print(json.dumps({'task': data['task'], 'bodies': rows, 'by_period': periods}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
