"""What the ROS path costs, and what a second evaluator buys.

    python -m pgde_bench.ros_overhead [--json] [--budget 24] [--repeats 2] [--ppo-bodies 12] [--ppo-steps 20000]

1. Overhead: one seeded PGDE run with the cheap evaluator, in-process (the loop calling
   evaluate_body and the generator directly) and over ROS (the evolver node with one evaluator
   node and one generator node as child processes: goals, feedback, service calls, publishing and
   recording), ``--repeats`` times each way, alternating, with the same (warm after round 1)
   evaluator and generator throughout.  Loop time comes from the recorded
   generation summaries, so process start-up and discovery are excluded.  Prints the added
   milliseconds per evaluation of each round (ROS run minus the in-process run just before it)
   and of the fastest run of each way, where the fastest runs' time went (evaluator compute as
   the evaluator timed it, generator calls, the rest: dispatch, results, publishing, recording),
   and whether every run ended with the same population.  The same run varies by up to 10-15 %
   between rounds on a small VM, so use several rounds (``--repeats 6``).
2. Scaling: the same batch of PPO evaluations through the evaluator pool with one and with two
   evaluator nodes (best of ``--repeats``); prints evaluations per minute and the ratio.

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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgde_core import sample_random_body
from pgde_core.processes import NodeProcess, clean_shm, node_argv, ros_env
from pgde_evolver.config import EvolutionConfig
from pgde_evolver.loop import Candidate, EvalResult, run_evolution


def _cheap_config(budget: int, seed: int, run_id: str) -> EvolutionConfig:
    return EvolutionConfig(method='pgde', task='pgde/Walker-v0', seed=seed, budget=budget, population_size=4,
                           offspring_per_generation=4, run_id=run_id)


@dataclass
class RunTiming:
    """Where one run's loop time went (seconds)."""
    loop_s: float            # the loop, from its recorded generation summaries (no start-up, no discovery)
    compute_s: float         # evaluations as timed by the evaluator itself
    generate_s: float        # generator calls, as the loop waited for them
    population: list
    fitness: list

    @property
    def rest_s(self) -> float:
        """Dispatch, results, feedback, publishing, recording, selection."""
        return self.loop_s - self.compute_s - self.generate_s


def _timing(result, generate_s: float) -> RunTiming:
    compute = sum(r.wall_time_s for s in result.summaries for r in s.offspring)
    return RunTiming(result.summaries[-1].wall_time_s, compute, generate_s,
                     [c.id for c in result.population], list(result.fitness))


def in_process(config: EvolutionConfig, mode: str, generator) -> RunTiming:
    from pgde_evaluator.evaluation import evaluate_body

    def evaluate_batch(candidates):
        out = []
        for c in candidates:
            # train_steps 0 is None here, the mode's default, as it is in a goal
            o = evaluate_body(c.body, config.task, mode, config.train_steps or None, c.seed)
            out.append(EvalResult(c, o.fitness, True, '', 'in-process', o.wall_time_s, o.env_steps))
        return out

    generate_s = []

    def generate(**kwargs):
        t0 = time.monotonic()
        try:
            return generator.generate(**kwargs)
        finally:
            generate_s.append(time.monotonic() - t0)

    result = run_evolution(config, evaluate_batch, generate, progress=None)
    return _timing(result, sum(generate_s))


def _children(specs, out_dir: Path):
    return [NodeProcess(node_argv(package, exe, name, params), log_path=out_dir / f'{name}.log', name=name).start()
            for package, exe, name, params in specs]


def _with_node(fn, **node_kwargs):
    """Run fn(node) with an rclpy node spinning in a thread; always shut down cleanly."""
    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from pgde_evolver.node import EvolverNode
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


def over_ros(config: EvolutionConfig, out_dir: Path) -> RunTiming:
    """One run of the evolver node against the evaluator and generator nodes already up."""
    from rclpy.parameter import Parameter
    params = [Parameter(k, value=v) for k, v in config.to_dict().items() if k != 'record_dir']
    params += [Parameter('output_dir', value=str(out_dir)), Parameter('spawn_local', value=False),
               Parameter('report', value=False), Parameter('discovery_wait_s', value=30.0)]
    return _with_node(lambda node: _timing(node.run(), sum(node.generator_client.call_s)),
                      parameter_overrides=params)


