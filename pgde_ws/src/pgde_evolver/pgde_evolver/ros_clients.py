"""The evolver's ROS side of the loop's two callables: evaluators (actions) and the generator (service).

``EvaluatorPool.evaluate_batch`` is the loop's ``evaluate_batch``: it finds every server of
``pgde_interfaces/action/EvaluateMorphology`` on the graph, keeps as many goals in flight on each
as that evaluator advertises on ``<action>/capacity`` (``pgde_interfaces/msg/EvaluatorCapacity``,
transient_local; one when it publishes nothing), and re-sends a goal whose evaluator rejects it,
stops giving feedback (killed, paused) or runs past its time limit.  Each candidate's result is
taken once: the first result that arrives wins, a late one from an abandoned attempt is dropped,
so nothing is evaluated twice in the record and nothing is lost.  An evaluator whose answer says
it cannot serve the task (an error starting with ``Evaluation.ERROR_UNKNOWN_TASK``) gets no more
goals of that task and the body goes elsewhere; when every evaluator that is up refused it for
REFUSED_GRACE_S, the batch raises TaskNotServedError.  Several threads may call
``evaluate_batch`` at once (the bench runs many evolutions on one pool): the evaluators' slots
are shared under a lock.

``GeneratorClient.generate`` is the loop's ``generate``: one ``generate_offspring`` call with a
time limit; any failure raises, and the loop retries and then falls back to mutation.

The node's executor must spin in another thread: these methods block, waiting on futures.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

import numpy as np
from rclpy.action import ActionClient, get_action_names_and_types
from rclpy.node import Node

from pgde_core.ros_conversion import CAPACITY_QOS, body_from_msg, body_to_msg, capacity_topic
from pgde_interfaces.action import EvaluateMorphology
from pgde_interfaces.msg import Evaluation, EvaluatorCapacity, Morphology
from pgde_interfaces.srv import GenerateOffspring

from .loop import Candidate, EvalResult

EVALUATE_ACTION_TYPE = 'pgde_interfaces/action/EvaluateMorphology'
POLL_S = 0.002          # the generator client's wait period: small against any call, negligible CPU
WAKE_S = 0.05           # longest sleep of a dispatch loop between events (timeouts, rediscovery)
REDISCOVER_S = 1.0      # how often the graph is searched for new evaluators
# How long a batch waits, with bodies left and every evaluator that is up refusing its task, for one
# that serves it to be discovered before it stops (discovery of a just-started node takes a moment).
REFUSED_GRACE_S = 5.0


class TaskNotServedError(RuntimeError):
    """Every evaluator on the graph answered that it cannot serve the run's task."""


class SafeActionClient(ActionClient):
    """An ActionClient whose requests cannot lose their answers (rclpy issue #1123, fixed upstream in 2025).

    rclpy 7.1's client sends a request and only then notes its sequence number; an executor thread
    that takes the answer in between drops it ("Ignoring unexpected goal response") and the future
    never completes, so the goal is lost until the feedback timeout re-sends it.  It happens with
    fast answers (a rejection, the result of a finished goal) while several threads send goals.
    Here sending-and-noting and handling an answer exclude each other.
    """

    def __init__(self, *args, **kwargs):
        self._request_lock = threading.RLock()
        super().__init__(*args, **kwargs)

    def send_goal_async(self, *args, **kwargs):
        with self._request_lock:
            return super().send_goal_async(*args, **kwargs)

    def _cancel_goal_async(self, goal_handle):
        with self._request_lock:
            return super()._cancel_goal_async(goal_handle)

    def _get_result_async(self, goal_handle):
        with self._request_lock:
            return super()._get_result_async(goal_handle)

    async def execute(self, taken_data):
        with self._request_lock:
            return await super().execute(taken_data)


class GeneratorError(RuntimeError):
    """The generator did not answer, answered ok=false, or answered nonsense."""


@dataclass
class _Attempt:
    index: int
    evaluator: str
    sent: float
    last_sign_of_life: float
    goal_future: object = None
    goal_handle: object = None
    result_future: object = None

    def on_feedback(self, _msg):
        self.last_sign_of_life = time.monotonic()


@dataclass
class _Evaluator:
    name: str
    client: SafeActionClient
    capacity: int = 1        # goals it takes at once, as it advertises (1 until it says otherwise)
    capacity_known: bool = False
    in_flight: int = 0
    # An evaluator that lost a goal (dead, paused, rejected) gets no goal before this time.
    resting_until: float = 0.0
    stats: Dict[str, int] = field(default_factory=lambda: {'done': 0, 'lost': 0, 'rejected': 0})
    most_in_flight: int = 0  # the most goals it held at once (a check that its capacity is used)
    # task -> its error, for the tasks it answered it cannot serve: it gets no more goals of those
    refused_tasks: Dict[str, str] = field(default_factory=dict)


