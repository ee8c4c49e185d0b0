#!/usr/bin/env python3
"""Do the bodies that evolution chose in our simulator rank the same in EvoGym?

The reference (bench_fidelity) measures our simulator on random bodies; a benchmark's result rests on
the bodies its methods end with.  This takes each finished run's final best body from a bench's bags and
plays it, in both simulators, under the same open-loop gaits: the gait our evaluator fitted to it (the
fit is repeated with the run's own evaluation seed, and its fitness checked against the bag's) and
``--random-gaits`` random gaits shared by every body.

    source pgde_ws/install/setup.bash && source .venv/bin/activate
    python lab/scripts/evolved_in_evogym.py export runs/bench-standard --task Pusher-v0 --out evolved.json
    /tmp/evogym-venv/bin/python lab/scripts/evogym_measure.py gaits evolved.json --out evolved-evogym.json
    /tmp/evogym-venv/bin/python lab/scripts/evogym_measure.py fit evolved.json --out evolved-evogym-fit.json
    python lab/scripts/evolved_in_evogym.py compare evolved.json evolved-evogym.json \
        --fit evolved-evogym-fit.json [--json]

``export`` also evaluates each body once more in ours at another seed: our evaluator's agreement with itself
on these bodies is the yardstick for EvoGym's.  ``compare`` prints per body the return in both simulators
under the fitted gait and under the best of the random gaits, and (``--fit``) the fitness our open-loop
evaluator gives the body on EvoGym's env (the same fitter, seed and steps as the bench's evaluation: what the
bench would have recorded in EvoGym) with the return in ours of the gait that fit chose (compare plays it, a
few seconds); Spearman's rho over the bodies for each; each method's mean of each; and both fitted gaits'
returns by the gait's period.
"""

import argparse
import json
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import List, Optional

import numpy as np
from scipy.stats import spearmanr

sys.path.insert(0, str(Path(__file__).resolve().parent))   # the sibling script, also when loaded by path (tests)
from open_loop_ceiling import PERIOD_BINS, check_gaits, replay  # noqa: E402
from reevaluate_bests import REPEAT_SEED_OFFSET, evaluate_again, finished_runs  # noqa: E402
from pgde_evaluator.evaluation import evaluate_body
from pgde_evaluator.open_loop import T_MAX, T_MIN, PeriodicGait
from pgde_bench.presets import task_id
from pgde_core import ACTUATORS, V_ACT


def gait_numbers(body, gait: PeriodicGait) -> np.ndarray:
    """The four numbers z of a fitted PeriodicGait (it keeps only its period and phases): the period from
    its formula, the three phase slopes by least squares; raises ValueError unless z redraws the gait."""
    rows, cols = np.nonzero(np.isin(body, ACTUATORS))
    vertical = (body[rows, cols] == V_ACT).astype(float)
    slopes = np.linalg.lstsq(np.stack([cols, rows, vertical], 1).astype(float), gait.phase, rcond=None)[0]
    z = np.array([np.log(gait.period / T_MIN) / np.log(T_MAX / T_MIN), slopes[0] / (2 * np.pi) + 0.5,
                  slopes[1] / (2 * np.pi) + 0.5, slopes[2] / (2 * np.pi)])
    again = PeriodicGait(body, z)
    if not (np.isclose(again.period, gait.period) and np.allclose(again.phase, gait.phase, atol=1e-9)):
        raise ValueError('the fitted gait is not of PeriodicGait\'s formula')
    return z


# How far the fit repeated here may be from the bag's fitness (relative): equal where the bag was recorded, but a
# bag of an evaluator before sha256:e5ecc3b36cf9d856 refitted on another kind of CPU differs in the last bits, and
# by up to 0.2 % on a few bodies whose fit took another turn (docs/evaluator.md, "Determinism"); another seed
# or simulator moves a fitness by tenths.
REFIT_TOLERANCE = 0.01

def export(args) -> dict:
    random_gaits = np.random.default_rng(args.seed).random((args.random_gaits, 4))
    runs, bodies, gaits, ours, repeats = [], [], [], [], []
    for method, seed, best, fitness, mode, steps in finished_runs(Path(args.bench_out), args.task):
        if mode != 'open_loop':
            raise ValueError(f'{method} seed {seed} was evaluated by {mode}, not open_loop')
        body = np.asarray(best.body)
        outcome = evaluate_body(body, task=task_id(args.task), mode=mode, steps=steps, seed=best.seed)
        if abs(outcome.fitness - fitness) > REFIT_TOLERANCE * max(1.0, abs(fitness)):
            raise ValueError(f'{method} seed {seed}: the fit gives {outcome.fitness}, the bag says {fitness}')
        own = np.vstack([gait_numbers(body, outcome.controller), random_gaits])
        repeats.append(evaluate_again(body, args.task, mode, steps, best.seed))
        runs.append({'method': method, 'seed': seed, 'fitness': fitness, 'eval_seed': int(best.seed),
                     'mode': mode, 'steps': steps})
        bodies.append(body.tolist())
        gaits.append(own.tolist())
        ours.append([replay(args.task, body, z) for z in own])
        print(f'{args.task}: {method} seed {seed}: fitness {fitness:.3f}, fitted gait {ours[-1][0]["return"]:.3f} '
              f'from reset(seed=0)', flush=True)
    if not runs:
        raise ValueError(f'no finished run of {args.task} under {args.bench_out}')
    data = {'task': args.task, 'bench': str(args.bench_out), 'random_gait_seed': args.seed, 'runs': runs,
            'bodies': bodies, 'gaits': gaits, 'ours': ours, 'repeat_fitness': repeats,
            'note': "gaits[i][0] is the gait our evaluator fitted to body i, the rest random; ours: replayed "
                    "from reset(seed=0), whole episodes; repeat_fitness: our evaluation again at eval_seed + "
                    f"{REPEAT_SEED_OFFSET}"}
    Path(args.out).write_text(json.dumps(data))
    return data


