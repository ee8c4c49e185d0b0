"""Load: four evaluators (cheap mode), a generator and the evolver for many evaluations.

Checks: no message lost (the bag and a subscriber both hold every evaluation and generation),
memory of the evolver bounded per generation, no stale /dev/shm files left by the project's
processes.  CI runs the short variant; PGDE_LONG_TESTS=1 runs 300 evaluations.
"""

import os
import threading

import psutil
import pytest

from pgde_core.processes import stale_shm_files, wait_for
from pgde_interfaces.msg import Evaluation, Generation
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ros_testing import read_bag_topics, record_reliability, ros2_run
from test_evolver_ros import CHEAP_STEPS, bag_of, check_complete, finish, start_evolver

LONG = os.environ.get('PGDE_LONG_TESTS') == '1'
BUDGET = 300 if LONG else 60
MAX_GROWTH_MB_PER_GENERATION = 3.0


@pytest.mark.slow
def test_soak_four_evaluators(ros_node, processes, tmp_path):
    stale_before = stale_shm_files()
    evaluations, generations, rss = [], [], []
    lock = threading.Lock()
    evolver_holder = {}

    def on_generation(msg):
        with lock:
            generations.append(msg.index)
            proc = evolver_holder.get('p')
            if proc is not None and proc.alive():
                rss.append(psutil.Process(proc.pid).memory_info().rss / 2**20)

    latched = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ros_node.create_subscription(Generation, '/pgde/generation', on_generation, latched)
    ros_node.create_subscription(Evaluation, '/pgde/evaluations', evaluations.append,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    processes.start(ros2_run('pgde_generator', 'generator'), 'generator')
    # /pgde/evaluations is volatile: a message published before the evolver's publisher has matched this
    # subscription is not delivered to it.  So the evaluators start only once this node sees that publisher:
    # no evaluation can be published before then.
    evolver = start_evolver(processes, tmp_path, method='pgde', budget=BUDGET, population_size=10,
                            offspring_per_generation=10, run_id='soak', train_steps=CHEAP_STEPS,
                            discovery_wait_s=60.0)
    evolver_holder['p'] = evolver
    assert wait_for(lambda: ros_node.count_publishers('/pgde/evaluations') >= 1, 30)
    for i in range(4):
        processes.start(ros2_run('pgde_evaluator', 'evaluator', '--ros-args', '-r', f'__node:=soak_{i}',
                                 '-p', 'mode:=open_loop'), f'soak_{i}')
    finish(evolver, timeout=1800 if LONG else 600)
    topics = read_bag_topics(bag_of(tmp_path, 'soak'))
    recorded, gens = check_complete(topics, BUDGET)
    assert wait_for(lambda: len(evaluations) == BUDGET and len(generations) == len(gens), 20), \
        f'subscriber got {len(evaluations)} evaluations and {len(generations)} generations'
    assert sorted(e.body.id for e in evaluations) == sorted(e.body.id for e in recorded)
    assert len(rss) >= 3
    growth = (rss[-1] - rss[1]) / (len(rss) - 2)
    assert growth <= MAX_GROWTH_MB_PER_GENERATION, f'evolver RSS per generation: {rss}'
    for proc in processes.started:
        proc.stop()
    new_stale = stale_shm_files() - stale_before
    assert not new_stale, f'stale shared-memory files left: {sorted(new_stale)[:5]}'
    record_reliability('load', f'4 evaluators + generator + evolver, {BUDGET} evaluations ({CHEAP_STEPS}-step '
                       f'open-loop) in {len(gens)} generations',
                       f'{len(evaluations)}/{BUDGET} evaluations and {len(generations)}/{len(gens)} generations '
                       f'received, evolver RSS {rss[1]:.0f}->{rss[-1]:.0f} MB ({growth:+.2f} MB/generation), '
                       '0 stale /dev/shm files')
