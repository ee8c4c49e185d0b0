#!/usr/bin/env python3
"""Does a change of the evaluator change any fitness?  A fixed set of evaluations, to run in a checkout before and
after the change and compare as JSON (equal values: the change moved no fitness, to the bit).

    python lab/scripts/fitness_snapshot.py OUT.json

speed_bot and two random valid bodies (numpy default_rng(11), pgde_core.sample_random_body) on each of the ten
tasks with the open-loop fit at 12,000 steps, seed 3; speed_bot on Walker-v0 with PPO at 50,000 steps, seeds 0 and 1.
About 5 minutes on one core.  Run it in the project's environment (``source pgde_ws/install/setup.bash``).
"""

import json
import sys
import time

import numpy as np

from pgde_core import SPEED_BOT, sample_random_body
from pgde_evaluator.evaluation import evaluate_body
from pgde_evaluator.tasks import TASKS


def main(out_path: str) -> None:
    rng = np.random.default_rng(11)
    bodies = {'speed_bot': np.array(SPEED_BOT, dtype=np.uint8)}
    for i in range(2):
        bodies[f'random{i}'] = sample_random_body(rng)
    out = {}
    for task in TASKS:
        for name, body in bodies.items():
            t0 = time.process_time()
            out[f'open_loop/{task}/{name}'] = evaluate_body(body, f'pgde/{task}', 'open_loop', 12000, 3).fitness
            print(task, name, out[f'open_loop/{task}/{name}'], round(time.process_time() - t0, 1), flush=True)
    for seed in (0, 1):
        out[f'ppo/Walker-v0/speed_bot/{seed}'] = evaluate_body(bodies['speed_bot'], 'pgde/Walker-v0', 'ppo', 50000,
                                                                seed).fitness
        print('ppo', seed, out[f'ppo/Walker-v0/speed_bot/{seed}'], flush=True)
    with open(out_path, 'w') as f:
        json.dump({k: float(v) for k, v in out.items()}, f, indent=1)


if __name__ == '__main__':
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
