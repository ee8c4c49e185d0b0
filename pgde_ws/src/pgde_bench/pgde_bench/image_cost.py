"""What each generation's best-body picture (/pgde/best_body_image) costs the evolver.

    python -m pgde_bench.image_cost [--generations 200] [--json]

Runs one in-process GA evolution (population 10, 10 offspring per generation, a synthetic
instant fitness), recording its bag as the evolver does, and per generation times: drawing the
best body (pictures.body_image), making the sensor_msgs/msg/Image (messages.best_body_image_msg,
drawing included), and recording it (the recorder's write: CDR, zstd chunk, flush).  For scale it
also times the recorder's whole on_generation (picture and generation summary, fsync included) and
reads the picture's compressed share of the bag from the bag's chunk index.  The evolver node
makes the picture a second time for its publisher: that publish (latched, as the node does, no
subscriber; loopback discovery in a random domain 40-99 unless ROS_DOMAIN_ID is set) is timed too.
With --json the last line is one JSON object of the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from pgde_core import H_ACT, V_ACT
from pgde_core.processes import ros_env
from pgde_evolver.config import EvolutionConfig
from pgde_evolver.loop import EvalResult, run_evolution
from pgde_evolver.messages import TOPIC_BEST_BODY_IMAGE, TOPIC_GENERATION, best_body_image_msg, summary_to_msg
from pgde_evolver.pictures import body_image
from pgde_evolver.recording import BagRecorder


def _instant_fitness(candidates, on_result=None):
    """Actuator count: deterministic, cheap, and enough for selection to move."""
    results = []
    for c in candidates:
        body = np.asarray(c.body)
        results.append(EvalResult(c, float(((body == H_ACT) | (body == V_ACT)).sum()), True, evaluator='bench'))
        if on_result is not None:
            on_result(results[-1])
    return results


def _median_ms(fn, items) -> float:
    times = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def measure(generations: int, out_dir: Path) -> dict:
    cfg = EvolutionConfig(method='ga', budget=10 * (generations + 1), seed=0, run_id='bench-image')
    result = run_evolution(cfg, _instant_fitness, observers=(), progress=None)
    summaries = result.summaries
    stamp = time.time_ns()
    figures = {
        'generations': len(summaries),
        'draw_ms': _median_ms(lambda s: body_image(s.best.body, 32), summaries),
        'image_msg_ms': _median_ms(lambda s: best_body_image_msg(s, stamp), summaries),
    }
    bag = out_dir / 'bench-image.mcap'
    with BagRecorder(bag) as recorder:
        recorder.on_run_start(cfg, cfg.run_id, {})
        images = [best_body_image_msg(s, stamp) for s in summaries]
        figures['record_image_ms'] = _median_ms(lambda m: recorder._write(TOPIC_BEST_BODY_IMAGE, m), images)
        generation_msgs = [summary_to_msg(s) for s in summaries]
        figures['record_generation_ms'] = _median_ms(lambda m: recorder._write(TOPIC_GENERATION, m), generation_msgs)
        figures['on_generation_ms'] = _median_ms(recorder.on_generation, summaries)
    figures.update(_bag_bytes(bag))
    figures['publish_image_ms'] = _publish_ms(images)
    return figures


def _publish_ms(images) -> float:
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image
    os.environ.update({k: v for k, v in ros_env().items() if k.startswith('ROS_')})
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(40, 99)))
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('image_cost', context=context)
        pub = node.create_publisher(Image, 'best_body_image', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        ms = _median_ms(pub.publish, images)
        node.destroy_node()
        return ms
    finally:
        rclpy.try_shutdown(context=context)


def _bag_bytes(bag: Path) -> dict:
    """Compressed bytes per message of the picture and of the generation summary (every message
    of the recorder is a chunk of its own, so the chunk index gives each one's size)."""
    from mcap.reader import make_reader
    with open(bag, 'rb') as f:
        summary = make_reader(f).get_summary()
    channel = {c.topic: c.id for c in summary.channels.values()}
    sizes = {TOPIC_BEST_BODY_IMAGE: [], TOPIC_GENERATION: []}
    for chunk in summary.chunk_indexes:
        for topic, values in sizes.items():
            if list(chunk.message_index_offsets) == [channel[topic]]:
                values.append(chunk.compressed_size)
    return {'image_bytes': statistics.median(sizes[TOPIC_BEST_BODY_IMAGE]),
            'generation_bytes': statistics.median(sizes[TOPIC_GENERATION]),
            'image_raw_bytes': 160 * 160 * 3}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--generations', type=int, default=200, help='generations of the timed run (>= 1)')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    if args.generations < 1:
        parser.error('--generations must be at least 1')
    with tempfile.TemporaryDirectory(prefix='pgde-bench-image-') as tmp:
        f = measure(args.generations, Path(tmp))
    # The recorder and the node each make the message; the recorder writes it, the node publishes it.
    added = 2 * f['image_msg_ms'] + f['record_image_ms'] + f['publish_image_ms']
    print(f'best-body picture, median of {f["generations"]} generations:')
    print(f'  draw {f["draw_ms"]:.2f} ms; sensor_msgs/Image (drawing included) {f["image_msg_ms"]:.2f} ms; '
          f'record {f["record_image_ms"]:.2f} ms; publish {f["publish_image_ms"]:.2f} ms')
    print(f'  added per generation in the evolver: {added:.2f} ms (for scale: recording the generation summary '
          f'{f["record_generation_ms"]:.2f} ms, the recorder\'s whole on_generation with fsync '
          f'{f["on_generation_ms"]:.2f} ms)')
    print(f'  in the bag: {f["image_bytes"]:.0f} B per picture (zstd; {f["image_raw_bytes"]} B raw) vs '
          f'{f["generation_bytes"]:.0f} B per generation summary')
    if args.json:
        print(json.dumps(dict({k: round(v, 4) if isinstance(v, float) else v for k, v in f.items()},
                              added_per_generation_ms=round(added, 4))))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
