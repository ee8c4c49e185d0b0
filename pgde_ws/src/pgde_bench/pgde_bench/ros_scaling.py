"""What a pool of ROS evaluators buys the bench: ``bench --on-ros`` with one and with many stand-in evaluators.

    python -m pgde_bench.ros_scaling [--evaluators 16] [--seconds 1.0] [--seeds-one 1] [--seeds-many 8] [--json]

A stand-in evaluator takes a fixed time per body (``--seconds``, slept, so it costs no CPU) and
answers with a made-up deterministic fitness (the body's mean voxel value), so the figure measures
the coordination - the bench's dispatch over the shared pool, results back to the runs, their
recording, the runs' own work between generations - and not this machine's cores.  All stand-ins
run as separate nodes in one child process (``--serve N SECONDS``), each with capacity one.

The bench is the same both times: GA and random search (no generator, whose compute is the
method's, not coordination), Walker-v0, population 8, 4 offspring, budget 24, with
``--seeds-one`` seeds for one evaluator and ``--seeds-many`` for many (a rate, so the sizes may
differ; the larger bench keeps the many evaluators busy long enough to measure).  Each prints its
evaluations per minute from the first goal to the last result, and the ratio; --json prints
them as one JSON object last.  Everything stays on loopback in a random ROS domain.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import threading
import time
from functools import partial
from pathlib import Path

from pgde_core.processes import NodeProcess, clean_shm, ros_env, wait_for

PRESET = dict(budget={'default': 24}, evaluator={'mode': 'stand-in', 'steps': 0},
              evolution={'population_size': 8, 'offspring_per_generation': 4},
              comparison={'tasks': ['Walker-v0'], 'methods': ['ga', 'random']},
              ablation={'tasks': [], 'methods': []}, source='ros_scaling')
READY = 'stand-in evaluators ready'
FEEDBACK_SLICES = 4   # feedback messages per goal, as a real evaluator sends them while it trains


def serve(count: int, seconds: float) -> int:
    """Run ``count`` stand-in evaluator nodes (/pgde/standin_<i>) in this process until SIGINT."""
    import numpy as np
    import rclpy
    from rclpy.action import ActionServer, GoalResponse
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    from pgde_interfaces.action import EvaluateMorphology

    busy, lock = set(), threading.Lock()  # names of the stand-ins with a goal; each takes one at a time

    def on_goal(name, _goal):
        with lock:
            if name in busy:
                return GoalResponse.REJECT
            busy.add(name)
        return GoalResponse.ACCEPT

    def execute(name, goal_handle):
        try:
            goal = goal_handle.request
            for i in range(FEEDBACK_SLICES):
                time.sleep(seconds / FEEDBACK_SLICES)
                goal_handle.publish_feedback(EvaluateMorphology.Feedback(progress=(i + 1) / FEEDBACK_SLICES))
            result = EvaluateMorphology.Result()
            ev = result.evaluation
            ev.body, ev.task, ev.seed, ev.generation = goal.body, goal.task, goal.seed, goal.generation
            ev.fitness = float(np.frombuffer(bytes(goal.body.voxels), dtype=np.uint8).mean())
            ev.ok, ev.evaluator, ev.wall_time_s = True, name, seconds
            goal_handle.succeed()
            return result
        finally:
            with lock:
                busy.discard(name)

    rclpy.init()
    nodes = [rclpy.create_node(f'standin_{i}', namespace='/pgde') for i in range(count)]
    group = ReentrantCallbackGroup()
    servers = [ActionServer(n, EvaluateMorphology, '~/evaluate', partial(execute, n.get_fully_qualified_name()),
                            goal_callback=partial(on_goal, n.get_fully_qualified_name()), callback_group=group)
               for n in nodes]
    executor = MultiThreadedExecutor(num_threads=count + 2)  # a thread per goal, two for requests
    for n in nodes:
        executor.add_node(n)
    print(f'{READY}: {len(servers)} x {seconds} s per body', flush=True)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
    return 0


def measure(count: int, seconds: float, seeds: int, out: Path) -> dict:
    """One bench --on-ros against ``count`` stand-ins; its evaluations per minute and size."""
    from .bench import run_bench_on_ros
    from .presets import run_specs
    standins = NodeProcess([sys.executable, '-m', 'pgde_bench.ros_scaling', '--serve', str(count), str(seconds)],
                           log_path=out / f'standins{count}.log', name=f'standins{count}').start()
    try:
        if not wait_for(lambda: READY in standins.output() or not standins.alive(), 120):
            raise RuntimeError(f'stand-in evaluators did not start: {standins.output()[-2000:]}')
        specs = run_specs(PRESET, seeds=list(range(seeds)))
        t0 = time.monotonic()
        infos, runs, rate = run_bench_on_ros(PRESET, specs, out / f'bench{count}', None, None, 60.0,
                                             log=lambda line: None)
        wall = time.monotonic() - t0
    finally:
        standins.stop()
    failed = [i['error'] for i in infos if i['error']]
    if failed:
        raise RuntimeError(f'{len(failed)} run(s) failed: {failed[0]}')
    evaluations, rate = rate['evaluations'], rate['per_minute']
    print(f'  {count:2d} stand-in evaluator(s), {seconds} s per body: {len(specs)} runs, {runs} at once, '
          f'{evaluations} evaluations, {rate:.1f} per minute from the first goal to the last result; '
          f'{60 * evaluations / wall:.1f} per minute end to end ({wall:.1f} s, start-up of the workers included)')
    return dict(evaluators=count, runs=len(specs), runs_at_once=runs, evaluations=evaluations,
                evaluations_per_min=round(rate, 2), wall_s=round(wall, 2),
                evaluations_per_min_end_to_end=round(60 * evaluations / wall, 2))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--evaluators', type=int, default=16, help='stand-ins of the second bench (default 16)')
    parser.add_argument('--seconds', type=float, default=1.0, help='fixed time per body (default 1.0)')
    parser.add_argument('--seeds-one', type=int, default=1, help='seeds of the bench with one evaluator (default 1)')
    parser.add_argument('--seeds-many', type=int, default=8, help='seeds of the bench with many (default 8)')
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--serve', nargs=2, metavar=('COUNT', 'SECONDS'), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve:
        return serve(int(args.serve[0]), float(args.serve[1]))
    if args.evaluators < 1 or args.seconds <= 0 or args.seeds_one < 1 or args.seeds_many < 1:
        parser.error('--evaluators and the seeds must be >= 1, --seconds > 0')
    os.environ.update({k: v for k, v in ros_env().items() if k.startswith('ROS_')})
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(40, 99)))
    out = Path(tempfile.mkdtemp(prefix='pgde-ros-scaling-'))
    print(f'bench --on-ros, GA and random on Walker-v0 (budget 24), stand-in evaluators of {args.seconds} s per body; '
          f'bags in {out}')
    try:
        one = measure(1, args.seconds, args.seeds_one, out)
        many = measure(args.evaluators, args.seconds, args.seeds_many, out)
    finally:
        clean_shm()
    ratio = many['evaluations_per_min'] / one['evaluations_per_min']
    end_to_end = many['evaluations_per_min_end_to_end'] / one['evaluations_per_min_end_to_end']
    print(f'  {args.evaluators} evaluators give {ratio:.2f}x the evaluations per minute of one '
          f'(ideal {args.evaluators}; target >= 12 for 16); end to end {end_to_end:.2f}x')
    if args.json:
        print(json.dumps(dict(one=one, many=many, ratio=round(ratio, 3), ratio_end_to_end=round(end_to_end, 3))))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
