"""Evaluator node: serves pgde_interfaces/action/EvaluateMorphology as ``~/evaluate``.

    ros2 run pgde_evaluator evaluator [--ros-args -p mode:=open_loop -r __node:=evaluator_a]

The default node is /pgde/evaluator, so its action is /pgde/evaluator/evaluate;
evaluators with other names or namespaces run side by side, and the evolver
finds them all by action type.

- ``max_concurrent_goals`` goals at a time (default 1): a goal that arrives while
  that many are running is REJECTED, so the sender can give it to another
  evaluator (nothing is queued).  The node advertises the number on
  ``<action>/capacity`` (pgde_interfaces/msg/EvaluatorCapacity, latched), which is
  how evolvers learn how many goals to keep in flight on it.  Above 1, each
  evaluation runs in one of that many worker processes (workers.py), one core each.
- Each goal runs in an executor worker thread (MultiThreadedExecutor,
  reentrant callback group), so cancel requests and feedback keep flowing.
  Feedback is published at most every ``feedback_period_s`` (PPO reports after
  each 512-step rollout, open_loop after each rollout, i.e. well under a second).
- Outcome: SUCCEEDED with evaluation.ok true; ABORTED with ok false and the
  reason in evaluation.error (invalid body, unknown task, budget out of range,
  or an internal failure - the node keeps serving); CANCELED with ok false and
  error 'cancelled'.
- The seed used is goal.seed + seed_offset; goal.generation is copied.
"""

from __future__ import annotations

import signal
import threading
import time

import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rcl_interfaces.msg import ParameterDescriptor

from pgde_interfaces.action import EvaluateMorphology
from pgde_interfaces.msg import Evaluation, EvaluatorCapacity
from pgde_core.ros_conversion import CAPACITY_QOS, body_from_msg, capacity_topic

from .episodes import Cancelled, check_task
from .evaluation import DEFAULT_MODE, DEFAULT_STEPS, DEFAULT_TASK, EVALUATION_MODES, evaluate_body, warm_up
from .workers import WorkerPool

# name -> (default, description): every parameter of the node, in one place.
PARAMETERS = {
    'task': (DEFAULT_TASK, 'Task id used when a goal leaves task empty.'),
    'train_steps': (0, 'Budget in env steps used when a goal gives train_steps 0; '
                       f'0 = the mode default {DEFAULT_STEPS}.'),
    'mode': (DEFAULT_MODE, f'Evaluation mode, one of {EVALUATION_MODES}: ppo is the paper\'s; '
                           'open_loop is a cheap periodic-gait fit for tests and quick runs.'),
    'seed_offset': (0, 'Added to every goal seed (the result reports the sum).'),
    'evaluator_name': ('', "Name written into results; empty = the node's fully qualified name."),
    'feedback_period_s': (1.0, 'Feedback is published at most this often, in seconds.'),
    'warm_up': (True, "Run one tiny evaluation at start, before the action is offered, so that the process's "
                      'one-time costs (imports, torch set-up: about 3 s for ppo) are not part of its first '
                      'evaluation.'),
    'max_concurrent_goals': (1, 'Goals evaluated at once; above 1 each runs in its own worker process (a core each). '
                                'Advertised on <action>/capacity, so evolvers keep this many goals in flight here.'),
}


SPIN_PERIOD_S = 0.1      # executor wake-up period, so Ctrl-C is seen promptly
SHUTDOWN_GRACE_S = 10.0  # longest wait on exit for a running evaluation to stop
RESULT_FLUSH_S = 0.3     # spinning on exit after a stopped evaluation, to send its result
# Finished goals are kept this long for a late get_result (rclpy's default, 900 s, lets thousands
# pile up under a burst of goals and slows every wake-up of the executor).
RESULT_TIMEOUT_S = 60


def wrap_int64(value: int) -> int:
    """``value`` wrapped into int64, the type of Evaluation.seed."""
    return (int(value) + 2**63) % 2**64 - 2**63


