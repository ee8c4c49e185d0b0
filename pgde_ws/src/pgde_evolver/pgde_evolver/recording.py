"""The run's MCAP bag, written by an observer of the loop as the run goes.

One file per run, ROS 2 profile: ``ros2msg`` schemas named ``pgde_interfaces/msg/<Type>``
(the .msg text plus its dependencies, rosbag2's format), ``cdr`` messages serialised by
rclpy.  Topics: /pgde/run_info (RunInfo, first), /pgde/candidates (MorphologyBatch),
/pgde/evaluations (Evaluation), /pgde/generator_report (GeneratorReport),
/pgde/best_body_image (sensor_msgs/msg/Image, rgb8, just before its generation's summary),
/pgde/generation (Generation).

Every message is written as its own chunk and flushed to the OS at once (the file is also
fsync'ed at the end of each generation), so a process killed at any point leaves every
message written before it readable (bag.py scans records without the summary section);
the summary and index section exists only after close().
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from pathlib import Path
from typing import Callable, Optional

from mcap.writer import CompressionType, Writer
from rclpy.serialization import serialize_message

from . import __version__
from .messages import (TOPIC_BEST_BODY_IMAGE, TOPIC_CANDIDATES, TOPIC_EVALUATIONS, TOPIC_GENERATION,
                       TOPIC_GENERATOR_REPORT, TOPIC_RUN_INFO, TOPICS, batch_to_msg, best_body_image_msg,
                       evaluation_to_msg, report_to_msg, run_info_to_msg, schema_text, summary_to_msg, type_name)


def default_bag_path(record_dir: str, run_id: str) -> Path:
    return Path(record_dir) / f'{run_id}.mcap'


def resumed_bag_path(old: str | os.PathLike) -> Path:
    """Where the run resumed from ``old`` is recorded: run.mcap -> run.resume1.mcap -> run.resume2.mcap.

    The new file starts with everything readable in the old one, so the latest file of a
    run always holds the whole run; the old file is left untouched.
    """
    old = Path(old)
    stem = old.name[:-len('.mcap')] if old.name.endswith('.mcap') else old.name
    base, _, n = stem.rpartition('.resume')
    if not (base and n.isdigit()):
        base, n = stem, '0'
    k = int(n) + 1
    while (old.parent / f'{base}.resume{k}.mcap').exists():
        k += 1
    return old.parent / f'{base}.resume{k}.mcap'


class BagRecorder:
    """Observer writing the run to ``path`` (default ``<config.record_dir>/<run_id>.mcap``).

    ``copy_from``: a bag of the same run to copy first (resume); its readable messages keep
    their times and come before the new ones.  Never overwrites an existing file.
    ``hold_signals``: a context manager factory wrapped around every write and the close (the
    evolver node's StopSignals.held), so that Ctrl-C never lands in the middle of one.
    """

    def __init__(self, path: Optional[str | os.PathLike] = None, copy_from: Optional[str | os.PathLike] = None,
                 hold_signals: Callable = contextlib.nullcontext):
        self.path = Path(path) if path is not None else None
        self.copy_from = copy_from
        self._hold_signals = hold_signals
        self.task = ''
        self._writer: Optional[Writer] = None
        self._file = None
        self._channels = {}
        self._last_time = 0
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ writing
    def _open(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, 'xb')
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library=f'pgde_evolver {__version__}')
        for topic, cls in TOPICS.items():
            name = type_name(cls)
            schema_id = self._writer.register_schema(name=name, encoding='ros2msg',
                                                     data=schema_text(name).encode())
            self._channels[topic] = self._writer.register_channel(topic=topic, message_encoding='cdr',
                                                                  schema_id=schema_id)
        if self.copy_from is not None:
            from .bag import read_records
            records, _ = read_records(self.copy_from)
            for topic, log_time, data in records:
                self._write_raw(topic, data, log_time)
            self._writer.flush()

    def _write_raw(self, topic: str, data: bytes, log_time: Optional[int] = None):
        if log_time is None:
            log_time = max(time.time_ns(), self._last_time + 1)  # strictly increasing, for replay timing
        self._last_time = max(self._last_time, log_time)
        self._writer.add_message(channel_id=self._channels[topic], log_time=log_time, data=data,
                                 publish_time=log_time)

    def _write(self, topic: str, msg, sync: bool = False):
        with self._hold_signals(), self._lock:
            if self._writer is None:
                raise RuntimeError('BagRecorder: on_run_start must come first (or the bag was closed)')
            self._write_raw(topic, serialize_message(msg))
            self._writer.flush()  # closes the chunk and hands it to the OS: a kill loses nothing written
            if sync:
                os.fsync(self._file.fileno())

    # ------------------------------------------------------------------ observer
    def on_run_start(self, config, run_id, versions):
        with self._hold_signals(), self._lock:
            if self._writer is None:
                if self.path is None:
                    self.path = default_bag_path(config.record_dir, run_id)
                self._open()
        self.task = config.task
        self._write(TOPIC_RUN_INFO, run_info_to_msg(config, run_id, versions), sync=True)

    def on_candidates(self, generation, candidates):
        self._write(TOPIC_CANDIDATES, batch_to_msg(generation, candidates))

    def on_evaluation(self, result):
        self._write(TOPIC_EVALUATIONS, evaluation_to_msg(result, self.task))

    def on_generator_report(self, generation, report):
        self._write(TOPIC_GENERATOR_REPORT, report_to_msg(dict(report, generation=generation)))

    def on_generation(self, summary):
        # The picture first: a generation in the bag always has its picture before it.
        image = best_body_image_msg(summary, time.time_ns())
        if image is not None:
            self._write(TOPIC_BEST_BODY_IMAGE, image)
        self._write(TOPIC_GENERATION, summary_to_msg(summary), sync=True)

    # ------------------------------------------------------------------ closing
    def close(self):
        """Write the summary section (indexes, statistics) and close the file."""
        with self._hold_signals(), self._lock:
            if self._writer is not None:
                self._writer.finish()
                self._file.close()
                self._writer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
