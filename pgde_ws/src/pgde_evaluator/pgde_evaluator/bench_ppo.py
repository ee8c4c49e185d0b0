"""Benchmark of the default PPO evaluation: speed_bot on Walker at the default budget.

    python -m pgde_evaluator.bench_ppo [--repeats N] [--steps N] [--json]

Prints wall seconds per evaluation and its split between simulation (env
reset/step) and learning (policy inference, PPO updates, overhead), the fitness
next to a random policy on the same body and EvoGym's reference (its PPO example
gives speed_bot about 3.35 on Walker after 50k steps), and, to back the choice
of the deterministic policy for fitness, the stochastic policy's return too.
It is single-threaded: wall seconds include any contention for the core, CPU
seconds (process time) do not.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import torch

from pgde_core import SPEED_BOT

from . import ppo
from .episodes import SimClock, make_env, rollout, seed32
from .evaluation import DEFAULT_STEPS, evaluate_body, random_policy_return

TASK = 'pgde/Walker-v0'
EVOGYM_SPEED_BOT_WALKER_50K = 3.35  # shared/TASKS.md: EvoGym's PPO example, 50k steps


def stochastic_return(controller, body, seed: int) -> float:
    """The trained policy's return when actions are sampled (ppo.N_EVAL_EPISODES seeded episodes)."""
    env = make_env(body, TASK, SimClock())
    controller.deterministic = False
    torch.manual_seed(seed32(seed, ppo.EVAL_SEED_OFFSET))
    returns = [rollout(env, controller, seed32(seed, ppo.EVAL_SEED_OFFSET + i)) for i in range(ppo.N_EVAL_EPISODES)]
    controller.deterministic = ppo.DETERMINISTIC_EVAL
    return float(np.mean(returns))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m pgde_evaluator.bench_ppo', description=__doc__.split('\n')[0])
    ap.add_argument('--repeats', type=int, default=2, help='evaluations, seeds 0..N-1 (default 2)')
    ap.add_argument('--steps', type=int, default=DEFAULT_STEPS['ppo'], help='budget (default: the ppo default)')
    ap.add_argument('--json', action='store_true', help='print one JSON object instead of text')
    args = ap.parse_args(argv)

    body = np.array(SPEED_BOT, dtype=np.uint8)
    runs = []
    for seed in range(args.repeats):
        cpu0 = time.process_time()
        out = evaluate_body(body, TASK, 'ppo', args.steps, seed)
        cpu = time.process_time() - cpu0
        runs.append(dict(seed=seed, fitness=out.fitness, stochastic_return=stochastic_return(out.controller, body, seed),
                         wall_s=out.wall_time_s, cpu_s=cpu, sim_s=out.sim_time_s, learn_s=out.learn_time_s,
                         env_steps=out.env_steps))
        if not args.json:
            r = runs[-1]
            print(f'seed {seed}: fitness {r["fitness"]:.3f} (stochastic policy {r["stochastic_return"]:.3f})  '
                  f'{r["wall_s"]:.1f} s (CPU {r["cpu_s"]:.1f} s) = simulation {r["sim_s"]:.1f} s + learning {r["learn_s"]:.1f} s  '
                  f'({r["env_steps"]} env steps)', flush=True)
    mean = {k: float(np.mean([r[k] for r in runs])) for k in ('fitness', 'stochastic_return', 'wall_s', 'cpu_s',
                                                               'sim_s', 'learn_s')}
    report = dict(task=TASK, body='speed_bot', steps=args.steps, n_envs=ppo.N_ENVS, runs=runs, mean=mean,
                  sim_fraction=mean['sim_s'] / mean['wall_s'], random_policy_return=random_policy_return(body, TASK),
                  evogym_ppo_50k_reference=EVOGYM_SPEED_BOT_WALKER_50K, torch_threads=torch.get_num_threads(),
                  machine=f'{platform.machine()} {platform.processor() or ""}'.strip(),
                  python=platform.python_version())
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f'mean over {len(runs)}: {mean["wall_s"]:.1f} s per evaluation (CPU {mean["cpu_s"]:.1f} s) '
              f'({100 * report["sim_fraction"]:.0f} % simulation, {100 * (1 - report["sim_fraction"]):.0f} % learning)')
        print(f'fitness {mean["fitness"]:.3f} (stochastic policy {mean["stochastic_return"]:.3f}); random policy '
              f'{report["random_policy_return"]:.3f}; EvoGym PPO example at 50k steps: {EVOGYM_SPEED_BOT_WALKER_50K}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