def evogym_fits_in_ours(ours: dict, fitted_in_evogym: dict) -> List[float]:
    """The return in ours of the gait that the fit on EvoGym's env chose for each body (evogym_measure.py fit
    records it): beside that fit's fitness, whether EvoGym scores a body lower for its physics (the same gait
    goes farther here) or for its search (the gait it found is worse here too)."""
    returns = []
    for body, result in zip(ours['bodies'], fitted_in_evogym['results']):
        body = np.array(body)
        gait = SimpleNamespace(period=result['period'], phase=np.array(result['phase']))
        returns.append(replay(ours['task'], body, gait_numbers(body, gait))['return'])
    return returns


def compare(ours: dict, evogym: dict, fitted_in_evogym: Optional[dict] = None, leave_out=(),
            evogym_fits_ours: Optional[List[float]] = None) -> dict:
    """Per body and per method, both simulators; with ``fitted_in_evogym`` (evogym_measure.py fit's output)
    also the fitness our evaluator gives each body on EvoGym's env, and (``evogym_fits_ours``, see
    evogym_fits_in_ours) the return of that fit's gait in ours; the runs of the methods in ``leave_out`` are
    left out.  Raises ValueError when the files do not belong together."""
    if evogym['task'] != ours['task'] or len(evogym['results']) != len(ours['bodies']):
        raise ValueError('the EvoGym file is not of these bodies (task or count differ; was it finished?)')
    for body, own, actions in zip(ours['bodies'], ours['gaits'], evogym['first_actions']):
        check_gaits(np.array(body), own, actions)
    if fitted_in_evogym is not None and (fitted_in_evogym['task'] != ours['task']
                                         or fitted_in_evogym['runs'] != ours['runs']):
        raise ValueError('the EvoGym fit file is not of these runs (task or runs differ; was it finished?)')
    rows = []
    for i, (run, mine, theirs) in enumerate(zip(ours['runs'], ours['ours'], evogym['results'])):
        rows.append(dict(run, fitted_ours=mine[0]['return'], fitted_evogym=theirs[0]['return'],
                         random_ours=max(r['return'] for r in mine[1:]) if len(mine) > 1 else float('nan'),
                         random_evogym=max(r['return'] for r in theirs[1:]) if len(theirs) > 1 else float('nan'),
                         fitness_evogym=(fitted_in_evogym['results'][i]['fitness'] if fitted_in_evogym
                                         else float('nan')),
                         fitness_repeat=ours['repeat_fitness'][i],
                         evogym_fit_ours=evogym_fits_ours[i] if evogym_fits_ours else float('nan'),
                         fitted_period=float(PeriodicGait(np.array(ours['bodies'][i]),
                                                          np.asarray(ours['gaits'][i][0])).period),
                         evogym_fit_period=(fitted_in_evogym['results'][i].get('period', float('nan'))
                                            if fitted_in_evogym else float('nan'))))
    rows = [r for r in rows if r['method'] not in leave_out]

    def rho(a, b):
        return float(spearmanr([r[a] for r in rows], [r[b] for r in rows])[0]) if len(rows) > 2 else float('nan')
    methods = {}
    for r in rows:
        methods.setdefault(r['method'], []).append(r)
    per_method = {m: {k: float(np.mean([r[k] for r in rs])) for k in FIGURES} | {'n': len(rs)}
                  for m, rs in methods.items()}
    return {'task': ours['task'], 'bodies': rows, 'per_method': per_method, 'by_period': by_period(rows),
            'rho_fitted': rho('fitted_ours', 'fitted_evogym'), 'rho_random_best': rho('random_ours', 'random_evogym'),
            'rho_fitness': rho('fitness', 'fitness_evogym'), 'rho_fitness_repeat': rho('fitness', 'fitness_repeat'),
            'rho_evogym_fit': rho('evogym_fit_ours', 'fitness_evogym')}


