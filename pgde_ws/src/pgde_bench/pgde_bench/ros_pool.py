"""`bench --on-ros`: the bench's runs with every evaluation sent to the evaluator nodes on the graph.

The runs are the in-process bench's own (runs.run_one in a pool of worker processes: the same
loop, generator, recorder, resume), except that their evaluate_batch (runs.RemoteEvaluations)
hands each batch to this process.  Here one rclpy node holds one EvaluatorPool over every
EvaluateMorphology server on the graph, shared by all runs: each batch is dispatched from a thread
of its own, each result goes back to its run as soon as it is known (so the run records it at
once, as the evolver node does), and every evaluator holds as many goals as it advertises.  Batches
and results travel through queues of a multiprocessing manager.

:func:`runs_at_once` is how many runs keep the evaluators busy: every run holds at most one
generation's offspring in flight and none while it selects or asks its generator, so twice the
capacity in offspring, plus one.
"""

from __future__ import annotations

import math
import multiprocessing
import queue
import threading
import time
from typing import Dict

from pgde_evolver.ros_clients import EvaluatorPool

NODE_NAME = 'bench'
NAMESPACE = '/pgde'
CAPACITY_WAIT_S = 5.0     # after discovery, the longest wait for the evaluators' latched capacities
# The bench sizes its runs once, by the evaluators up at its start: after the first one is found it
# waits until no other has come up for this long.
DISCOVERY_SETTLE_S = 3.0


def runs_at_once(capacity: int, offspring_per_generation: int) -> int:
    """Runs that keep ``capacity`` evaluation slots busy (see the module's docstring)."""
    return math.ceil(2 * capacity / max(1, offspring_per_generation)) + 1


class RosEvaluations:
    """This process's side of ``bench --on-ros``: a ROS node, the shared pool and the batch dispatcher.

    A context manager: on entry it finds the evaluators (waiting up to ``discovery_wait_s``) and
    starts dispatching; on exit it stops and shuts the node down.
    """

    def __init__(self, discovery_wait_s: float = 30.0, feedback_timeout_s: float = 60.0, log=print):
        self.discovery_wait_s = discovery_wait_s
        self.feedback_timeout_s = feedback_timeout_s
        self.log = log
        self.evaluations = 0                  # results handed back, and when the first goal and last result were
        self.first_sent = math.nan
        self.last_result = math.nan
        self._replies: Dict[str, object] = {}
        self._stop = threading.Event()
        self._count_lock = threading.Lock()

    def __enter__(self) -> 'RosEvaluations':
        import rclpy
        from rclpy.executors import MultiThreadedExecutor
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self.node = rclpy.create_node(NODE_NAME, namespace=NAMESPACE, context=self._context)
        self._executor = MultiThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._spinner = threading.Thread(target=self._executor.spin, daemon=True)
        self._spinner.start()
        try:
            self.pool = EvaluatorPool(self.node, task='', train_steps=0, feedback_timeout_s=self.feedback_timeout_s,
                                      log=self.node.get_logger().warning)
            found = self.pool.wait_for_evaluators(self.discovery_wait_s, DISCOVERY_SETTLE_S)
            if not found:
                raise RuntimeError(f'no evaluator on the graph after {self.discovery_wait_s:.0f} s (start evaluator '
                                   'nodes with the preset\'s mode, in this ROS_DOMAIN_ID and discovery range)')
            self.capacity = self.pool.capacity(wait_s=CAPACITY_WAIT_S)
            self.log(f'bench: {len(self.pool.discover())} evaluator(s) on the graph, {self.capacity} goal(s) at once '
                     '(each evaluates in its own mode: start them with the preset\'s)')
            self._manager = multiprocessing.get_context('spawn').Manager()
            self.requests = self._manager.Queue()
            self._dispatcher = threading.Thread(target=self._dispatch, daemon=True)
            self._dispatcher.start()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *_exc):
        self._stop.set()
        if getattr(self, '_dispatcher', None) is not None:
            self._dispatcher.join(10)
        if getattr(self, '_manager', None) is not None:
            self._manager.shutdown()
        import rclpy
        self._executor.shutdown()
        self._spinner.join(10)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self._context)

    def channel(self, key: str) -> dict:
        """What a run's RemoteEvaluations needs: its key, the shared request queue, its own reply queue."""
        self._replies[key] = self._manager.Queue()
        return dict(key=key, requests=self.requests, replies=self._replies[key])

    @property
    def evaluations_per_minute(self) -> float:
        """Results per minute between the first goal and the last result."""
        span = self.last_result - self.first_sent
        return 60.0 * self.evaluations / span if span > 0 else math.nan

    def _dispatch(self):
        while not self._stop.is_set():
            try:
                request = self.requests.get(timeout=0.2)
            except queue.Empty:
                continue
            except (EOFError, OSError):  # the manager is gone: the bench is ending
                return
            threading.Thread(target=self._evaluate, args=request, daemon=True).start()

    def _evaluate(self, key, task, train_steps, candidates):
        replies = self._replies[key]
        with self._count_lock:
            if math.isnan(self.first_sent):
                self.first_sent = time.monotonic()

        def on_result(result):
            with self._count_lock:
                self.evaluations += 1
                self.last_result = time.monotonic()
            replies.put(('result', result))

        try:
            results = self.pool.evaluate_batch(candidates, on_result=on_result, task=task, train_steps=train_steps)
        except Exception as exc:  # no evaluator left: the run fails with the reason, and is re-run next time
            replies.put(('error', f'{type(exc).__name__}: {exc}'))
        else:
            replies.put(('batch', results))
