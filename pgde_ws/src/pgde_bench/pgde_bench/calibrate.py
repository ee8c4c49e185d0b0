"""Fit the simulator's free constants to EvoGym's reference, on the calibration part only.

    python -m pgde_bench.calibrate [--search random|local] [--trials 24] [--seed 0] [--every 1]
                                       [--constants NAME ...] [--start FILE] [--workers N] [--out FILE]

``random`` (the default): a seeded random search over :class:`pgde_evaluator.sim.Physics`'s constants
(ranges in ``SPACE``).  ``local``: a coordinate search round the current defaults, one constant at a
time (x / ÷ ``LOCAL_FACTOR``, or ± ``LOCAL_STEP`` for a linear one, within ``SPACE``), each move kept
only if it raises the best score by more than ``--min-gain``, pass after pass until a pass moves
nothing; substeps stay as they are (speed).  ``--start`` goes on from an earlier search's output
(from its best; constant sets it scored are not scored again).  The first trial is the current
defaults, so the search never reports worse than where it started.  Each
trial replays every ``--every``-th calibration body (index not 3 mod 4) x the reference's gaits on
every task of the reference and scores it (:func:`score`); the validation bodies are never run.
Progress is one line per trial; the output file (JSON) holds every trial, the best score and the
constants it chose, for sim.py's defaults and docs/simulator.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing
import os
import time

import numpy as np

from pgde_evaluator import sim

from . import fidelity

# name: (low, high, log scale) -- continuous ranges; 'substeps' is drawn from SUBSTEP_CHOICES.
SPACE = {
    'k_soft': (1.5e5, 6.0e5, True),
    'relax_time': (0.003, 0.03, True),
    'friction': (0.01, 0.3, True),
    'friction_per_speed': (0.03, 0.3, True),
    'point_radius': (0.002, 0.02, True),
    'contact_slop': (5e-5, 2e-3, True),
    'contact_restitution': (0.0, 1.0, False),
}
SUBSTEP_CHOICES = (3, 4, 5, 6)     # more cost speed: 7 leaves speed_bot under 1.2x bench_sim's target
LOCAL_FACTOR = 1.5                 # a log-scale constant's neighbours: x 1.5 and / 1.5
LOCAL_STEP = 0.25                  # a linear one's (contact_restitution): +- 0.25


def score(figures: dict) -> float:
    """Higher is better: the mean over tasks of (rho of displacement + rho of best gait) / 2, less
    |log scale| (a scale of 0.8 or 1.25 costs 0.22) and twice the share of episode ends that disagree."""
    per_task = [(f['rho_dx'] + f['rho_best_gait']) / 2 - abs(math.log(max(f['scale'], 1e-6)))
                - 2 * (1 - f['end_agreement']) for f in figures.values()]
    return float(np.mean(per_task))


def draw(rng: np.random.Generator) -> dict:
    out = {}
    for name, (low, high, log) in SPACE.items():
        u = rng.uniform()
        out[name] = float(math.exp(math.log(low) + u * (math.log(high) - math.log(low))) if log
                          else low + u * (high - low))
    out['substeps'] = int(rng.choice(SUBSTEP_CHOICES))
    return out


def neighbours(physics: sim.Physics, name: str) -> list:
    """The local search's two candidate values of one constant, within its range."""
    low, high, log = SPACE[name]
    value = getattr(physics, name)
    moved = (value / LOCAL_FACTOR, value * LOCAL_FACTOR) if log else (value - LOCAL_STEP, value + LOCAL_STEP)
    return [float(v) for v in moved if low <= v <= high]


def local_proposals(best_physics, names):
    """Coordinate search: pass after pass over ``names``, each constant's two neighbours round the best
    so far (read through ``best_physics()`` when a neighbour is made), until a pass moves nothing."""
    while True:
        start = best_physics()
        for name in names:
            base = best_physics()
            for value in neighbours(base, name):
                yield dataclasses.replace(base, **{name: value})
        if best_physics() == start:
            return


def evaluate(physics: sim.Physics, tasks, every: int, pool) -> dict:
    """{task: fidelity figures} on every ``every``-th calibration body."""
    def calibration_bodies(n):
        return fidelity.split(n)['calibration'][::every].tolist()
    ours, evo = fidelity.replay_pairs(tasks, calibration_bodies, physics, pool)
    return {t: fidelity.score({k: v for k, v in ours.items() if k[0] == t},
                              {k: v for k, v in evo.items() if k[0] == t}) for t in tasks}