def overhead(budget: int, seed: int, mode: str, repeats: int, out_dir: Path) -> dict:
    """Both ways ``repeats`` times, alternating; the fastest run of each way is compared (as timeit
    does: the others carry noise from the rest of the machine, not cost of the path).

    Both ways keep their evaluator and generator for all rounds (one process, or one node each, as
    a deployment keeps its nodes between runs), so both are cold in round 1 and warm later; each
    round is a new run id, so no round finds the generator's regressor already trained.
    """
    import torch
    from pgde_generator.generator import OffspringGenerator
    torch.set_num_threads(1)  # as the generator node
    generator = OffspringGenerator()
    procs = _children([('pgde_evaluator', 'evaluator', 'bench_evaluator', {'mode': mode}),
                       ('pgde_generator', 'generator', 'generator', {})], out_dir)
    runs = {'in-process': [], 'ROS': []}

    def added_ms(in_process_s: float, ros_s: float) -> float:
        """Milliseconds per evaluation that the ROS way took over the in-process way."""
        return 1000.0 * (ros_s - in_process_s) / budget

    try:
        for r in range(repeats):
            runs['in-process'].append(in_process(_cheap_config(budget, seed, f'overhead-{r}'), mode, generator))
            ros_dir = out_dir / f'ros{r}'
            ros_dir.mkdir(parents=True, exist_ok=True)
            runs['ROS'].append(over_ros(_cheap_config(budget, seed, f'overhead-{r}'), ros_dir))
            t_in, t_ros = runs['in-process'][-1].loop_s, runs['ROS'][-1].loop_s
            print(f'  round {r + 1}/{repeats}: in-process {t_in:.2f} s, over ROS {t_ros:.2f} s: '
                  f'{added_ms(t_in, t_ros):+.1f} ms per evaluation')
    finally:
        for p in procs:
            p.stop()
    t_in, t_ros = (min(v, key=lambda t: t.loop_s) for v in runs.values())
    print(f'  {"fastest of each (s)":24s} {"in-process":>10s} {"over ROS":>10s} {"added ms/eval":>14s}')
    for label, attr in (('evaluator compute', 'compute_s'), ('generator calls', 'generate_s'),
                        ('dispatch, recording, rest', 'rest_s'), ('loop total', 'loop_s')):
        a, b = getattr(t_in, attr), getattr(t_ros, attr)
        print(f'  {label:24s} {a:10.2f} {b:10.2f} {added_ms(a, b):+14.1f}')
    same = all(a.population == b.population and np.allclose(a.fitness, b.fitness)
               for a, b in zip(runs['in-process'], runs['ROS']))
    fastest = added_ms(t_in.loop_s, t_ros.loop_s)
    per_round = [added_ms(a.loop_s, b.loop_s) for a, b in zip(runs['in-process'], runs['ROS'])]
    print(f'  ROS adds {fastest:.1f} ms per evaluation, fastest run of each way (target <= 50); per round: '
          f'median {np.median(per_round):.1f}, range {min(per_round):.1f} to {max(per_round):.1f}; '
          f'same final population both ways in every round: {same}')
    return dict(inprocess_s=round(t_in.loop_s, 3), ros_s=round(t_ros.loop_s, 3),
                added_ms_per_eval=round(fastest, 2), same_population=bool(same),
                added_ms_per_round=[round(v, 2) for v in per_round],
                added_ms_median_round=round(float(np.median(per_round)), 2),
                added_ms_compute=round(added_ms(t_in.compute_s, t_ros.compute_s), 2),
                added_ms_generator=round(added_ms(t_in.generate_s, t_ros.generate_s), 2),
                added_ms_rest=round(added_ms(t_in.rest_s, t_ros.rest_s), 2),
                inprocess_runs_s=[round(t.loop_s, 3) for t in runs['in-process']],
                ros_runs_s=[round(t.loop_s, 3) for t in runs['ROS']])


def _pool_batch_s(n_evaluators: int, bodies, steps: int, out_dir: Path) -> float:
    """Wall time of one batch of PPO evaluations through the pool with n evaluator nodes."""
    from rclpy.parameter import Parameter
    from pgde_evolver.ros_clients import EvaluatorPool
    procs = _children([('pgde_evaluator', 'evaluator', f'scale{n_evaluators}_{i}', {'mode': 'ppo'})
                       for i in range(n_evaluators)], out_dir)

    def timed(node):
        pool = EvaluatorPool(node, 'pgde/Walker-v0', steps)
        deadline = time.monotonic() + 120
        while len(pool.discover()) < n_evaluators and time.monotonic() < deadline:
            time.sleep(0.2)
        cands = [Candidate(b, f'{n_evaluators}-{i}', 'random', (), 0, i) for i, b in enumerate(bodies)]
        t0 = time.monotonic()
        results = pool.evaluate_batch(cands)
        assert all(r.ok for r in results), [r.error for r in results if not r.ok]
        return time.monotonic() - t0
    try:
        return _with_node(timed, parameter_overrides=[Parameter('output_dir', value=str(out_dir))])
    finally:
        for p in procs:
            p.stop()


def scaling(n_bodies: int, steps: int, repeats: int, out_dir: Path, seed: int = 0):
    """Evaluations per minute of one vs two PPO evaluator nodes on the same batch (best of ``repeats``)."""
    rng = np.random.default_rng(seed)
    bodies = [sample_random_body(rng) for _ in range(n_bodies)]
    walls = {1: [], 2: []}
    for r in range(repeats):
        for n in walls:
            walls[n].append(_pool_batch_s(n, bodies, steps, out_dir))
            print(f'  round {r + 1}/{repeats}, {n} evaluator(s): {n_bodies} PPO evaluations of {steps} steps '
                  f'in {walls[n][-1]:.1f} s = {60.0 * n_bodies / walls[n][-1]:.2f} evaluations/min')
    return {n: 60.0 * n_bodies / min(w) for n, w in walls.items()}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--budget', type=int, default=24, help='evaluations of the overhead run')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--mode', default='open_loop', help='evaluator mode of the overhead run')
    parser.add_argument('--repeats', type=int, default=2, help='rounds of the overhead run, each way')
    parser.add_argument('--ppo-bodies', type=int, default=12, help='PPO evaluations of the scaling test (0 = skip)')
    parser.add_argument('--ppo-steps', type=int, default=20000, help='PPO steps per evaluation in the scaling test')
    args = parser.parse_args(argv)
    os.environ.update({k: v for k, v in ros_env().items() if k.startswith('ROS_')})
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(40, 99)))
    out_dir = Path(tempfile.mkdtemp(prefix='pgde-overhead-'))
    figures = {}
    try:
        print(f'overhead: seeded PGDE run, {args.budget} evaluations, evaluator mode {args.mode}, '
              f'{args.repeats} round(s)')
        figures.update(overhead(args.budget, args.seed, args.mode, args.repeats, out_dir))
        if args.ppo_bodies:
            print(f'scaling: {args.ppo_bodies} PPO evaluations, one vs two evaluators')
            rates = scaling(args.ppo_bodies, args.ppo_steps, args.repeats, out_dir, args.seed)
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
