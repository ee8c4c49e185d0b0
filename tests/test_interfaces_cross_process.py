"""Every PGDE interface type crosses a process boundary: topic, service and action."""

import threading
import time

import numpy as np
import pytest

from pgde_core import SPEED_BOT, body_hash
from pgde_core.processes import wait_for
from pgde_core.ros_conversion import body_from_msg, body_to_msg
from pgde_evolver.ros_clients import SafeActionClient
from pgde_interfaces.action import EvaluateMorphology
from pgde_interfaces.msg import MorphologyBatch
from pgde_interfaces.srv import GenerateOffspring

from ros_testing import TESTS_DIR



BODY = np.array(SPEED_BOT, dtype=np.uint8)


@pytest.mark.slow
def test_topic_service_action_round_trip(ros_node, processes):
    peer = processes.python(str(TESTS_DIR / 'ros_peer.py'), name='peer')

    # service
    client = ros_node.create_client(GenerateOffspring, '/pgde_test/generate_offspring')
    assert client.wait_for_service(timeout_sec=20), peer.output()
    request = GenerateOffspring.Request(evaluated=[body_to_msg(BODY, origin='init')], fitness=[1.0], count=3)
    response = client.call(request, timeout_sec=10)
    assert response.ok and len(response.bodies) == 3
    assert all(np.array_equal(body_from_msg(b), BODY) for b in response.bodies)

    # action, with feedback
    action = SafeActionClient(ros_node, EvaluateMorphology, '/pgde_test/evaluate')  # rclpy #1123: test_fuzz.py
    assert action.wait_for_server(timeout_sec=20)
    feedback = []
    goal = EvaluateMorphology.Goal(body=body_to_msg(BODY), task='pgde/Walker-v0', train_steps=10, seed=7)
    sent = action.send_goal_async(goal, feedback_callback=lambda fb: feedback.append(fb.feedback))
    assert wait_for(sent.done, 10)
    handle = sent.result()
    assert handle.accepted
    result_future = handle.get_result_async()
    assert wait_for(result_future.done, 10)
    evaluation = result_future.result().result.evaluation
    assert evaluation.ok and evaluation.seed == 7 and evaluation.body.id == body_hash(BODY)
    assert evaluation.fitness == float(BODY.sum())
    assert [f.steps_done for f in feedback] == [10, 20]

    # topic: publish until the peer's echo arrives (discovery may take a few seconds)
    received = []
    got = threading.Event()

    def on_batch(msg):
        received.append(msg)
        got.set()

    ros_node.create_subscription(MorphologyBatch, '/pgde_test/batch_out', on_batch, 10)
    pub = ros_node.create_publisher(MorphologyBatch, '/pgde_test/batch_in', 10)
    batch = MorphologyBatch(generation=4, bodies=[body_to_msg(BODY, origin='mutation', parent_ids=['a', 'b'])])
    deadline = time.monotonic() + 20
    while not got.is_set() and time.monotonic() < deadline:
        pub.publish(batch)
        got.wait(0.5)
    assert received, 'the echo of the batch never arrived'
    echoed = received[0]
    assert echoed.generation == 4 and list(echoed.bodies[0].parent_ids) == ['a', 'b']
    assert np.array_equal(body_from_msg(echoed.bodies[0]), BODY)
