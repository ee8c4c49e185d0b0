"""`ros2 run pgde_evolver replay <bag>`: republish a recorded run, or print its table.

    replay RUN.mcap --summary          per-generation table, no ROS graph
    replay RUN.mcap [--rate 1.0]       republish every recorded message on its topic with its
                                       type; --rate 1 keeps the recorded timing, 2 twice as fast,
                                       0 as fast as possible

Exit status: 0 the bag was read to its end; 3 the bag is truncated or corrupt (the error is
printed and what it still holds is shown/published); 2 the bag is unusable (missing, not MCAP,
no run in it).  Discovery stays on this host unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

EXIT_DAMAGED = 3
EXIT_UNUSABLE = 2


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='replay', description=__doc__.split('\n')[0])
    p.add_argument('bag', help='the run\'s .mcap file')
    p.add_argument('--summary', action='store_true', help='print the per-generation table and exit (no ROS)')
    p.add_argument('--rate', type=float, default=1.0,
                   help='playback speed: 1 real time, 2 twice as fast, 0 as fast as possible (default 1)')
    p.add_argument('--namespace', default='/pgde',
                   help='namespace to publish under, replacing the recorded /pgde (default /pgde)')
    p.add_argument('--wait-for-subscribers', type=float, default=3.0, metavar='S',
                   help='wait up to S seconds for subscribers on every topic before publishing (default 3)')
    return p


def republish(records, rate: float, namespace: str, wait_s: float, log=print) -> int:
    """Publish ``records`` (topic, log_time, cdr bytes); returns how many were published."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from .messages import LATCHED_TOPICS, TOPICS

    rclpy.init(args=None)
    try:
        node = rclpy.create_node('pgde_replay')
        ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
        publishers = {}
        for topic, cls in TOPICS.items():
            # Latched (transient_local) where the evolver publishes so; the rest are plain reliable.
            durability = DurabilityPolicy.TRANSIENT_LOCAL if topic in LATCHED_TOPICS else DurabilityPolicy.VOLATILE
            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=durability)
            publishers[topic] = node.create_publisher(cls, ns + topic[len('/pgde'):], qos)
        deadline = time.monotonic() + wait_s
        # Volatile topics lose what is published before a subscriber matches: wait for every topic to
        # have one, or for the deadline (a subscriber of only some topics costs the whole wait).
        while time.monotonic() < deadline and not all(p.get_subscription_count() for p in publishers.values()):
            rclpy.spin_once(node, timeout_sec=0.05)
        start_wall, start_log = time.monotonic(), (records[0][1] if records else 0)
        for topic, log_time, data in records:
            if rate > 0:
                due = start_wall + (log_time - start_log) / 1e9 / rate
                while time.monotonic() < due:
                    rclpy.spin_once(node, timeout_sec=min(0.05, max(0.0, due - time.monotonic())))
            publishers[topic].publish(data)  # the recorded CDR bytes, as they were
        # Give reliable delivery a moment to complete before the publishers go away.
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        log(f'replay: published {len(records)} messages under {ns or "/"}')
        node.destroy_node()
        return len(records)
    finally:
        rclpy.try_shutdown()


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.rate < 0:
        print('replay: --rate must be >= 0', file=sys.stderr)
        return EXIT_UNUSABLE
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')  # never default (multicast) discovery
    from .bag import BagError, read_records, read_run, summary_table
    try:
        contents = read_run(args.bag)
    except BagError as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return EXIT_UNUSABLE
    if contents.error:
        print(f'replay: {contents.error}\nreplay: the bag still holds {len(contents.summaries)} complete '
              f'generation(s)', file=sys.stderr)
    if args.summary:
        print(summary_table(contents))
    else:
        records, _ = read_records(args.bag)
        republish(records, args.rate, args.namespace, args.wait_for_subscribers)
    return EXIT_DAMAGED if contents.error else 0


if __name__ == '__main__':
    sys.exit(main())