def _key(physics: dict) -> tuple:
    return tuple(sorted(physics.items()))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--search', choices=('random', 'local'), default='random')
    parser.add_argument('--trials', type=int, default=24,
                        help='at most this many trials (local: a pass is 2 per constant; '
                             'it stops when a pass moves nothing)')
    parser.add_argument('--min-gain', type=float, default=0.005,
                        help='local: a move is kept only if it raises the best score by more than this')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--constants', nargs='+', default=list(SPACE), choices=list(SPACE),
                        help='local: the constants to move (default: all of SPACE)')
    parser.add_argument('--start', metavar='FILE',
                        help="go on from an earlier search's output: start at its best, skip constants it tried")
    parser.add_argument('--every', type=int, default=1,
                        help='use every k-th calibration body '
                             '(faster; 2 picked constants that were worse on all of it)')
    parser.add_argument('--tasks', nargs='*', default=fidelity.reference_tasks(),
                        choices=fidelity.reference_tasks())
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1)
    parser.add_argument('--out', default='calibration.json')
    args = parser.parse_args(argv)
    if args.trials < 1 or args.every < 1 or args.workers < 1:
        parser.error('--trials, --every and --workers must be >= 1')

    rng = np.random.default_rng(args.seed)
    trials, best = [], None
    if args.start:                                  # go on from an earlier search: its trials are not rerun
        try:
            with open(args.start) as f:
                earlier = json.load(f)
            trials, best, same = earlier['trials'], earlier['best'], (earlier['tasks'], earlier['every'])
        except (OSError, ValueError, KeyError, TypeError) as e:
            parser.error(f'--start {args.start}: not a calibrate output ({e!r})')
        if set(best['physics']) != {f.name for f in dataclasses.fields(sim.Physics)}:
            parser.error(f'--start {args.start} was written for a model with other constants '
                         f'({sorted(best["physics"])}); start a new search')
        if same != (args.tasks, args.every):
            parser.error(f'--start {args.start} was scored on tasks {same[0]} with --every {same[1]}; '
                         'give the same --tasks and --every, or its scores do not compare')
    seen = {_key(t['physics']) for t in trials}

    def best_physics():
        return sim.Physics(**best['physics'])

    def proposals():
        yield sim.PHYSICS if best is None else best_physics()     # the first trial: where the search starts
        if args.search == 'local':
            yield from local_proposals(best_physics, args.constants)
        else:
            while True:
                yield dataclasses.replace(sim.PHYSICS, **draw(rng))

    def write():
        with open(args.out, 'w') as f:
            json.dump({'search': args.search, 'seed': args.seed, 'every': args.every, 'tasks': args.tasks,
                       'best': best, 'trials': trials}, f, indent=1)

    gain = 0.0 if args.search == 'random' else args.min_gain     # what a trial must add to become the best
    t0, n_run = time.perf_counter(), 0
    with multiprocessing.get_context('fork').Pool(args.workers) as pool:
        for physics in proposals():
            if n_run == args.trials:
                break
            constants = dataclasses.asdict(physics)
            if _key(constants) in seen:
                continue
            seen.add(_key(constants))
            figures = evaluate(physics, args.tasks, args.every, pool)
            trial = {'trial': len(trials), 'score': score(figures), 'physics': constants,
                     'figures': figures, 'steps_per_s': round(fidelity.steps_per_second(physics))}
            trials.append(trial)
            n_run += 1
            if best is None or trial['score'] > best['score'] + gain:
                best = trial
            elapsed = time.perf_counter() - t0
            rho = np.mean([f['rho_dx'] for f in figures.values()])
            changed = {k: v for k, v in constants.items() if v != getattr(sim.PHYSICS, k)}
            print(f'trial {n_run:3d}/{args.trials} | score {trial["score"]:+.3f} | mean rho_dx {rho:.3f} | '
                  f'{trial["steps_per_s"]:6d} steps/s | best {best["score"]:+.3f} (trial {best["trial"]}) | '
                  f'ETA {elapsed / n_run * (args.trials - n_run):.0f} s (at most) | '
                  + (' '.join(f'{k}={v:.4g}' for k, v in changed.items()) or 'the defaults'), flush=True)
            write()                             # after every trial, so a stopped search keeps its results
    write()
    print(f'best score {best["score"]:+.3f} (trial {best["trial"]}): '
          + json.dumps({k: best['physics'][k] for k in ('substeps', *SPACE)})
          + f'; written to {args.out}')


if __name__ == '__main__':
    main()
