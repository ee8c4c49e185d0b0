"""The evolver fails fast and stops cleanly: a local evaluator or generator that exits at start, a
task no evaluator serves, Ctrl-C (SIGINT) after the first generation and the printed resume command."""

import re
import shlex
import signal
import time
from pathlib import Path

import pytest

from pgde_core.processes import wait_for

from ros_testing import read_bag_topics, record_reliability, ros2_run, ros_args
from test_evolver_ros import SMALL_RUN, bag_of, check_complete, external, finish, start_evolver

KNOWN_TASKS = 'known tasks: pgde/Walker-v0'   # how our evaluator's own error goes on


def wait_exit(proc, timeout):
    proc.proc.wait(timeout)
    return proc.proc.returncode, proc.output()


def test_local_evaluator_that_exits_at_start_stops_the_evolver_at_once(processes, tmp_path):
    t0 = time.monotonic()
    evolver = start_evolver(processes, tmp_path, method='ga', budget=8, run_id='nope', task='pgde/Nope-v0',
                            spawn_local=True, local_evaluators=1, evaluator_mode='open_loop', discovery_wait_s=1.0)
    code, out = wait_exit(evolver, 120)
    ended, took = time.time(), time.monotonic() - t0
    assert code == 1, out
    match = re.search(r'local node evaluator_0 exited during start-up \(exit code 2\): (.*) \(log: (\S+)\)', out)
    assert match, out
    line, log = match.group(1), Path(match.group(2))
    assert "unknown task 'pgde/Nope-v0'" in line and KNOWN_TASKS in line
    assert log == tmp_path / 'nope_logs' / 'evaluator_0.log' and log.read_text().strip().splitlines()[-1] == line
    # The evaluator's last line was written when it gave up; the evolver was gone a few seconds later.
    assert ended - log.stat().st_mtime < 5.0, f'evolver exited {ended - log.stat().st_mtime:.1f} s after the evaluator'
    assert 'no evaluator on the graph' not in out
    record_reliability('fast failure', 'local evaluators for an unknown task (they exit at start)',
                       f'evolver stopped {took:.0f} s after its start, with the evaluator\'s error and log (exit 1)')


def evaluators_on_graph(node):
    from rclpy.action import get_action_names_and_types
    return {name for name, types in get_action_names_and_types(node)
            if 'pgde_interfaces/action/EvaluateMorphology' in types}


@pytest.mark.slow
def test_local_generator_that_exits_at_start_stops_the_evolver_at_once(processes, tmp_path):
    """A broken generator install (its package raises on import, first on the path the evolver's
    children inherit; the evolver itself never imports it) stands for any generator dying at start."""
    import os
    broken = tmp_path / 'broken' / 'pgde_generator'
    broken.mkdir(parents=True)
    (broken / '__init__.py').write_text("raise ImportError('pgde_generator is broken here (test)')\n")
    external(processes, 'steady')
    env = dict(os.environ, PYTHONPATH=f'{broken.parent}{os.pathsep}{os.environ.get("PYTHONPATH", "")}')
    args = ros_args(**dict(SMALL_RUN, output_dir=str(tmp_path), method='pgde', budget=8, run_id='nogen',
                           spawn_local=True, discovery_wait_s=1.0))
    code, out = wait_exit(processes.start(ros2_run('pgde_evolver', 'evolver', *args), 'evolver', env=env), 120)
    assert code == 1, out
    match = re.search(r'local node generator exited during start-up \(exit code 1\): (.*) \(log: (\S+)\)', out)
    assert match, out
    assert match.group(1) == 'ImportError: pgde_generator is broken here (test)'
    assert Path(match.group(2)) == tmp_path / 'nogen_logs' / 'generator.log'
    assert 'fall back to mutation' not in out


