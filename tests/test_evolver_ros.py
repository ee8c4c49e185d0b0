"""Multi-process runs of the evolver over ROS: nodes as separate processes, the bag read back
with rosbags, an external evaluator, a killed evaluator, a killed-and-resumed evolver, replay."""

import signal
import threading

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from pgde_core.processes import wait_for
from pgde_interfaces.msg import Generation

from ros_testing import TESTS_DIR, read_bag_topics, record_reliability, ros2_run, ros_args

SMALL_RUN = dict(population_size=4, offspring_per_generation=4, seed=3, spawn_local=False, report=False,
                 discovery_wait_s=20.0, feedback_timeout_s=20.0)
# Open-loop evaluations a quarter of the default (12,000 env steps): these tests are about the plumbing,
# and a real evaluation's cost was most of their time.
CHEAP_STEPS = 3000
RUN_TIMEOUT_S = 240


def start_evolver(processes, out_dir, name='evolver', **params):
    args = ros_args(**dict(SMALL_RUN, output_dir=str(out_dir), **params))
    return processes.start(ros2_run('pgde_evolver', 'evolver', *args), name)


def finish(proc, timeout=RUN_TIMEOUT_S):
    proc.proc.wait(timeout)
    assert proc.proc.returncode == 0, proc.output()[-3000:]
    return proc.output()


def external(processes, name, delay=0.05):
    return processes.python(str(TESTS_DIR / 'external_evaluator.py'), name, str(delay), name=name)


def bag_of(out_dir, run_id):
    return out_dir / f'{run_id}.mcap'


def check_complete(topics, budget):
    evaluations = topics['/pgde/evaluations']
    ids = [e.body.id for e in evaluations]
    assert len(ids) == budget and len(set(ids)) == budget, 'every evaluation exactly once'
    gens = topics['/pgde/generation']
    assert [g.index for g in gens] == list(range(len(gens)))
    assert gens[-1].evaluations_used == budget
    return evaluations, gens


@pytest.mark.slow
def test_pgde_run_with_generator_and_two_evaluators(ros_node, processes, tmp_path):
    received = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ros_node.create_subscription(Generation, '/pgde/generation', received.append, qos)
    processes.start(ros2_run('pgde_generator', 'generator'), 'generator')
    for name in ('ev_a', 'ev_b'):
        processes.start(ros2_run('pgde_evaluator', 'evaluator', '--ros-args', '-r', f'__node:={name}',
                                 '-p', 'mode:=open_loop'), name)
    out = finish(start_evolver(processes, tmp_path, method='pgde', budget=12, run_id='pgde-ros',
                               train_steps=CHEAP_STEPS))
    evaluations, gens = check_complete(read_bag_topics(bag_of(tmp_path, 'pgde-ros')), 12)
    assert {e.evaluator for e in evaluations} == {'/pgde/ev_a', '/pgde/ev_b'}
    assert all(e.ok for e in evaluations)
    assert any(e.body.origin == 'diffusion' for e in evaluations), 'the generator made offspring'
    assert len(gens) == 3 and gens[-1].method == 'pgde'
    assert 'best' in out.lower()
    assert wait_for(lambda: len(received) == 3, 20), 'a subscriber sees every generation'

    # The same seed and config in one process, under another run id, give the same run.
    import torch
    from pgde_bench.ros_overhead import in_process
    from pgde_evolver.config import EvolutionConfig
    from pgde_generator.generator import OffspringGenerator
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as in the generator node: sampling is bitwise repeatable per thread count
    try:
        local = in_process(EvolutionConfig(method='pgde', budget=12, population_size=4, offspring_per_generation=4,
                                           seed=3, run_id='pgde-in-process', train_steps=CHEAP_STEPS),
                           'open_loop', OffspringGenerator())
    finally:
        torch.set_num_threads(threads)
    assert local.population == [m.id for m in gens[-1].population]
    assert local.fitness == list(gens[-1].population_fitness)


@pytest.mark.slow
def test_external_evaluator_and_replay(ros_node, processes, tmp_path):
    external(processes, 'my_evaluator')
    finish(start_evolver(processes, tmp_path, method='ga', budget=8, run_id='ext'))
    evaluations, gens = check_complete(read_bag_topics(bag_of(tmp_path, 'ext')), 8)
    assert {e.evaluator for e in evaluations} == {'/pgde/my_evaluator'}
    for e in evaluations:  # the external evaluator's own formula came through unchanged
        voxels = bytes(e.body.voxels)
        assert e.fitness == pytest.approx(sum(v in (3, 4) for v in voxels) + 0.1 * voxels.count(1))

    # replay republishes the recorded generations to a subscriber
    got = []
    done = threading.Event()

    def on_generation(msg):
        got.append(msg.index)
        if len(got) >= len(gens):
            done.set()

    ros_node.create_subscription(Generation, '/pgde/generation', on_generation, 100)
    replay = processes.start(ros2_run('pgde_evolver', 'replay', str(bag_of(tmp_path, 'ext')), '--rate', '0',
                                      '--wait-for-subscribers', '10'), 'replay')
    assert done.wait(60), replay.output()
    assert got[:len(gens)] == [g.index for g in gens]