class EvaluatorPool:
    """All EvaluateMorphology servers on the graph, used as one parallel evaluator."""

    def __init__(self, node: Node, task: str, train_steps: int, feedback_timeout_s: float = 60.0,
                 goal_timeout_s: float = 0.0, max_attempts: int = 5, rest_s: float = 5.0,
                 no_evaluator_timeout_s: float = 120.0, log: Optional[Callable[[str], None]] = None):
        self.node = node
        self.task = task
        self.train_steps = int(train_steps)
        self.feedback_timeout_s = feedback_timeout_s
        self.goal_timeout_s = goal_timeout_s
        self.max_attempts = max_attempts
        self.rest_s = rest_s
        self.no_evaluator_timeout_s = no_evaluator_timeout_s
        self.log = log or (lambda text: node.get_logger().info(text))
        self.evaluators: Dict[str, _Evaluator] = {}
        self._last_discovery = -math.inf
        self.resent_goals = 0
        self._lock = threading.RLock()      # evaluators, their slots and statistics
        self._waiters: List[threading.Event] = []  # one per running evaluate_batch: woken when a slot frees

    # -- discovery -----------------------------------------------------------------------------
    def discover(self) -> List[str]:
        """Names of the evaluators whose action server is up now (creating clients for new ones)."""
        with self._lock:
            for name, types in get_action_names_and_types(self.node):
                if EVALUATE_ACTION_TYPE in types and name not in self.evaluators:
                    ev = self.evaluators[name] = _Evaluator(name, SafeActionClient(self.node, EvaluateMorphology, name))
                    self.node.create_subscription(EvaluatorCapacity, capacity_topic(name),
                                                  lambda msg, ev=ev: self._on_capacity(ev, msg), CAPACITY_QOS)
            self._last_discovery = time.monotonic()
            return [n for n, e in self.evaluators.items() if e.client.server_is_ready()]

    def _on_capacity(self, ev: _Evaluator, msg: EvaluatorCapacity):
        with self._lock:
            ev.capacity, ev.capacity_known = max(1, int(msg.max_concurrent_goals)), True
            self._wake_all()

    def capacity(self, wait_s: float = 0.0) -> int:
        """Goals the evaluators that are up now take at once, in all; waits up to ``wait_s`` for every
        one to have advertised its capacity (one that never does counts as one)."""
        deadline = time.monotonic() + wait_s
        while True:
            with self._lock:
                up = [self.evaluators[n] for n in self.discover()]
                if all(e.capacity_known for e in up) or time.monotonic() >= deadline:
                    return sum(e.capacity for e in up)
            time.sleep(0.05)

    def wait_for_evaluators(self, timeout_s: float, settle_s: float = 0.0) -> List[str]:
        """The evaluators up, waiting up to ``timeout_s`` for the first one; then until no other has
        come up for ``settle_s`` (discovery finds servers one by one, seconds apart on a busy machine)."""
        deadline = time.monotonic() + timeout_s
        ready, changed = [], time.monotonic()
        while True:
            found, now = self.discover(), time.monotonic()
            if set(found) != set(ready):
                ready, changed = found, now
            if (ready and now - changed >= settle_s) or now >= deadline:
                return ready
            time.sleep(0.1)

    def _wake_all(self):
        for event in self._waiters:
            event.set()

    def _free_slots(self, now: float, task: str) -> List[str]:
        """Evaluator names, one entry per free slot, spread: a slot of each free evaluator, then a second, ..."""
        if now - self._last_discovery > REDISCOVER_S:
            self.discover()
        free = {n: e.capacity - e.in_flight for n, e in sorted(self.evaluators.items())
                if e.in_flight < e.capacity and e.resting_until <= now and task not in e.refused_tasks
                and e.client.server_is_ready()}
        return [n for k in range(max(free.values(), default=0)) for n, f in free.items() if f > k]

    # -- evaluation ------------------------------------------------------------------------------
    @staticmethod
    def _goal(cand: Candidate, task: str, train_steps: int) -> EvaluateMorphology.Goal:
        return EvaluateMorphology.Goal(
            body=body_to_msg(cand.body, origin=cand.origin, parent_ids=cand.parent_ids, body_id=cand.id),
            task=task, train_steps=int(train_steps), seed=int(cand.seed), generation=int(cand.generation))

    def _result(self, cand: Candidate, msg) -> EvalResult:
        ev = msg.evaluation
        ok = bool(ev.ok)
        error = ev.error
        if ok:
            # The evaluator must have evaluated the body we sent, not some other one.
            try:
                same = np.array_equal(body_from_msg(ev.body), cand.body)
            except ValueError as exc:
                same, error = False, f'evaluator returned a malformed body: {exc}'
            if not same:
                ok, error = False, error or 'evaluator returned a result for a different body'
        return EvalResult(candidate=cand, fitness=float(ev.fitness), ok=ok, error=error,
                          evaluator=ev.evaluator or '', wall_time_s=float(ev.wall_time_s),
                          env_steps=int(ev.env_steps))

    def evaluate_batch(self, candidates: List[Candidate], on_result: Optional[Callable] = None,
                       task: Optional[str] = None, train_steps: Optional[int] = None) -> List[EvalResult]:
        """Every candidate's result, in order; ``task`` and ``train_steps`` default to the pool's."""
        task = self.task if task is None else task
        train_steps = self.train_steps if train_steps is None else train_steps
        results: List[Optional[EvalResult]] = [None] * len(candidates)
        pending = list(range(len(candidates)))      # indices waiting for an evaluator, in order
        attempts_made = [0] * len(candidates)
        inflight: List[_Attempt] = []
        no_evaluator_since: Optional[float] = None
        wake = threading.Event()                     # set by every future of this call and by freed slots

        finished: List[EvalResult] = []             # results to hand to on_result, outside the lock

        def finish(i: int, result: EvalResult):
            if results[i] is None:
                results[i] = result
                finished.append(result)

        def release(att: _Attempt, outcome: str):
            ev = self.evaluators[att.evaluator]
            ev.in_flight -= 1
            ev.stats[outcome] += 1
            inflight.remove(att)
            self._wake_all()

        def lose(att: _Attempt, why: str):
            ev = self.evaluators[att.evaluator]
            ev.resting_until = time.monotonic() + self.rest_s
            release(att, 'lost')
            if att.goal_handle is not None:
                att.goal_handle.cancel_goal_async()  # best effort: frees a paused evaluator later
            if results[att.index] is not None:
                return
            if attempts_made[att.index] >= self.max_attempts:
                finish(att.index, EvalResult(candidates[att.index], math.nan, False,
                                             f'gave up after {attempts_made[att.index]} attempts; last: {why}'))
            else:
                self.resent_goals += 1
                self.log(f're-sending body {candidates[att.index].id}: {why}')
                pending.insert(0, att.index)

        def send(name: str, i: int, now: float):
            ev = self.evaluators[name]
            attempts_made[i] += 1
            ev.in_flight += 1
            ev.most_in_flight = max(ev.most_in_flight, ev.in_flight)
            att = _Attempt(i, name, now, now)
            att.goal_future = ev.client.send_goal_async(self._goal(candidates[i], task, train_steps),
                                                   feedback_callback=att.on_feedback)
            att.goal_future.add_done_callback(lambda _f: wake.set())
            inflight.append(att)

        with self._lock:
            self._waiters.append(wake)
        try:
            while any(r is None for r in results):
                wake.clear()
                now = time.monotonic()
                with self._lock:
                    if pending:  # hand pending bodies to free slots
                        for name in self._free_slots(now, task)[:len(pending)]:
                            send(name, pending.pop(0), now)
                    up = [e for e in self.evaluators.values() if e.client.server_is_ready()]
                    if pending and not inflight and not any(task not in e.refused_tasks for e in up):
                        no_evaluator_since = no_evaluator_since or now
                        if up and now - no_evaluator_since > REFUSED_GRACE_S:  # every one up refused
                            raise TaskNotServedError(f'no evaluator on the graph can serve task {task!r}: ' +
                                                     '; '.join(f'{e.name}: {e.refused_tasks[task]}' for e in up))
                        if now - no_evaluator_since > self.no_evaluator_timeout_s:
                            raise RuntimeError(f'no evaluator on the graph for {self.no_evaluator_timeout_s:.0f} s '
                                               f'({len(pending)} bodies waiting)')
                    else:
                        no_evaluator_since = None
                    # Advance the attempts in flight.
                    for att in list(inflight):
                        name = att.evaluator
                        if att.goal_handle is None:
                            if att.goal_future.done():
                                handle = att.goal_future.result()
                                if not handle.accepted:
                                    self.evaluators[name].stats['rejected'] += 1
                                    lose(att, f'{name} rejected the goal')
                                    continue
                                att.goal_handle, att.result_future = handle, handle.get_result_async()
                                att.result_future.add_done_callback(lambda _f: wake.set())
                                att.last_sign_of_life = now
                        elif att.result_future.done():
                            result = self._result(candidates[att.index], att.result_future.result().result)
                            refused = result.error.startswith(Evaluation.ERROR_UNKNOWN_TASK)
                            release(att, 'rejected' if refused else 'done')
                            if refused:  # no more goals of this task for it; another may serve it
                                self.evaluators[name].refused_tasks[task] = result.error
                                self.log(f'{name} cannot serve task {task!r}: {result.error}')
                                pending.insert(0, att.index)
                            else:
                                finish(att.index, result)
                            continue
                        if now - att.last_sign_of_life > self.feedback_timeout_s:
                            lose(att, f'no word from {name} for {self.feedback_timeout_s:.0f} s')
                        elif self.goal_timeout_s > 0 and now - att.sent > self.goal_timeout_s:
                            lose(att, f'{name} took longer than goal_timeout_s={self.goal_timeout_s:.0f} s')
                while finished:
                    result = finished.pop(0)
                    if on_result is not None:
                        on_result(result)
                if any(r is None for r in results):
                    wake.wait(WAKE_S)
        finally:
            with self._lock:
                self._waiters.remove(wake)
                for att in inflight:  # an exception (no evaluator) left these: give their slots back
                    self.evaluators[att.evaluator].in_flight -= 1
        return results