# (name, period, return in ours, return in EvoGym) of the two fitted gaits each body has
FITTED_GAITS = (('fitted in ours', 'fitted_period', 'fitted_ours', 'fitted_evogym'),
                ('fitted in EvoGym', 'evogym_fit_period', 'evogym_fit_ours', 'fitness_evogym'))


def by_period(rows) -> list:
    """Per fitted gait and bin of its period: how many bodies, and their mean return in each simulator."""
    table = []
    for name, period, in_ours, in_evogym in FITTED_GAITS:
        for lo, hi in zip(PERIOD_BINS[:-1], PERIOD_BINS[1:]):
            cell = [r for r in rows if lo <= r[period] < hi or (hi == T_MAX and r[period] == hi)]
            table.append({'gait': name, 'period_from': lo, 'period_to': hi, 'n': len(cell),
                          'ours': float(np.mean([r[in_ours] for r in cell])) if cell else float('nan'),
                          'evogym': float(np.mean([r[in_evogym] for r in cell])) if cell else float('nan')})
    return table


FIGURES = ('fitness', 'fitness_repeat', 'fitness_evogym', 'evogym_fit_ours', 'fitted_ours', 'fitted_evogym',
           'random_ours', 'random_evogym')


def print_comparison(result: dict) -> None:
    print(f"{result['task']}: each finished run's final best body; returns from reset(seed=0), whole episodes")
    header = (f"{'fitness: ours':>13} {'again':>6} {'EvoGym':>7} | {'fitted gait: ours':>17} {'EvoGym':>7} | "
              f"{'EvoGym-fitted gait: ours':>24} | {'best random gait: ours':>22} {'EvoGym':>7}")

    def figures(r):
        return (f"{r['fitness']:>13.3f} {r['fitness_repeat']:>6.3f} {r['fitness_evogym']:>7.3f} | "
                f"{r['fitted_ours']:>17.3f} {r['fitted_evogym']:>7.3f} | {r['evogym_fit_ours']:>24.3f} | "
                f"{r['random_ours']:>22.3f} {r['random_evogym']:>7.3f}")
    print(f"{'method':<18} {'seed':>4} {header}")
    for r in result['bodies']:
        print(f"{r['method']:<18} {r['seed']:>4} {figures(r)}")
    print(f"\nSpearman rho over the bodies, ours vs EvoGym: fitness (our evaluator on each) "
          f"{result['rho_fitness']:.3f}, "
          f"the gait fitted in ours {result['rho_fitted']:.3f}, the best random gait {result['rho_random_best']:.3f}; "
          f"the gait fitted in EvoGym {result['rho_evogym_fit']:.3f}; "
          f"ours vs ours at another evaluation seed ('again'): {result['rho_fitness_repeat']:.3f}")
    print(f"\n{'method (mean over seeds)':<20} {'n':>2} {header}")
    for m, s in sorted(result['per_method'].items(), key=lambda kv: -kv[1]['fitness']):
        print(f"{m:<20} {s['n']:>2} {figures(s)}")
    print(f"\n{'by the period of the fitted gait (env steps)':<44} {'n':>3} {'ours':>6} {'EvoGym':>7} "
          f"{'ours - EvoGym':>14}")
    for c in result['by_period']:
        print(f"{c['gait']:<20} {c['period_from']:>6.0f} <= period < {c['period_to']:<5.0f} {c['n']:>3} "
              f"{c['ours']:>6.2f} {c['evogym']:>7.2f} {c['ours'] - c['evogym']:>+14.2f}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', required=True)
    ex = sub.add_parser('export', help="the finished runs' best bodies and gaits, played in ours")
    ex.add_argument('bench_out', help="a bench's --out folder")
    ex.add_argument('--task', default='Pusher-v0')
    ex.add_argument('--random-gaits', type=int, default=12)
    ex.add_argument('--seed', type=int, default=3, help='seed of the random gaits')
    ex.add_argument('--out', required=True)
    co = sub.add_parser('compare', help='the export beside lab/scripts/evogym_measure.py gaits\'s output')
    co.add_argument('ours')
    co.add_argument('evogym', help="lab/scripts/evogym_measure.py gaits's output")
    co.add_argument('--fit', help="lab/scripts/evogym_measure.py fit's output: each body's fitness on EvoGym's env "
                                  "(and the gait it fitted, which compare plays in ours)")
    co.add_argument('--leave-out', nargs='+', default=(), metavar='METHOD', help="these methods' runs left out")
    co.add_argument('--json', action='store_true', help='print the comparison as one JSON object last')
    args = parser.parse_args(argv)
    try:
        if args.command == 'export':
            export(args)
            return 0
        ours, evogym = (json.loads(Path(f).read_text()) for f in (args.ours, args.evogym))
        fit = json.loads(Path(args.fit).read_text()) if args.fit else None
        fits_ours = evogym_fits_in_ours(ours, fit) if fit and 'period' in fit['results'][0] else None
        result = compare(ours, evogym, fit, args.leave_out, fits_ours)
    except (ValueError, KeyError, OSError) as err:
        sys.exit(f'evolved_in_evogym: {err}')
    print_comparison(result)
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