@pytest.mark.slow
def test_task_no_evaluator_serves_stops_the_run_and_a_refusing_evaluator_is_routed_around(ros_node, processes,
                                                                                          tmp_path):
    from pgde_evolver.bag import read_run
    processes.start(['ros2', 'run', 'pgde_evaluator', 'evaluator', '--ros-args', '-r', '__node:=ev_a',
                     '-p', 'mode:=open_loop'], 'ev_a')
    assert wait_for(lambda: 'serving' in processes.started[-1].output(), 60), processes.started[-1].output()
    t0 = time.monotonic()
    code, out = wait_exit(start_evolver(processes, tmp_path, method='ga', budget=8, run_id='unserved',
                                        task='pgde/Nope-v0'), 120)
    took = time.monotonic() - t0
    assert code == 1, out
    assert ("evolver: no evaluator on the graph can serve task 'pgde/Nope-v0': /pgde/ev_a/evaluate: "
            "unknown task 'pgde/Nope-v0'; " + KNOWN_TASKS) in out
    assert read_run(bag_of(tmp_path, 'unserved')).evaluations == [], 'no failed evaluation was recorded'
    # With one evaluator that serves every task beside it, the refusing one gets no more goals and the
    # run records no failure (even when the evolver starts with only the refusing one discovered).
    external(processes, 'serves_all')
    assert wait_for(lambda: '/pgde/serves_all/evaluate' in evaluators_on_graph(ros_node), 30)
    out = finish(start_evolver(processes, tmp_path, name='mixed', method='ga', budget=8, run_id='mixed',
                               task='pgde/Nope-v0'))
    evaluations, _ = check_complete(read_bag_topics(bag_of(tmp_path, 'mixed')), 8)
    assert all(e.ok for e in evaluations) and {e.evaluator for e in evaluations} == {'/pgde/serves_all'}
    assert out.count('cannot serve task') <= 1
    record_reliability('fast failure', 'a task that no evaluator on the graph serves',
                       f'evolver stopped {took:.0f} s after its start, naming each evaluator\'s error (exit 1); '
                       'beside one that serves it, the refusing evaluator got no more goals')


@pytest.mark.slow
def test_sigint_after_the_first_generation_stops_cleanly_and_the_printed_command_resumes(processes, tmp_path):
    steady = external(processes, 'steady', delay=0.2)
    run = dict(method='ga', budget=20)
    victim = start_evolver(processes, tmp_path, run_id='victim', **run)
    assert wait_for(lambda: re.search(r'^gen +0 ', victim.output(), re.M), 120), victim.output()
    victim.signal(signal.SIGINT)
    code, out = wait_exit(victim, 30)
    assert code == 130, out
    bag = bag_of(tmp_path, 'victim')
    match = re.search(r'evolver: interrupted \(SIGINT\) after generation (\d+) \((\d+)/20 evaluations\); '
                      r'the bag is complete up to there: (\S+)\nevolver: resume with: (.+)', out)
    assert match, out
    generation, command = int(match.group(1)), match.group(4)
    assert Path(match.group(3)) == bag and 'context is invalid' not in out and 'Traceback' not in out
    # A closed bag (rosbags needs its footer): every generation up to g, each with its picture.
    topics = read_bag_topics(bag)
    assert [g.index for g in topics['/pgde/generation']] == list(range(generation + 1))
    assert len(topics['/pgde/best_body_image']) == generation + 1
    assert topics['/pgde/generation'][-1].evaluations_used == int(match.group(2)) < 20
    evaluated = len(topics['/pgde/evaluations'])
    goals_before = steady.output().count('goal ')

    argv = shlex.split(command)
    assert argv[:4] == ['ros2', 'run', 'pgde_evolver', 'evolver'] and f'resume:={bag}' in argv
    finish(processes.start(argv, 'resumed'))
    evaluations, gens = check_complete(read_bag_topics(tmp_path / 'victim.resume1.mcap'), 20)
    assert steady.output().count('goal ') - goals_before == 20 - evaluated, 'what the bag holds is not re-evaluated'
    finish(start_evolver(processes, tmp_path, name='reference', run_id='reference', **run))
    _, ref_gens = check_complete(read_bag_topics(bag_of(tmp_path, 'reference')), 20)
    assert [m.id for m in gens[-1].population] == [m.id for m in ref_gens[-1].population]
    record_reliability('fault', f'Ctrl-C (SIGINT) to the evolver after generation {generation}',
                       'exit 130, closed bag up to that generation, the printed command resumed it to the '
                       'same final population as an uninterrupted run')
