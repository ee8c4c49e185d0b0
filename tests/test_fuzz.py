"""Bad input from the graph: >= 1,000 malformed goals to an evaluator and >= 1,000 malformed
requests to the generator; each gets a clear error and the node keeps serving good ones."""

import numpy as np
import pytest

from pgde_core.ros_conversion import body_to_msg
from pgde_core.processes import wait_for
from pgde_evolver.ros_clients import SafeActionClient
from pgde_interfaces.action import EvaluateMorphology
from pgde_interfaces.srv import GenerateOffspring

from fuzz_inputs import GOOD_BODY, bad_body, bad_fitness
from ros_testing import record_reliability, ros2_run

N_FUZZ = 1000
CALL_TIMEOUT_S = 30
POLL_S = 0.002


def send_goal(client, goal):
    sent = client.send_goal_async(goal)
    assert wait_for(sent.done, CALL_TIMEOUT_S, POLL_S), 'goal response'
    handle = sent.result()
    assert handle.accepted, 'an idle evaluator accepts a goal and answers it with a result'
    result = handle.get_result_async()
    assert wait_for(result.done, CALL_TIMEOUT_S, POLL_S), 'result'
    return result.result().result.evaluation


def bad_goal(rng):
    kind = rng.integers(3)
    if kind == 0:
        return EvaluateMorphology.Goal(body=bad_body(rng), task='pgde/Walker-v0', train_steps=100)
    if kind == 1:  # a good body on an unknown task
        return EvaluateMorphology.Goal(body=body_to_msg(GOOD_BODY), task=f'pgde/NoSuchTask-v{rng.integers(9)}',
                                       train_steps=100)
    return EvaluateMorphology.Goal(body=body_to_msg(GOOD_BODY), task='nonsense task id', train_steps=100)


@pytest.mark.slow
def test_evaluator_survives_malformed_goals(ros_node, processes):
    node = processes.start(ros2_run('pgde_evaluator', 'evaluator', '--ros-args', '-r', '__node:=fuzzed',
                                    '-p', 'mode:=open_loop'), 'fuzzed')
    # the evolver's client: rclpy 7.1's own can lose a fast answer (an error result) to the race of rclpy #1123
    # between this thread sending and the executor's thread taking the answer (seen once in CI, under load)
    client = SafeActionClient(ros_node, EvaluateMorphology, '/pgde/fuzzed/evaluate')
    assert client.wait_for_server(timeout_sec=30), node.output()
    rng = np.random.default_rng(0)
    errors = []
    for i in range(N_FUZZ):
        ev = send_goal(client, bad_goal(rng))
        assert not ev.ok and ev.error, f'goal {i} got no error'
        errors.append(ev.error)
        if i % 250 == 0:  # still serving real work
            good = send_goal(client, EvaluateMorphology.Goal(body=body_to_msg(GOOD_BODY), task='pgde/Walker-v0',
                                                            train_steps=600, seed=i))
            assert good.ok and np.isfinite(good.fitness), good.error
    assert node.alive()
    kinds = {e.split(':')[0] for e in errors}
    assert any('task' in e for e in errors) and any('invalid body' in e for e in errors), kinds
    record_reliability('bad input', f'{N_FUZZ} malformed goals to an evaluator (bad sizes, unknown voxel values, '
                       'disconnected, no actuator, unknown tasks)',
                       f'{N_FUZZ}/{N_FUZZ} clear errors, node kept serving')


def bad_request(rng):
    good = [body_to_msg(GOOD_BODY)]
    base = dict(run_id='fuzz', evaluated=good, fitness=[1.0], count=2, seed=1)
    kind = rng.integers(8)
    if kind == 0:
        base.update(evaluated=[], fitness=[])                      # empty batch
    elif kind == 1:
        base.update(fitness=[bad_fitness(rng)])                     # NaN / inf fitness
    elif kind == 2:
        base.update(count=int(rng.integers(257, 2**31)))            # huge count
    elif kind == 3:
        base.update(count=0)
    elif kind == 4:
        base.update(evaluated=[bad_body(rng)])                      # malformed body
    elif kind == 5:
        base.update(fitness=[1.0, 2.0])                             # length mismatch
    elif kind == 6:
        base.update(label_mode='nonsense')
    else:
        base.update(history_bodies=good, history_fitness=[1.0], history_batch_sizes=[5])  # sizes inconsistent
    return GenerateOffspring.Request(**base)


@pytest.mark.slow
def test_generator_survives_malformed_requests(ros_node, processes):
    node = processes.start(ros2_run('pgde_generator', 'generator'), 'generator')
    client = ros_node.create_client(GenerateOffspring, '/pgde/generate_offspring')
    assert client.wait_for_service(timeout_sec=60), node.output()
    rng = np.random.default_rng(1)
    for i in range(N_FUZZ):
        res = client.call(bad_request(rng), timeout_sec=CALL_TIMEOUT_S)
        assert res is not None and not res.ok and res.error and not res.bodies, f'request {i}'
        if i % 250 == 0:
            ok = client.call(GenerateOffspring.Request(run_id=f'good{i}', evaluated=[body_to_msg(GOOD_BODY)] * 2,
                                                       fitness=[1.0, 2.0], count=3, seed=i, label_mode='soft',
                                                       use_guidance=True, use_confidence=True),
                             timeout_sec=CALL_TIMEOUT_S)
            assert ok.ok and len(ok.bodies) == 3, ok.error
    assert node.alive()
    record_reliability('bad input', f'{N_FUZZ} malformed generate_offspring requests (empty batch, NaN/inf fitness, '
                       'huge or zero counts, bad bodies, length mismatches, unknown label mode)',
                       f'{N_FUZZ}/{N_FUZZ} clear errors, node kept serving')
