"""Helpers for the cross-package tests (imported by test modules and conftest.py)."""

from pathlib import Path

TESTS_DIR = Path(__file__).parent


def ros_args(**params):
    """``--ros-args -p name:=value ...`` with ROS's literal syntax for each Python value."""
    argv = ['--ros-args']
    for key, value in params.items():
        text = ('true' if value else 'false') if isinstance(value, bool) else repr(value) \
            if isinstance(value, float) else str(value)
        argv += ['-p', f'{key}:={text}']
    return argv


def ros2_run(package, executable, *args):
    import shutil
    return [shutil.which('ros2'), 'run', package, executable, *args]


def read_bag_topics(path):
    """{topic: [message, ...]} of a bag, read with rosbags (an independent parser)."""
    from rosbags.highlevel import AnyReader
    out = {}
    with AnyReader([Path(path)]) as reader:
        for conn, _t, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


# Rows of the README's reliability table: (category, what was tried, what survived), filled by
# the fault, fuzz and soak tests as they pass and printed at the end of the session.
RELIABILITY_ROWS = []


def record_reliability(category, tried, outcome):
    RELIABILITY_ROWS.append((category, tried, outcome))


def reliability_table():
    lines = ['| kind | what was tried | what survived |', '|---|---|---|']
    lines += [f'| {c} | {t} | {o} |' for c, t, o in RELIABILITY_ROWS]
    return '\n'.join(lines)


def spin_node(node, shutdown_timeout_s=None):
    """Spin a test peer's node until SIGINT; shut down cleanly (used by the peer scripts)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    executor = MultiThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=shutdown_timeout_s)
        node.destroy_node()
        rclpy.try_shutdown()
