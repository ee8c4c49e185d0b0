"""Evaluator capacity: an evaluator node with max_concurrent_goals N serves N goals at once in worker
processes, advertises N on <action>/capacity, and the evolver's pool keeps N goals in flight on it;
the results are those of the same evaluations one at a time; a worker that dies fails its goal only."""

import signal
import threading
import time

import numpy as np
import psutil
import pytest

from pgde_core import sample_random_body
from pgde_core.processes import wait_for
from pgde_core.ros_conversion import body_to_msg
from pgde_evolver.loop import Candidate
from pgde_evolver.ros_clients import EvaluatorPool, SafeActionClient
from pgde_interfaces.action import EvaluateMorphology

from ros_testing import ros2_run

STEPS = 3000      # open-loop steps per evaluation: long enough that goals overlap, short enough to be cheap
WAIT_S = 60.0


def start_evaluator(processes, name, capacity):
    return processes.start(ros2_run('pgde_evaluator', 'evaluator', '--ros-args', '-r', f'__node:={name}',
                                    '-p', 'mode:=open_loop', '-p', f'max_concurrent_goals:={capacity}'), name)


def candidates(n):
    rng = np.random.default_rng(7)
    return [Candidate(sample_random_body(rng), f'body{i}', 'random', (), 0, 100 + i) for i in range(n)]


def run_batch(node, action, capacity, cands):
    """The batch through a pool that sees only ``action``; returns (fitness list, the pool's evaluator)."""
    pool = EvaluatorPool(node, 'pgde/Walker-v0', STEPS, feedback_timeout_s=WAIT_S)
    assert wait_for(lambda: action in pool.discover() and pool.evaluators[action].capacity == capacity, WAIT_S), \
        f'{action} with capacity {capacity} not seen: {pool.evaluators}'
    results = pool.evaluate_batch(cands)
    assert all(r.ok for r in results), [r.error for r in results]
    assert {r.evaluator for r in results} == {action.rsplit('/', 1)[0]}
    return [r.fitness for r in results], pool.evaluators[action]


@pytest.mark.slow
def test_capacity_three_gets_three_goals_at_once_with_the_results_of_capacity_one(ros_node, processes):
    cands = candidates(6)
    wide = start_evaluator(processes, 'wide', 3)
    fitness_3, ev = run_batch(ros_node, '/pgde/wide/evaluate', 3, cands)
    assert ev.most_in_flight == 3 and ev.stats['rejected'] == 0, ev.stats
    wide.stop()

    start_evaluator(processes, 'narrow', 1)
    fitness_1, ev = run_batch(ros_node, '/pgde/narrow/evaluate', 1, cands)
    assert ev.most_in_flight == 1
    assert fitness_3 == fitness_1, 'the same evaluations in worker processes give the same fitness'


@pytest.mark.slow
def test_a_full_evaluator_rejects_the_goal_beyond_its_capacity(ros_node, processes):
    start_evaluator(processes, 'pair', 2)
    client = SafeActionClient(ros_node, EvaluateMorphology, '/pgde/pair/evaluate')
    assert client.wait_for_server(timeout_sec=WAIT_S)
    handles = []
    for c in candidates(3):  # one after another, each answered before the next is sent
        future = client.send_goal_async(EvaluateMorphology.Goal(body=body_to_msg(c.body, body_id=c.id),
                                                                train_steps=60000, seed=c.seed))
        assert wait_for(future.done, 5), 'a goal is answered at once, even while the node is full'
        handles.append(future.result())
    assert [h.accepted for h in handles] == [True, True, False]
    for h in handles[:2]:  # cancelled goals stop at their next env step, in their worker processes
        h.cancel_goal_async()
    results = [h.get_result_async() for h in handles[:2]]
    assert wait_for(lambda: all(f.done() for f in results), WAIT_S)
    assert [f.result().result.evaluation.error for f in results] == ['cancelled', 'cancelled']


@pytest.mark.parametrize('value', [0, -2])
def test_a_capacity_below_one_stops_the_node_with_a_clear_message(processes, value):
    proc = start_evaluator(processes, f'bad{-value}', value)
    proc.proc.wait(WAIT_S)
    assert proc.proc.returncode == 2
    assert 'max_concurrent_goals' in proc.output()


@pytest.mark.slow
def test_a_dead_worker_fails_its_goal_only_and_is_replaced(ros_node, processes):
    node = start_evaluator(processes, 'fragile', 2)
    client = SafeActionClient(ros_node, EvaluateMorphology, '/pgde/fragile/evaluate')
    assert client.wait_for_server(timeout_sec=WAIT_S)
    assert wait_for(lambda: 'serving' in node.output(), WAIT_S)
    long, short = candidates(2)

    def send(cand, steps):
        future = client.send_goal_async(EvaluateMorphology.Goal(body=body_to_msg(cand.body, body_id=cand.id),
                                                                train_steps=steps, seed=cand.seed))
        assert wait_for(future.done, WAIT_S) and future.result().accepted
        result = future.result().get_result_async()
        assert wait_for(result.done, WAIT_S)
        return result.result().result.evaluation

    workers = [p for p in psutil.Process(node.pid).children() if 'spawn_main' in ' '.join(p.cmdline())]
    assert len(workers) == 2, workers
    outcome = {}
    waiter = threading.Thread(target=lambda: outcome.update(ev=send(long, 10_000_000)))
    waiter.start()
    busy = None
    deadline = time.monotonic() + WAIT_S
    while busy is None and time.monotonic() < deadline:  # the worker that evaluates is the one using CPU
        before = [w.cpu_times().user for w in workers]
        time.sleep(0.5)
        used = [w.cpu_times().user - b for w, b in zip(workers, before)]
        busy = workers[used.index(max(used))] if max(used) > 0.2 else None
    assert busy is not None, 'no worker took the goal'
    busy.send_signal(signal.SIGKILL)
    waiter.join(WAIT_S)
    assert not outcome['ev'].ok and 'worker process died' in outcome['ev'].error, outcome['ev']
    assert send(short, 1000).ok, 'the node goes on serving, with a fresh worker'


def test_waiting_for_evaluators_lets_discovery_settle():
    """Discovery finds servers one by one: with settle_s the pool waits until none new has come up."""
    def scripted_pool(seen):
        pool = EvaluatorPool(None, 'pgde/Walker-v0', STEPS, log=print)
        calls = iter(seen)
        pool.discover = lambda: next(calls, seen[-1])
        return pool

    # nothing, then 'a' alone for 3 polls (about 0.3 s), then 'a' and 'b' from there on
    seen = [[], [], ['a'], ['a'], ['a'], ['a', 'b']]
    assert scripted_pool(seen).wait_for_evaluators(10.0) == ['a']
    t0 = time.monotonic()
    assert scripted_pool(seen).wait_for_evaluators(10.0, settle_s=1.0) == ['a', 'b']
    assert time.monotonic() - t0 >= 1.0
    assert scripted_pool([[]]).wait_for_evaluators(0.3, settle_s=1.0) == []