class EvaluatorNode(Node):
    def __init__(self, **kwargs):
        super().__init__('evaluator', namespace='/pgde', **kwargs)
        for name, (default, description) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=description))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        if p['mode'] not in EVALUATION_MODES:
            raise ValueError(f"parameter mode is {p['mode']!r}; modes: {', '.join(EVALUATION_MODES)}")
        try:
            check_task(p['task'])
        except ValueError as exc:
            raise ValueError(f'parameter task: {exc}') from None
        if p['train_steps'] < 0:
            raise ValueError(f"parameter train_steps is {p['train_steps']}; give 0 (mode default) or more")
        if p['max_concurrent_goals'] < 1:
            raise ValueError(f"parameter max_concurrent_goals is {p['max_concurrent_goals']}; give 1 or more")
        self.task, self.mode, self.seed_offset = p['task'], p['mode'], int(p['seed_offset'])
        self.train_steps = int(p['train_steps']) or DEFAULT_STEPS[self.mode]
        self.evaluator_name = p['evaluator_name'] or self.get_fully_qualified_name()
        self.feedback_period_s = float(p['feedback_period_s'])
        self.max_concurrent_goals = int(p['max_concurrent_goals'])
        self._running = 0
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        # goal id -> set by a cancel request for that goal.  The simulation polls it every env step,
        # so it must be cheap: polling goal_handle.is_cancel_requested (a locked call into rcl) took
        # 4 % of an open-loop evaluation's time (py-spy profile of the node).
        self._cancel = {}
        t0 = time.perf_counter()
        self._workers = None
        if self.max_concurrent_goals > 1:  # each worker warms up in its own process
            self._workers = WorkerPool(self.max_concurrent_goals, self.mode, self.task if p['warm_up'] else None)
            self._evaluate_body = self._workers.evaluate
        else:
            if p['warm_up']:
                warm_up(self.task, self.mode)
            self._evaluate_body = evaluate_body
        warm_up_s = time.perf_counter() - t0
        self._server = ActionServer(
            self, EvaluateMorphology, '~/evaluate', execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=self._on_cancel,
            callback_group=ReentrantCallbackGroup(), result_timeout=RESULT_TIMEOUT_S)
        self._capacity_pub = self.create_publisher(EvaluatorCapacity, capacity_topic(self.resolve_action_name()),
                                                   CAPACITY_QOS)
        self._capacity_pub.publish(EvaluatorCapacity(max_concurrent_goals=self.max_concurrent_goals))
        self.get_logger().info(
            f'{self.evaluator_name}: serving {self.resolve_action_name()} (mode {self.mode}, task {self.task}, '
            f'{self.train_steps} steps, seed offset {self.seed_offset}, {self.max_concurrent_goals} goal(s) at once; '
            f'warm-up {warm_up_s:.1f} s)')

    def resolve_action_name(self) -> str:
        return self.resolve_service_name('~/evaluate')

    @property
    def busy(self) -> bool:
        with self._lock:
            return self._running > 0

    def stop(self):
        """Make running evaluations stop at their next env step (used on shutdown)."""
        self._stopping.set()

    def close(self):
        if self._workers is not None:
            self._workers.close()

    def _on_goal(self, goal):
        with self._lock:
            if self._running >= self.max_concurrent_goals or self._stopping.is_set():
                self.get_logger().info(f'goal rejected: {self._running} evaluation(s) running, '
                                       f'max_concurrent_goals {self.max_concurrent_goals}')
                return GoalResponse.REJECT
            self._running += 1
        return GoalResponse.ACCEPT

    def _cancel_event(self, goal_handle) -> threading.Event:
        """The cancel flag of a goal, made by whichever of its execution and its cancel request comes first."""
        with self._lock:
            return self._cancel.setdefault(bytes(goal_handle.goal_id.uuid), threading.Event())

    def _on_cancel(self, goal_handle):
        self._cancel_event(goal_handle).set()
        return CancelResponse.ACCEPT

    def _execute(self, goal_handle):
        try:
            return self._evaluate(goal_handle, self._cancel_event(goal_handle))
        finally:
            with self._lock:
                self._running -= 1
                self._cancel.pop(bytes(goal_handle.goal_id.uuid), None)

    def _evaluate(self, goal_handle, cancel: threading.Event):
        t0 = time.perf_counter()
        goal = goal_handle.request
        ev = Evaluation(body=goal.body, task=goal.task or self.task, evaluator=self.evaluator_name,
                        seed=wrap_int64(goal.seed + self.seed_offset), generation=goal.generation)
        steps = int(goal.train_steps) or self.train_steps
        last_feedback = [-float('inf')]

        def progress(done, total, mean_return):
            now = time.monotonic()
            if now - last_feedback[0] >= self.feedback_period_s:
                last_feedback[0] = now
                goal_handle.publish_feedback(EvaluateMorphology.Feedback(
                    progress=float(done) / total, steps_done=int(done), mean_return=float(mean_return)))

        def should_cancel():
            return cancel.is_set() or self._stopping.is_set()

        progress(0, max(steps, 1), float('nan'))
        try:
            out = self._evaluate_body(body_from_msg(goal.body), ev.task, self.mode, steps, ev.seed, progress,
                                      should_cancel)
        except Cancelled:
            ev.error = 'cancelled' if goal_handle.is_cancel_requested else 'evaluator is shutting down'
        except ValueError as exc:  # InvalidBodyError, unknown task, budget out of range
            ev.error = str(exc)
        except Exception as exc:  # never let one goal take the node down
            ev.error = f'internal error: {type(exc).__name__}: {exc}'
            self.get_logger().error(f'evaluation failed: {ev.error}')
        else:
            ev.ok, ev.fitness, ev.env_steps = True, out.fitness, out.env_steps
        ev.wall_time_s = time.perf_counter() - t0
        if ev.ok:
            goal_handle.succeed()
        elif ev.error == 'cancelled':
            goal_handle.canceled()
        else:
            goal_handle.abort()
        self.get_logger().info(
            f'body {goal.body.id or "?"} on {ev.task}: ' +
            (f'fitness {ev.fitness:.4f} in {ev.wall_time_s:.1f} s' if ev.ok else f'failed: {ev.error}'))
        return EvaluateMorphology.Result(evaluation=ev)


def main(args=None):
    # Our own Ctrl-C handling (rclpy's would shut the context down under a running evaluation): on
    # SIGINT the running goal stops at its next env step and is ABORTED with 'evaluator is shutting
    # down', so its sender learns at once and can re-send it elsewhere; then the node exits 0.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    # Python installs its KeyboardInterrupt handler only when SIGINT was not ignored at start-up;
    # a node launched from a backgrounded shell inherits "ignore" and would never stop on SIGINT.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        node = EvaluatorNode()
    except ValueError as exc:
        print(f'evaluator: {exc}', flush=True)
        rclpy.try_shutdown()
        raise SystemExit(2)
    # A thread per running goal, and two more so that goal requests (to be rejected while full), cancel
    # requests and results keep flowing (the default, one per core, is taken by the goals on a small machine).
    executor = MultiThreadedExecutor(num_threads=node.max_concurrent_goals + 2)
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        was_busy = node.busy
        node.stop()
        # Let a running evaluation end (at its next env step) and its result reach the sender.
        deadline = time.monotonic() + SHUTDOWN_GRACE_S
        while rclpy.ok() and node.busy and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        flush_until = time.monotonic() + (RESULT_FLUSH_S if was_busy else 0.0)
        while rclpy.ok() and time.monotonic() < flush_until:
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        executor.shutdown()
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
