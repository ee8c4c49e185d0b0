"""Benchmark of the default PPO evaluation: speed_bot on Walker at the default budget, trained on one batch of
worlds (the evaluation's TaskVecEnv) and, as the baseline in the same run, on per-env worlds (stable-baselines3's
DummyVecEnv over N_ENVS gymnasium envs with RescaleAction and Monitor, as the evaluation trained before).

    python -m pgde_evaluator.bench_ppo [--seeds 0 1 2 3] [--steps N] [--json]

Prints, per seed and way, wall and CPU seconds per evaluation and their split between simulation (env reset/step)
and learning (policy inference, PPO updates, overhead), the fitness, and the speed-up of the batch (CPU seconds,
per-env over batched; mean over seeds); with the batch the same seed gives the same fitness, to the bit.  The
fitness is shown beside a random policy's on the same body, and the stochastic policy's return beside it backs
the choice of the deterministic policy for fitness.  EvoGym's PPO example, with its own settings, gives speed_bot
about 3.35 on Walker after 50k steps (docs/evaluator.md).  Single-threaded: wall seconds include any contention
for the core, CPU seconds (process time) do not.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import torch
from gymnasium.wrappers import RescaleAction
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from pgde_core import SPEED_BOT

from . import ppo
from .episodes import SimClock, make_env, rollout, seed32
from .evaluation import DEFAULT_STEPS, evaluate_body, random_policy_return

TASK = 'pgde/Walker-v0'
EVOGYM_SPEED_BOT_WALKER_50K = 3.35  # EvoGym's PPO example, its own settings, 50k steps (docs/evaluator.md)


def per_env_training_envs(body, task: str, clock: SimClock, n_envs: int = ppo.N_ENVS) -> DummyVecEnv:
    """The baseline: ``n_envs`` gymnasium envs of one world each, stepped one after the other by DummyVecEnv."""
    def one_env():
        env = make_env(body, task, clock)
        one = np.ones(env.action_space.shape, dtype=np.float32)
        return Monitor(RescaleAction(env, -one, one))
    return DummyVecEnv([one_env for _ in range(n_envs)])


WAYS = {'batched': ppo.training_envs, 'per-env': per_env_training_envs}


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
    ap.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2, 3], help='evaluation seeds (default 0-3)')
    ap.add_argument('--steps', type=int, default=DEFAULT_STEPS['ppo'], help='budget (default: the ppo default)')
    ap.add_argument('--json', action='store_true', help='print one JSON object instead of text')
    args = ap.parse_args(argv)

    body = np.array(SPEED_BOT, dtype=np.uint8)
    evaluate_body(body, TASK, 'ppo', 1024, 0)       # warm-up: imports, torch's first passes, the kernels
    runs = []
    for seed in args.seeds:
        for way, make_envs in WAYS.items():     # alternated, so that a change of the machine's load hits both
            cpu0 = time.process_time()
            out = evaluate_body(body, TASK, 'ppo', args.steps, seed, fit_options={'make_envs': make_envs})
            cpu = time.process_time() - cpu0
            runs.append(dict(way=way, seed=seed, fitness=out.fitness, wall_s=out.wall_time_s, cpu_s=cpu,
                             sim_s=out.sim_time_s, learn_s=out.learn_time_s, env_steps=out.env_steps,
                             stochastic_return=stochastic_return(out.controller, body, seed)))
            if not args.json:
                r = runs[-1]
                print(f'seed {seed} {way:8s}: fitness {r["fitness"]:.6f} '
                      f'(stochastic policy {r["stochastic_return"]:.3f})  '
                      f'{r["wall_s"]:.1f} s (CPU {r["cpu_s"]:.1f} s) = simulation {r["sim_s"]:.1f} s + learning '
                      f'{r["learn_s"]:.1f} s  ({r["env_steps"]} env steps)', flush=True)
    mean = {way: {k: float(np.mean([r[k] for r in runs if r['way'] == way]))
                  for k in ('fitness', 'stochastic_return', 'wall_s', 'cpu_s', 'sim_s', 'learn_s')} for way in WAYS}
    spread = {way: float(np.std([r['fitness'] for r in runs if r['way'] == way])) for way in WAYS}
    same = all(a['fitness'] == b['fitness'] for a, b in zip(runs[::2], runs[1::2]))
    report = dict(task=TASK, body='speed_bot', steps=args.steps, n_envs=ppo.N_ENVS, runs=runs, mean=mean,
                  fitness_spread=spread, same_fitness=same,
                  speedup_cpu=mean['per-env']['cpu_s'] / mean['batched']['cpu_s'],
                  speedup_wall=mean['per-env']['wall_s'] / mean['batched']['wall_s'],
                  sim_fraction=mean['batched']['sim_s'] / mean['batched']['wall_s'],
                  random_policy_return=random_policy_return(body, TASK),
                  evogym_ppo_50k_reference=EVOGYM_SPEED_BOT_WALKER_50K, torch_threads=torch.get_num_threads(),
                  machine=f'{platform.machine()} {platform.processor() or ""}'.strip(),
                  python=platform.python_version())
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for way in WAYS:
            m = mean[way]
            print(f'{way:8s} mean over {len(args.seeds)} seeds: {m["wall_s"]:.1f} s per evaluation '
                  f'(CPU {m["cpu_s"]:.1f} s; '
                  f'simulation {m["sim_s"]:.1f} s, learning {m["learn_s"]:.1f} s); fitness {m["fitness"]:.3f} '
                  f'(sd {spread[way]:.3f}; stochastic policy {m["stochastic_return"]:.3f})')
        print(f'batched over per-env: {report["speedup_cpu"]:.2f}x faster (CPU), {report["speedup_wall"]:.2f}x (wall); '
              f'the same fitness for every seed: {"yes" if same else "NO"}; random policy '
              f'{report["random_policy_return"]:.3f}; EvoGym PPO example at 50k steps: {EVOGYM_SPEED_BOT_WALKER_50K}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
