"""The generator node across processes: a real generate_offspring call from this test."""

import os
import random
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')
srv = pytest.importorskip('pgde_interfaces.srv', reason='pgde_interfaces not built (source pgde_ws/install/setup.bash)')
from pgde_core import body_hash, is_valid, sample_random_body  # noqa: E402
from pgde_core.ros_conversion import body_from_msg, body_to_msg  # noqa: E402

SRC = Path(__file__).resolve().parents[2]
ROS_ENV = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': str(random.randint(40, 99))}


@pytest.fixture(scope='module')
def client():
    saved = {k: os.environ.get(k) for k in ROS_ENV}
    os.environ.update(ROS_ENV)
    pythonpath = os.pathsep.join([str(SRC / 'pgde_generator'), str(SRC / 'pgde_core'),
                                  os.environ.get('PYTHONPATH', '')])
    proc = subprocess.Popen([sys.executable, '-m', 'pgde_generator.node'], env=dict(os.environ, PYTHONPATH=pythonpath),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('generator_test_client', context=context)
    cli = node.create_client(srv.GenerateOffspring, '/pgde/generate_offspring')
    try:
        assert cli.wait_for_service(timeout_sec=60), 'generator service did not appear'

        def call(req):
            fut = cli.call_async(req)
            executor = rclpy.executors.SingleThreadedExecutor(context=context)
            executor.add_node(node)
            executor.spin_until_future_complete(fut, timeout_sec=120)
            executor.remove_node(node)
            assert fut.done(), 'no response from the generator'
            return fut.result()

        yield call
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
            if shutil.which('fastdds'):
                subprocess.run(['fastdds', 'shm', 'clean'], capture_output=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        print(out)
        assert proc.returncode == 0, f'generator exited with {proc.returncode}:\n{out}'


def batch(seed, k=10):
    rng = np.random.default_rng(seed)
    bodies = [sample_random_body(rng) for _ in range(k)]
    return bodies, [float((b == 1).sum()) for b in bodies]


def make_request(**over):
    req = srv.GenerateOffspring.Request()
    old, old_f = batch(1)
    new, new_f = batch(2)
    req.run_id, req.generation, req.count, req.seed = 'node-test', 2, 6, 11
    req.evaluated, req.fitness = [body_to_msg(b) for b in new], new_f
    req.history_bodies, req.history_fitness, req.history_batch_sizes = [body_to_msg(b) for b in old], old_f, [10]
    req.seen = [body_to_msg(b) for b in batch(3)[0]]
    req.label_mode, req.use_confidence, req.use_guidance = 'soft', True, True
    for k, v in over.items():
        setattr(req, k, v)
    return req


@pytest.mark.slow
def test_service_returns_valid_new_bodies_deterministically(client):
    resp = client(make_request())
    assert resp.ok, resp.error
    bodies = [body_from_msg(m) for m in resp.bodies]
    assert len(bodies) == 6 and all(is_valid(b) for b in bodies)
    assert all(m.origin == 'diffusion' for m in resp.bodies)
    old = {body_hash(b) for s in (1, 2, 3) for b in batch(s)[0]}
    assert len({body_hash(b) for b in bodies} | old) == len(old) + 6
    assert len(resp.preference) == len(resp.confidence) == 6
    assert resp.regressor_loss >= 0 and 0 <= resp.mean_confidence <= 1 and 0 <= resp.valid_raw_fraction <= 1
    again = client(make_request())
    assert [bytes(m.voxels) for m in again.bodies] == [bytes(m.voxels) for m in resp.bodies]
    renamed = client(make_request(run_id='node-test-2'))  # run_id names the run; it does not seed it
    assert list(renamed.preference) == list(resp.preference)
    reseeded = client(make_request(regressor_seed=12))
    assert list(reseeded.preference) != list(resp.preference)


def test_empty_batch_is_a_clear_error(client):
    resp = client(make_request(evaluated=[], fitness=[]))
    assert not resp.ok and 'latest batch is empty' in resp.error and not resp.bodies


def test_invalid_batches_are_clear_errors(client):
    bad = body_to_msg(batch(4)[0][0])
    bad.voxels = bytes(24)
    resp = client(make_request(evaluated=[bad] + [body_to_msg(b) for b in batch(2)[0][1:]]))
    assert not resp.ok and '24 voxels' in resp.error
    resp = client(make_request(history_batch_sizes=[4]))
    assert not resp.ok and 'history_batch_sizes' in resp.error
    resp = client(make_request(fitness=[1.0, 2.0]))
    assert not resp.ok and 'fitness values' in resp.error
    resp = client(make_request(count=0))
    assert not resp.ok and 'count' in resp.error
    assert client(make_request()).ok  # the node is still serving
