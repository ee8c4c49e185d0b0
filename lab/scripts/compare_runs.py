#!/usr/bin/env python3
"""What did a change (of the simulator, say) do to runs already made?  The runs made again, evaluation by evaluation.

Two benches' runs side by side: the runs before the change and the same runs made again after it.

    source pgde_ws/install/setup.bash && source .venv/bin/activate
    python lab/scripts/compare_runs.py BEFORE_OUT AFTER_OUT --task Pusher-v0 [--json]

For every run finished under both ``--out`` folders (the same TASK/METHOD/seed<k>.mcap), it follows the two runs
evaluation by evaluation for as long as they propose the same bodies: how many of those evaluations gave the same
fitness to the bit, how many moved by more than ``MOVED``, and the largest move; where the runs part (the first
evaluation whose body differs: some fitness before it changed a selection, or the generator's inputs); and the two
final bests.  A run that never parts made the same choices on both sides, whatever its fitness values did.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from pgde_evolver.bag import BagError

sys.path.insert(0, str(Path(__file__).resolve().parent))   # the sibling script, also when loaded by path (tests)
from reevaluate_bests import finished_bags  # noqa: E402

# A fitness that moved by more than this (absolute) moved for a reason other than rounding: on one kind of CPU
# the evaluator repeats itself to the bit, and across kinds the last bits differ (docs/evaluator.md, "Determinism").
MOVED = 1e-6


def compare_run(before, after) -> dict:
    """The two runs' evaluations compared while their bodies agree (BagContents of each)."""
    ra = [r for g in before.summaries for r in g.offspring]
    rb = [r for g in after.summaries for r in g.offspring]
    same = 0
    while same < min(len(ra), len(rb)) and np.array_equal(ra[same].candidate.body, rb[same].candidate.body):
        same += 1
    fa = np.array([r.fitness if r.ok else np.nan for r in ra[:same]])
    fb = np.array([r.fitness if r.ok else np.nan for r in rb[:same]])
    diff = np.abs(fa - fb)
    return {'evaluations': len(rb), 'same_bodies': same, 'parted_at': None if same == len(rb) == len(ra) else same,
            'equal_to_the_bit': int(np.sum((fa == fb) | (np.isnan(fa) & np.isnan(fb)))),
            'moved': int(np.sum(~(diff <= MOVED))),
            'largest_move': float(np.nanmax(diff)) if same else None,   # None: not one body in common
            'best_before': float(before.summaries[-1].best_fitness),
            'best_after': float(after.summaries[-1].best_fitness)}


def compare(before_out: Path, after_out: Path, task: str) -> dict:
    before = {(method, seed): contents for method, seed, contents in finished_bags(before_out, task)}
    runs = []
    for method, seed, contents in finished_bags(after_out, task):
        if (method, seed) in before:
            runs.append({'method': method, 'seed': seed, **compare_run(before[method, seed], contents)})
    if not runs:
        raise ValueError(f'no run of {task} finished under both {before_out} and {after_out}')
    evaluations = sum(r['same_bodies'] for r in runs)
    return {'task': task, 'before': str(before_out), 'after': str(after_out), 'moved_above': MOVED, 'runs': runs,
            'never_parted': sum(r['parted_at'] is None for r in runs),
            'same_final_best': sum(abs(r['best_before'] - r['best_after']) <= MOVED for r in runs),
            'evaluations_compared': evaluations, 'evaluations_moved': sum(r['moved'] for r in runs)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('before', type=Path, help="a bench's --out folder")
    parser.add_argument('after', type=Path, help="another bench's --out folder (the runs made again)")
    parser.add_argument('--task', required=True, help='e.g. Pusher-v0')
    parser.add_argument('--json', action='store_true', help='print the whole comparison as JSON, last line')
    args = parser.parse_args(argv)
    try:
        result = compare(args.before, args.after, args.task)
    except (ValueError, BagError) as error:   # nothing to compare, or a bag that is not one
        print(f'compare_runs: {error}', file=sys.stderr)
        return 2
    print(f'{args.task}: {args.before} (before) against {args.after} (after), evaluation by evaluation')
    print(f'{"method":18s} {"seed":>4s} {"same bodies":>12s} {"parted at":>9s} {"equal":>6s} '
          f'{"moved":>6s} {"largest move":>12s} {"best before":>12s} {"best after":>12s}')
    for r in result['runs']:
        parted = '-' if r['parted_at'] is None else str(r['parted_at'])
        largest = '-' if r['largest_move'] is None else f'{r["largest_move"]:.4g}'
        print(f'{r["method"]:18s} {r["seed"]:4d} {r["same_bodies"]:5d}/{r["evaluations"]:<6d} {parted:>9s} '
              f'{r["equal_to_the_bit"]:6d} {r["moved"]:6d} {largest:>12s} {r["best_before"]:12.6f} '
              f'{r["best_after"]:12.6f}')
    print(f'{result["never_parted"]} of {len(result["runs"])} runs never part; {result["same_final_best"]} end with '
          f'the same final best (within {MOVED:g}); of the {result["evaluations_compared"]} evaluations of the same '
          f'bodies, {result["evaluations_moved"]} moved by more than {MOVED:g}')
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
