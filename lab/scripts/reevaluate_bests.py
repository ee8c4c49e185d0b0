#!/usr/bin/env python3
"""How much of a run's recorded best fitness is the body, and how much a lucky evaluation that selection kept?

Each finished run's final best body evaluated once more, at another evaluation seed, with the bench's own
evaluator (its mode and steps, as recorded in the bag).

    source pgde_ws/install/setup.bash && source .venv/bin/activate
    python lab/scripts/reevaluate_bests.py runs/bench-ppo-small --task Pusher-v0 [--workers 2] [--json]

A run's final best is the best of every body it evaluated, each evaluated once, so its recorded fitness is
biased upwards by the evaluation's own spread (the winner's curse); the same body evaluated again at another seed
is not.  Prints per run the recorded fitness and the one again, per method their means, and Spearman's rho
between the two over the runs; with --json the last line is one object of all of it.  The second evaluation's
seed is the run's evaluation seed + ``REPEAT_SEED_OFFSET``, as ``evolved_in_evogym.py export``'s is.
"""

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from pgde_evaluator.evaluation import evaluate_body
from pgde_evolver.bag import read_run
from pgde_bench.presets import task_id

# The second evaluation's seed is the one the run evaluated the body with, plus this.  evolved_in_evogym.py's
# export uses it too: our evaluator's agreement with itself is the yardstick for EvoGym's agreement with ours.
REPEAT_SEED_OFFSET = 7_919


def evaluate_again(body, task: str, mode: str, steps: int, eval_seed: int) -> float:
    """``body``'s fitness from the bench's evaluator (``mode``, ``steps``) at the run's ``eval_seed`` + the offset."""
    return evaluate_body(body, task=task_id(task), mode=mode, steps=steps,
                         seed=int(eval_seed) + REPEAT_SEED_OFFSET).fitness


def finished_bags(bench_out: Path, task: str):
    """(method, seed, its BagContents) of each finished run of ``task`` under a bench's ``--out``
    (``<task>/<method>/seed<k>.mcap``), in path order."""
    for bag in sorted((bench_out / task).glob('*/seed*.mcap')):
        seed = bag.stem[len('seed'):]
        if not seed.isdigit():    # seed<k>.resume<n>.mcap: an interrupted resume's file
            continue
        contents = read_run(bag)
        last = contents.summaries[-1] if contents.summaries else None
        if last is None or last.best is None or last.evaluations_used < int(contents.parameters['budget']):
            continue
        yield bag.parent.name, int(seed), contents


def finished_runs(bench_out: Path, task: str):
    """(method, seed, final best Candidate, its fitness, evaluator mode, steps) of each finished run of ``task``."""
    for method, seed, contents in finished_bags(bench_out, task):
        last = contents.summaries[-1]
        mode, steps = contents.versions['bench_evaluator'].split()[:2]
        yield method, seed, last.best, float(last.best_fitness), mode, int(steps)


def reevaluate(bench_out: Path, task: str, workers: int = 1) -> dict:
    runs = [{'method': method, 'seed': seed, 'fitness': fitness, 'mode': mode, 'steps': steps,
             'body': np.asarray(best.body).tolist(), 'eval_seed': int(best.seed)}
            for method, seed, best, fitness, mode, steps in finished_runs(bench_out, task)]
    if not runs:
        raise ValueError(f'no finished run of {task} in {bench_out}')
    jobs = zip(*[(np.asarray(r['body']), task, r['mode'], r['steps'], r['eval_seed']) for r in runs])
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            again = list(pool.map(evaluate_again, *jobs))
    else:
        again = list(map(evaluate_again, *jobs))
    for run, value in zip(runs, again):
        run['again'] = float(value)
    methods = {}
    for run in runs:
        methods.setdefault(run['method'], []).append(run)
    per_method = {m: {'n': len(rs), 'recorded': float(np.mean([r['fitness'] for r in rs])),
                      'again': float(np.mean([r['again'] for r in rs]))} for m, rs in methods.items()}
    rho = (float(spearmanr([r['fitness'] for r in runs], [r['again'] for r in runs])[0])
           if len(runs) > 2 else float('nan'))
    return {'task': task, 'bench': str(bench_out), 'runs': runs, 'methods': per_method, 'rho_recorded_again': rho}


def print_result(result: dict) -> None:
    print(f"{result['task']}: each finished run's final best, evaluated again at another seed")
    print(f"{'method':<18} {'seed':>4} {'recorded':>9} {'again':>9}")
    for r in result['runs']:
        print(f"{r['method']:<18} {r['seed']:>4} {r['fitness']:>9.3f} {r['again']:>9.3f}")
    print(f"\n{'method (mean over seeds)':<24} {'n':>2} {'recorded':>9} {'again':>9}")
    for method, m in result['methods'].items():
        print(f"{method:<24} {m['n']:>2} {m['recorded']:>9.3f} {m['again']:>9.3f}")
    print(f"\nSpearman rho over the runs, recorded against again: {result['rho_recorded_again']:.3f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('bench_out', type=Path, help="a bench's --out folder (<task>/<method>/seed<k>.mcap)")
    p.add_argument('--task', required=True, help='task of the runs, e.g. Pusher-v0')
    p.add_argument('--workers', type=int, default=1, help='evaluations at once (default 1)')
    p.add_argument('--json', action='store_true', help='also print the result as one JSON object, last line')
    args = p.parse_args(argv)
    if args.workers < 1:
        p.error('--workers must be >= 1')
    try:
        result = reevaluate(args.bench_out, args.task, args.workers)
    except (ValueError, KeyError, OSError) as err:
        sys.exit(f'reevaluate_bests: {err}')
    print_result(result)
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
