"""Fixtures for cross-package tests: an rclpy node spinning in a thread, and child processes
(ROS nodes) that are always stopped, by pid, when the test ends."""

import sys
import threading
import uuid

import pytest

from pgde_core.processes import NodeProcess, clean_shm, ros_env


@pytest.fixture
def ros_node():
    """A test node in its own context, spun by a thread; shut down and joined afterwards."""
    import rclpy
    from rclpy.executors import MultiThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f'test_{uuid.uuid4().hex[:8]}', context=context)
    executor = MultiThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        yield node
    finally:
        executor.shutdown()
        thread.join(10)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.fixture
def processes(tmp_path):
    """Start child processes with ``processes.start(argv, name)``; all are stopped at the end."""

    class Group:
        def __init__(self):
            self.started = []

        def start(self, argv, name, env=None):
            proc = NodeProcess(argv, env=ros_env(base=env), log_path=tmp_path / f'{name}.log', name=name)
            self.started.append(proc.start())
            return proc

        def python(self, *args, name, env=None):
            return self.start([sys.executable, *args], name, env)

    group = Group()
    yield group
    for proc in group.started:
        proc.stop()
    # Tests kill nodes on purpose (SIGKILL leaves Fast DDS segments behind); remove what no live
    # process holds, so that the next test (and the soak test's check) starts clean.
    clean_shm()


def pytest_terminal_summary(terminalreporter):
    """Print (and save) the reliability table that the fault, fuzz and soak tests filled."""
    import os
    from pathlib import Path
    from ros_testing import RELIABILITY_ROWS, reliability_table
    if not RELIABILITY_ROWS:
        return
    table = reliability_table()
    terminalreporter.write_sep('=', 'reliability table (README: Reliability)')
    terminalreporter.write_line(table)
    path = Path(os.environ.get('PGDE_RELIABILITY_TABLE', 'pgde_runs/reliability-table.md'))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(table + '\n')
