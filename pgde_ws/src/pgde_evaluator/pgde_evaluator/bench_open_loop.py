"""Benchmark of the open-loop evaluation: one fit at the default budget, its gaits' rollouts run as batches of
worlds (the evaluation as it is) and, as the baseline in the same run, one rollout after the other (batches of one
world, ``max_batch=1``), on speed_bot and the full mixed 5x5 on Walker-v0 and on Pusher-v0.

    python -m pgde_evaluator.bench_open_loop [--seeds 0 1 2 3] [--steps N] [--json]

Prints per case the CPU seconds of an evaluation both ways (mean over seeds), the speed-up, and whether each seed
gave the same fitness both ways (it must: the batching changes what runs when, not what runs).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from .bench_sim import BODIES
from .evaluation import DEFAULT_STEPS, evaluate_body

CASES = (('Walker-v0', 'speed_bot'), ('Walker-v0', 'full_mixed'), ('Pusher-v0', 'speed_bot'))
WAYS = {'batched': None, 'one at a time': 1}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m pgde_evaluator.bench_open_loop', description=__doc__.split('\n')[0])
    ap.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2, 3], help='evaluation seeds (default 0-3)')
    ap.add_argument('--steps', type=int, default=DEFAULT_STEPS['open_loop'], help='budget (default: the default)')
    ap.add_argument('--json', action='store_true', help='end with one JSON line of the figures')
    args = ap.parse_args(argv)
    out = {}
    for task, name in CASES:
        evaluate_body(BODIES[name], f'pgde/{task}', 'open_loop', 100, 0)     # warm-up: the kernels, caches
        cpu = {way: [] for way in WAYS}
        fitness = {way: [] for way in WAYS}
        for seed in args.seeds:
            for way, max_batch in WAYS.items():
                t0 = time.process_time()
                result = evaluate_body(BODIES[name], f'pgde/{task}', 'open_loop', args.steps, seed,
                                       fit_options={'max_batch': max_batch})
                cpu[way].append(time.process_time() - t0)
                fitness[way].append(result.fitness)
        row = dict(cpu_s={way: float(np.mean(v)) for way, v in cpu.items()},
                   fitness=fitness['batched'], same_fitness=fitness['batched'] == fitness['one at a time'])
        row['speedup'] = row['cpu_s']['one at a time'] / row['cpu_s']['batched']
        out[f'{task}/{name}'] = row
        print(f'{task + "/" + name:24s} batched {row["cpu_s"]["batched"]:6.2f} s, one at a time '
              f'{row["cpu_s"]["one at a time"]:6.2f} s CPU per evaluation: {row["speedup"]:.2f}x; the same fitness '
              f'for every seed: {"yes" if row["same_fitness"] else "NO"} (mean {np.mean(row["fitness"]):.3f})',
              flush=True)
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