@pytest.mark.slow
def test_killed_evaluator_mid_goal(processes, tmp_path):
    doomed = external(processes, 'doomed', delay=1.0)
    external(processes, 'survivor', delay=1.0)
    evolver = start_evolver(processes, tmp_path, method='ga', budget=10, run_id='kill-ev', feedback_timeout_s=3.0)
    assert wait_for(lambda: 'goal ' in doomed.output(), 60), evolver.output()
    lost_body = doomed.output().split('goal ')[1].split()[0]
    doomed.signal(signal.SIGKILL)
    finish(evolver)
    evaluations, _ = check_complete(read_bag_topics(bag_of(tmp_path, 'kill-ev')), 10)
    by_id = {e.body.id: e for e in evaluations}
    assert by_id[lost_body].evaluator == '/pgde/survivor', 'the lost goal was re-sent and finished'
    assert 're-sending' in evolver.output()
    record_reliability('fault', 'an evaluator killed (SIGKILL) mid-goal',
                       'goal re-sent to the other evaluator; run complete, 10 evaluations, each once')


@pytest.mark.slow
def test_killed_evolver_resumes_to_the_same_population(processes, tmp_path):
    from pgde_evolver.bag import BagError, read_run
    steady = external(processes, 'steady', delay=0.2)
    run = dict(method='ga', budget=20)
    victim = start_evolver(processes, tmp_path, run_id='victim', **run)
    bag = bag_of(tmp_path, 'victim')

    def two_generations_recorded():
        try:
            return len(read_run(bag).summaries) >= 2
        except (OSError, BagError):  # not yet created, or nothing complete in it yet
            return False

    assert wait_for(two_generations_recorded, RUN_TIMEOUT_S), victim.output()
    victim.signal(signal.SIGKILL)
    victim.proc.wait(10)
    partial = read_run(bag)
    assert partial.summaries[-1].evaluations_used < 20, 'killed before the end'
    in_bag = len(partial.evaluations)  # rosbags needs the footer a killed writer never wrote
    goals_before = steady.output().count('goal ')

    finish(start_evolver(processes, tmp_path, name='resumed', resume=str(bag), **run))
    resumed_bag = tmp_path / 'victim.resume1.mcap'
    evaluations, gens = check_complete(read_bag_topics(resumed_bag), 20)
    assert steady.output().count('goal ') - goals_before == 20 - in_bag, 'what the bag holds is not re-evaluated'

    finish(start_evolver(processes, tmp_path, name='reference', run_id='reference', **run))
    _, ref_gens = check_complete(read_bag_topics(bag_of(tmp_path, 'reference')), 20)
    assert [m.id for m in gens[-1].population] == [m.id for m in ref_gens[-1].population]
    assert list(gens[-1].population_fitness) == list(ref_gens[-1].population_fitness)
    record_reliability('fault', f'the evolver killed (SIGKILL) after {partial.summaries[-1].evaluations_used}/20 '
                       'evaluations, then resume:=<bag>', 'resumed run complete, nothing re-evaluated, final '
                       'population identical to an uninterrupted run')


@pytest.mark.slow
def test_one_command_starts_and_stops_local_nodes(processes, tmp_path):
    """No evaluator or generator on the graph: the evolver starts its own, runs, reports, stops them."""
    import re
    import psutil
    evolver = start_evolver(processes, tmp_path, method='pgde', budget=8, run_id='local', spawn_local=True,
                            local_evaluators=2, evaluator_mode='open_loop', discovery_wait_s=2.0, report=True,
                            train_steps=CHEAP_STEPS)
    out = finish(evolver, timeout=400)
    pids = [int(p) for p in re.findall(r'\(pid (\d+)\)', out)]
    assert len(pids) == 3, out  # two evaluators and a generator
    assert not any(psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE for p in pids)
    evaluations, gens = check_complete(read_bag_topics(bag_of(tmp_path, 'local')), 8)
    assert {e.evaluator for e in evaluations} <= {'/pgde/evaluator_0', '/pgde/evaluator_1'}
    report = tmp_path / 'local_report'
    pngs = sorted(report.glob('*.png'))
    assert pngs and all(p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' for p in pngs), list(report.iterdir())