class GeneratorClient:
    """The loop's ``generate`` over the ``generate_offspring`` service."""

    def __init__(self, node: Node, service: str = 'generate_offspring', timeout_s: float = 60.0):
        self.client = node.create_client(GenerateOffspring, service)
        self.timeout_s = timeout_s
        self.call_s: List[float] = []  # wall time of every call, answered or not (pgde_bench.ros_overhead)

    def ready(self, timeout_s: float = 0.0) -> bool:
        return self.client.wait_for_service(timeout_sec=timeout_s)

    def generate(self, *args, **kwargs):
        t0 = time.monotonic()
        try:
            return self._generate(*args, **kwargs)
        finally:
            self.call_s.append(time.monotonic() - t0)

    def _generate(self, run_id, generation, history, seen, count, seed, label_mode, binary_top_fraction,
                  use_confidence, use_guidance, shape, regressor_seed):
        if not (self.client.service_is_ready()
                or self.client.wait_for_service(timeout_sec=min(5.0, self.timeout_s))):
            raise GeneratorError('no generate_offspring service on the graph')
        *earlier, (latest_bodies, latest_fitness) = history
        req = GenerateOffspring.Request(
            run_id=run_id, generation=int(generation),
            evaluated=[body_to_msg(b) for b in latest_bodies], fitness=[float(f) for f in latest_fitness],
            history_bodies=[body_to_msg(b) for bodies, _ in earlier for b in bodies],
            history_fitness=[float(f) for _, fits in earlier for f in fits],
            history_batch_sizes=[len(bodies) for bodies, _ in earlier],
            seen=[Morphology(id=b) if isinstance(b, str) else body_to_msg(b) for b in seen], count=int(count),
            seed=int(seed) % 2 ** 63, height=int(shape[0]), width=int(shape[1]),
            label_mode=label_mode, binary_top_fraction=float(binary_top_fraction),
            use_confidence=bool(use_confidence), use_guidance=bool(use_guidance),
            regressor_seed=int(regressor_seed) % 2 ** 63)
        future = self.client.call_async(req)
        deadline = time.monotonic() + self.timeout_s
        while not future.done():
            if time.monotonic() > deadline:
                self.client.remove_pending_request(future)
                raise GeneratorError(f'generate_offspring gave no answer in {self.timeout_s:.0f} s')
            time.sleep(POLL_S)
        res = future.result()
        if not res.ok:
            raise GeneratorError(f'generator refused: {res.error}')
        try:
            bodies = [body_from_msg(b) for b in res.bodies]
        except ValueError as exc:
            raise GeneratorError(f'generator returned an invalid body: {exc}') from None
        if len(bodies) != count or len(res.preference) != count or len(res.confidence) != count:
            raise GeneratorError(f'generator returned {len(bodies)} bodies for {count} asked')
        return _Generated(bodies, list(res.preference), list(res.confidence), float(res.regressor_loss),
                          float(res.mean_confidence), float(res.valid_raw_fraction))


@dataclass
class _Generated:
    bodies: list
    preference: list
    confidence: list
    regressor_loss: float
    mean_confidence: float
    valid_raw_fraction: float
