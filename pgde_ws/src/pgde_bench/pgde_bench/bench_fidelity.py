"""Fidelity benchmark: every body x gait of EvoGym's reference replayed in our simulator.

    python -m pgde_bench.bench_fidelity [--json] [--split] [--tasks Walker-v0 ...] [--workers N]
                                            [--extra FILE ...]

Prints, per task and over all tasks pooled, the agreement with EvoGym 2.0 (pgde_bench.fidelity:
rank correlations of displacement, of each body's best gait and of the return; the displacement
scale; the trajectory error; episode ends that agree; how far the body sinks standing still, under
``rest``: mean |ours - EvoGym's| in voxels), then the static agreement of the five hand
bodies standing still, then our env steps/s (speed_bot, Walker-v0) in the same run.  With --split
every figure is given on the calibration part and on the validation part (bodies whose index is
3 mod 4), which nothing is fitted on: the validation figures are the ones that count.  --extra adds
the same figures on files of new bodies measured in EvoGym (lab/scripts/evogym_measure.py), as rows
"<task> extra"; in the JSON under "<task>/extra".  With --json
the last line is one object {task: {"rho_dx": .., ...}, "overall": {..}, "static": {..},
"steps_per_s": ..}; with --split the figure names carry "_calibration" / "_validation".
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import time

from pgde_evaluator import sim

from . import fidelity

FIGURES = ('rho_dx', 'rho_best_gait', 'rho_return', 'scale', 'scale_median', 'traj_error', 'end_agreement',
           'rest_sink_error')


def measure(tasks, parts: bool, physics: sim.Physics = sim.PHYSICS, pool=None) -> dict:
    """{task and 'overall': {figure[_part]: value}} of ``tasks``; ``parts``: split calibration/validation."""
    ours, evo = fidelity.replay_pairs(tasks, physics=physics, pool=pool)
    groups = {'': None}
    if parts:
        n = max(i for _, i in ours) + 1
        groups = {f'_{name}': set(idx.tolist()) for name, idx in fidelity.split(n).items()}
    out = {}
    for scope in list(tasks) + ['overall']:
        row = {}
        for suffix, members in groups.items():
            keys = [k for k in ours if (scope == 'overall' or k[0] == scope) and (members is None or k[1] in members)]
            for name, value in fidelity.score({k: ours[k] for k in keys}, {k: evo[k] for k in keys}).items():
                row[name + suffix] = value
        out[scope] = row
    return out


def print_table(result: dict, parts: bool) -> None:
    suffixes = ['_calibration', '_validation'] if parts else ['']
    print(f'{"task":22s} {"part":12s}' + ''.join(f'{f:>14s}' for f in FIGURES) + f'{"ends o/e":>10s}')
    for scope, row in result.items():
        for s in suffixes:
            cells = ''.join(f'{row[f + s]:14.3f}' for f in FIGURES)
            ends = f'{row["ends_ours" + s]:>5d}/{row["ends_evogym" + s]:<4d}'
            print(f'{scope:22s} {s.strip("_") or "all":12s}{cells}{ends}')


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    tasks = fidelity.reference_tasks()
    parser.add_argument('--tasks', nargs='*', default=tasks, choices=tasks)
    parser.add_argument('--split', action='store_true', help='figures on the calibration and validation parts')
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1, help='replay processes')
    parser.add_argument('--json', action='store_true', help='end with one JSON line of the figures')
    parser.add_argument('--extra', nargs='*', default=[], metavar='FILE',
                        help="EvoGym measurements of other bodies (lab/scripts/evogym_measure.py episodes)")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error('--workers must be >= 1')

    t0 = time.perf_counter()
    with multiprocessing.get_context('fork').Pool(args.workers) as pool:
        result = measure(args.tasks, args.split, pool=pool)
        extra = {}
        for path in args.extra:
            task, ours, evo = fidelity.replay_measured(path, pool=pool)
            extra[f'{task}/extra'] = fidelity.score(ours, evo)
    print_table(result, args.split)
    if extra:
        print(f'\nbodies measured in EvoGym beyond the reference ({" ".join(args.extra)}):')
        print(f'{"task":22s} {"bodies":>12s}' + ''.join(f'{f:>14s}' for f in FIGURES))
        for name, row in extra.items():
            print(f'{name:22s} {row["n_bodies"]:12d}' + ''.join(f'{row[f]:14.3f}' for f in FIGURES))
    result.update(extra)
    static = fidelity.static_agreement()
    print(f'\nstatic (Walker-v0, rest): {"body":26s}{"sag ours":>10s}{"sag evogym":>12s}'
          + ''.join(f'{"rms@" + str(s):>10s}' for s in fidelity.STATIC_STEPS) + '   (voxels)')
    for name, row in static.items():
        print(f'{"":26s}{name:26s}{row["sag_ours"]:10.4f}{row["sag_evogym"]:12.4f}'
              + ''.join(f'{row[f"rms_{s}"]:10.4f}' for s in fidelity.STATIC_STEPS))
    speed = fidelity.steps_per_second()
    print(f'\nours: {speed:,.0f} env steps/s (speed_bot, Walker-v0, one process); '
          f'EvoGym measured {fidelity.load_reference()["evogym_steps_per_s_speed_bot_walker"]:.0f}; '
          f'whole benchmark {time.perf_counter() - t0:.0f} s on {args.workers} workers')
    if args.json:
        print(json.dumps({**result, 'static': static, 'steps_per_s': round(speed)}))


if __name__ == '__main__':
    main()
