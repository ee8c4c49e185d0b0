"""What the ROS path costs, and what a second evaluator buys.

    python -m pgde_evolver.bench_overhead [--json] [--budget 24] [--ppo-bodies 6] [--ppo-steps 20000]

1. Overhead: one seeded PGDE run with the cheap evaluator, in-process (the loop calling
   evaluate_body and the generator directly) and over ROS (the evolver node with one evaluator
   node and one generator node as child processes: goals, feedback, service calls, publishing and
   recording).  Prints both wall times (loop time, from the recorded generation summaries, so
   process start-up and discovery are excluded), the added milliseconds per evaluation, and
   whether both ways ended with the same population.
2. Scaling: the same batch of PPO evaluations through the evaluator pool with one and with two
   evaluator nodes; prints evaluations per minute and the ratio.

With --json the last line is one JSON object of the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from pgde_core import sample_random_body
from pgde_core.processes import NodeProcess, clean_shm, node_argv, ros_env

from .config import EvolutionConfig
from .loop import Candidate, EvalResult, run_evolution


def _cheap_config(budget: int, seed: int) -> EvolutionConfig:
    return EvolutionConfig(method='pgde', task='pgde/Walker-v0', seed=seed, budget=budget, population_size=4,
                           offspring_per_generation=4, run_id='overhead')


def in_process(config: EvolutionConfig, mode: str):
    import torch
    from pgde_evaluator.evaluation import evaluate_body
    from pgde_generator.generator import OffspringGenerator
    torch.set_num_threads(1)

    def evaluate_batch(candidates):
        out = []
        for c in candidates:
            o = evaluate_body(c.body, config.task, mode, None, c.seed)  # None: the mode's default, as a goal's 0
            out.append(EvalResult(c, o.fitness, True, '', 'in-process', o.wall_time_s, o.env_steps))
        return out

    result = run_evolution(config, evaluate_batch, OffspringGenerator().generate, progress=None)
    return result.summaries[-1].wall_time_s, [c.id for c in result.population], result.fitness


def _children(specs, out_dir: Path):
    return [NodeProcess(node_argv(package, exe, name, params), log_path=out_dir / f'{name}.log', name=name).start()
            for package, exe, name, params in specs]


def _with_node(fn, **node_kwargs):
    """Run fn(node) with an rclpy node spinning in a thread; always shut down cleanly."""
    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from .node import EvolverNode
    rclpy.init()
    node = EvolverNode(**node_kwargs)
    executor = MultiThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        return fn(node)
    finally:
        executor.shutdown()
        spinner.join(10)
        node.destroy_node()
        rclpy.try_shutdown()


def over_ros(config: EvolutionConfig, mode: str, out_dir: Path):
    from rclpy.parameter import Parameter
    procs = _children([('pgde_evaluator', 'evaluator', 'bench_evaluator', {'mode': mode}),
                       ('pgde_generator', 'generator', 'generator', {})], out_dir)
    params = [Parameter(k, value=v) for k, v in config.to_dict().items() if k != 'record_dir']
    params += [Parameter('output_dir', value=str(out_dir)), Parameter('spawn_local', value=False),
               Parameter('report', value=False), Parameter('discovery_wait_s', value=30.0)]
    try:
        result = _with_node(lambda node: node.run(), parameter_overrides=params)
    finally:
        for p in procs:
            p.stop()
    return result.summaries[-1].wall_time_s, [c.id for c in result.population], result.fitness


def scaling(n_bodies: int, steps: int, out_dir: Path, seed: int = 0):
    """Evaluations per minute of one vs two PPO evaluator nodes on the same batch."""
    from .ros_clients import EvaluatorPool
    rng = np.random.default_rng(seed)
    bodies = [sample_random_body(rng) for _ in range(n_bodies)]
    rates = {}
    for n in (1, 2):
        procs = _children([('pgde_evaluator', 'evaluator', f'scale{n}_{i}', {'mode': 'ppo'}) for i in range(n)],
                          out_dir)
        try:
            def timed(node):
                pool = EvaluatorPool(node, 'pgde/Walker-v0', steps)
                deadline = time.monotonic() + 120
                while len(pool.discover()) < n and time.monotonic() < deadline:
                    time.sleep(0.2)
                cands = [Candidate(b, f'{n}-{i}', 'random', (), 0, i) for i, b in enumerate(bodies)]
                t0 = time.monotonic()
                results = pool.evaluate_batch(cands)
                assert all(r.ok for r in results), [r.error for r in results if not r.ok]
                return time.monotonic() - t0
            from rclpy.parameter import Parameter
            wall = _with_node(timed, parameter_overrides=[Parameter('output_dir', value=str(out_dir))])
        finally:
            for p in procs:
                p.stop()
        rates[n] = 60.0 * n_bodies / wall
        print(f'  {n} evaluator(s): {n_bodies} PPO evaluations of {steps} steps in {wall:.1f} s '
              f'= {rates[n]:.2f} evaluations/min')
    return rates


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--budget', type=int, default=24, help='evaluations of the overhead run')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--mode', default='open_loop', help='evaluator mode of the overhead run')
    parser.add_argument('--ppo-bodies', type=int, default=6, help='PPO evaluations of the scaling test (0 = skip)')
    parser.add_argument('--ppo-steps', type=int, default=20000, help='PPO steps per evaluation in the scaling test')
    args = parser.parse_args(argv)
    os.environ.update({k: v for k, v in ros_env().items() if k.startswith('ROS_')})
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(40, 99)))
    out_dir = Path(tempfile.mkdtemp(prefix='pgde-overhead-'))
    figures = {}
    try:
        cfg = _cheap_config(args.budget, args.seed)
        print(f'overhead: seeded PGDE run, {args.budget} evaluations, evaluator mode {args.mode}')
        t_in, pop_in, fit_in = in_process(cfg, args.mode)
        print(f'  in-process loop: {t_in:.2f} s')
        t_ros, pop_ros, fit_ros = over_ros(_cheap_config(args.budget, args.seed), args.mode, out_dir)
        print(f'  over ROS:        {t_ros:.2f} s')
        added_ms = 1000.0 * (t_ros - t_in) / args.budget
        same = pop_in == pop_ros and np.allclose(fit_in, fit_ros)
        print(f'  ROS adds {added_ms:.1f} ms per evaluation (target <= 50); same final population: {same}')
        figures.update(inprocess_s=round(t_in, 3), ros_s=round(t_ros, 3), added_ms_per_eval=round(added_ms, 2),
                       same_population=bool(same))
        if args.ppo_bodies:
            print(f'scaling: {args.ppo_bodies} PPO evaluations, one vs two evaluators')
            rates = scaling(args.ppo_bodies, args.ppo_steps, out_dir, args.seed)
            figures.update(evals_per_min_1=round(rates[1], 3), evals_per_min_2=round(rates[2], 3),
                           speedup_2_vs_1=round(rates[2] / rates[1], 3))
            print(f'  two evaluators: {rates[2] / rates[1]:.2f}x the evaluations per minute of one (target >= 1.7)')
    finally:
        clean_shm()
    if args.json:
        print(json.dumps(figures))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
