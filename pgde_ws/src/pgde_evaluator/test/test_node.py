"""The evaluator node across processes: round trip, errors, one goal at a time, cancel, side by side, SIGINT.

The nodes run as subprocesses (python -m pgde_evaluator.node) on a random
ROS_DOMAIN_ID with discovery kept on localhost; the test talks to them with an
rclpy ActionClient.  Every wait is bounded.
"""

import math
import os
import random
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')
pytest.importorskip('pgde_interfaces')

from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient, get_action_names_and_types  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from pgde_core import SPEED_BOT  # noqa: E402
from pgde_core.ros_conversion import body_to_msg  # noqa: E402
from pgde_interfaces.action import EvaluateMorphology  # noqa: E402
from pgde_interfaces.msg import Morphology  # noqa: E402

ACTION_TYPE = 'pgde_interfaces/action/EvaluateMorphology'
WAIT_S = 60.0  # upper bound of any single wait (process start, discovery, an evaluation)


@pytest.fixture(scope='module')
def ros_env():
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(40, 99)), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


def start_evaluator(env, *ros_args):
    return subprocess.Popen([sys.executable, '-m', 'pgde_evaluator.node', '--ros-args', *ros_args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop(proc):
    """SIGINT, then a bounded wait; returns the exit code and the output."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        return None, out
    return proc.returncode, out


class Client:
    """A test-side rclpy node with an executor spinning in a thread."""

    def __init__(self, domain_id):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('evaluator_test_client', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        self.clients = {}

    def action(self, name):
        if name not in self.clients:
            self.clients[name] = ActionClient(self.node, EvaluateMorphology, name)
            assert self.clients[name].wait_for_server(timeout_sec=WAIT_S), f'no action server {name}'
        return self.clients[name]

    def send(self, name, body_msg, task='', train_steps=0, seed=0, generation=-1, feedback=None):
        goal = EvaluateMorphology.Goal(body=body_msg, task=task, train_steps=train_steps, seed=seed,
                                       generation=generation)
        return wait(self.action(name).send_goal_async(goal, feedback_callback=feedback))

    def close(self):
        for c in self.clients.values():
            c.destroy()
        self.executor.shutdown()
        self.thread.join(timeout=WAIT_S)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def wait(future, timeout=WAIT_S):
    deadline = time.monotonic() + timeout
    while not future.done():
        assert time.monotonic() < deadline, 'timed out waiting for a ROS future'
        time.sleep(0.01)
    return future.result()


def wait_until(predicate, timeout=WAIT_S):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, 'timed out waiting for a condition'
        time.sleep(0.01)


@pytest.fixture(scope='module')
def cheap_node(ros_env):
    """A default-named evaluator (/pgde/evaluator) in open_loop mode with a small budget and seed offset 5."""
    proc = start_evaluator(ros_env, '-p', 'mode:=open_loop', '-p', 'train_steps:=2000', '-p', 'seed_offset:=5')
    client = Client(int(ros_env['ROS_DOMAIN_ID']))
    yield client
    client.close()
    rc, out = stop(proc)
    assert rc == 0, f'evaluator exited with {rc}:\n{out}'


def test_round_trip_goal_feedback_result(cheap_node):
    feedback = []
    handle = cheap_node.send('/pgde/evaluator/evaluate', body_to_msg(SPEED_BOT, origin='init'), seed=7,
                             generation=3, feedback=lambda fb: feedback.append(fb.feedback))
    assert handle.accepted
    res = wait(handle.get_result_async())
    ev = res.result.evaluation
    assert res.status == GoalStatus.STATUS_SUCCEEDED, ev.error
    assert ev.ok and ev.error == '' and math.isfinite(ev.fitness)
    assert ev.task == 'pgde/Walker-v0' and ev.evaluator == '/pgde/evaluator'
    assert ev.seed == 12 and ev.generation == 3 and ev.body.origin == 'init'
    assert ev.env_steps >= 2000 and ev.wall_time_s > 0
    assert feedback and all(0.0 <= fb.progress <= 1.0 for fb in feedback)


@pytest.mark.parametrize('goal, reason', [
    (dict(body_msg=body_to_msg(np.array([[3, 0, 3]]))), 'disconnected'),
    (dict(body_msg=body_to_msg(np.array([[1, 2, 1]]))), 'no_actuator'),
    (dict(body_msg=Morphology(height=2, width=2, voxels=bytes([3, 3, 3]))), 'bad_size'),
    (dict(body_msg=Morphology(height=1, width=2, voxels=bytes([3, 9]))), 'unknown_type'),
    (dict(body_msg=body_to_msg(SPEED_BOT), task='pgde/NoSuchTask-v0'), 'unknown task'),
    (dict(body_msg=body_to_msg(SPEED_BOT), train_steps=2**63), 'steps must be in'),
])
def test_bad_goal_gives_error_result_and_node_keeps_serving(cheap_node, goal, reason):
    handle = cheap_node.send('/pgde/evaluator/evaluate', **goal)
    assert handle.accepted
    res = wait(handle.get_result_async())
    assert res.status == GoalStatus.STATUS_ABORTED
    assert not res.result.evaluation.ok and reason in res.result.evaluation.error
    ok = wait(cheap_node.send('/pgde/evaluator/evaluate', body_to_msg(SPEED_BOT), train_steps=500)
              .get_result_async())
    assert ok.result.evaluation.ok


def test_second_goal_is_rejected_while_busy_and_cancel_is_prompt(cheap_node):
    feedback = []
    long_goal = cheap_node.send('/pgde/evaluator/evaluate', body_to_msg(SPEED_BOT), train_steps=10_000_000,
                                feedback=lambda fb: feedback.append(fb.feedback))
    assert long_goal.accepted
    second = cheap_node.send('/pgde/evaluator/evaluate', body_to_msg(SPEED_BOT), train_steps=500)
    assert not second.accepted
    wait(long_goal.cancel_goal_async())
    res = wait(long_goal.get_result_async(), timeout=10.0)
    assert res.status == GoalStatus.STATUS_CANCELED
    assert not res.result.evaluation.ok and res.result.evaluation.error == 'cancelled'
    after = wait(cheap_node.send('/pgde/evaluator/evaluate', body_to_msg(SPEED_BOT), train_steps=500)
                 .get_result_async())
    assert after.result.evaluation.ok


@pytest.mark.slow
def test_side_by_side_found_by_type_ppo_cancels_mid_training_and_sigint_aborts_running_goal(ros_env, cheap_node):
    proc = start_evaluator(ros_env, '-r', '__node:=evaluator_b', '-p', 'feedback_period_s:=0.0')
    try:
        def servers():
            return sorted(name for name, types in get_action_names_and_types(cheap_node.node)
                          if ACTION_TYPE in types)
        wait_until(lambda: servers() == ['/pgde/evaluator/evaluate', '/pgde/evaluator_b/evaluate'])

        def start_long_ppo_goal():
            feedback = []
            handle = cheap_node.send('/pgde/evaluator_b/evaluate', body_to_msg(SPEED_BOT), train_steps=10_000_000,
                                     feedback=lambda fb: feedback.append(fb.feedback))
            assert handle.accepted
            wait_until(lambda: any(fb.steps_done > 0 for fb in feedback))  # PPO is training
            return handle

        handle = start_long_ppo_goal()
        wait(handle.cancel_goal_async())
        res = wait(handle.get_result_async(), timeout=10.0)
        assert res.status == GoalStatus.STATUS_CANCELED
        assert res.result.evaluation.evaluator == '/pgde/evaluator_b'

        handle = start_long_ppo_goal()
        result = handle.get_result_async()
        proc.send_signal(signal.SIGINT)
        res = wait(result, timeout=10.0)
        assert res.status == GoalStatus.STATUS_ABORTED
        assert res.result.evaluation.error == 'evaluator is shutting down'
        proc.wait(timeout=WAIT_S)  # exits by itself after the one SIGINT
    finally:
        rc, out = stop(proc)
    assert rc == 0, f'evaluator_b exited with {rc}:\n{out}'
    assert 'Traceback' not in out, out


@pytest.mark.parametrize('param, message', [
    ('mode:=magic', "parameter mode is 'magic'"),
    ('task:=pgde/Nowhere-v0', "parameter task: unknown task 'pgde/Nowhere-v0'")])
def test_bad_parameter_stops_the_node_with_a_clear_message(ros_env, param, message):
    proc = start_evaluator(ros_env, '-p', param)
    out, _ = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 2 and message in out, out
