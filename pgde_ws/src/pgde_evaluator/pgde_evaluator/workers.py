"""Evaluations in worker processes, so that one evaluator node serves several goals at once.

The simulator and PPO are CPU-bound Python: threads of one process would share one core through
the GIL, so an evaluator node with ``max_concurrent_goals`` > 1 runs each evaluation in one of
that many worker processes (spawned, each with its own interpreter).  :meth:`WorkerPool.evaluate`
takes evaluate_body's arguments and behaves like it, from the thread that calls it (one executor
thread per goal): the same arguments give the same outcome (evaluate_body seeds everything it
draws from, whatever process it runs in), progress comes back as it goes, and ``should_cancel``
stops the worker's evaluation at its next env step.  No rclpy here.
"""

from __future__ import annotations

import multiprocessing
import queue
import signal
from typing import Optional

from .episodes import Cancelled
from .evaluation import EvaluationOutcome, evaluate_body, warm_up

POLL_S = 0.05   # how often a waiting goal thread looks at should_cancel


def _serve(conn, cancel, warm_up_task: Optional[str], mode: str):
    """A worker's life: warm up, then evaluate each request that comes down ``conn`` until None."""
    # The node stops its workers (cancel flag, then None); a Ctrl-C in a terminal reaches the whole
    # process group, and a worker that died of it would be replaced while the node shuts down.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if warm_up_task:
        warm_up(warm_up_task, mode)
    conn.send(('ready',))

    def progress(done, total, mean_return):
        conn.send(('progress', done, total, mean_return))

    while True:
        request = conn.recv()
        if request is None:
            return
        try:
            out = evaluate_body(*request, progress=progress, should_cancel=lambda: bool(cancel.value))
        except Cancelled:
            conn.send(('cancelled',))
        except ValueError as exc:  # InvalidBodyError, unknown task, budget out of range
            conn.send(('refused', str(exc)))
        except Exception as exc:  # reported as the node reports an internal failure
            conn.send(('failed', f'{type(exc).__name__}: {exc}'))
        else:
            conn.send(('done', out.fitness, out.env_steps, out.wall_time_s, out.sim_time_s, out.learn_time_s))


class _Worker:
    def __init__(self, ctx, warm_up_task: Optional[str], mode: str):
        self.conn, child_conn = ctx.Pipe()
        # Read by the worker at every env step: a raw shared byte, no lock (a lock there costs time).
        self.cancel = ctx.RawValue('b', 0)
        self.process = ctx.Process(target=_serve, args=(child_conn, self.cancel, warm_up_task, mode), daemon=True)
        self.process.start()
        child_conn.close()

    def stop(self):
        try:
            self.conn.send(None)
        except OSError:
            pass
        self.process.join(5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(5)


class WorkerPool:
    """``size`` worker processes; :meth:`evaluate` blocks its caller until one has done the evaluation."""

    def __init__(self, size: int, mode: str, warm_up_task: Optional[str] = None):
        if size < 1:
            raise ValueError(f'a worker pool needs at least one worker, got {size}')
        self._ctx = multiprocessing.get_context('spawn')
        self._mode, self._warm_up_task = mode, warm_up_task
        self._workers = [_Worker(self._ctx, warm_up_task, mode) for _ in range(size)]
        for w in self._workers:  # the workers warm up side by side; wait for all of them
            if w.conn.recv()[0] != 'ready':
                raise RuntimeError('an evaluation worker did not start')
        self._free: queue.Queue = queue.Queue()
        for w in self._workers:
            self._free.put(w)

    @property
    def size(self) -> int:
        return len(self._workers)

    def evaluate(self, body, task, mode, steps, seed, progress=None, should_cancel=None) -> EvaluationOutcome:
        """evaluate_body(body, task, mode, steps, seed, progress, should_cancel) in a free worker."""
        worker = self._free.get()
        try:
            worker.conn.send((body, task, mode, steps, seed))
            while True:
                if should_cancel is not None and should_cancel():
                    worker.cancel.value = 1
                if not worker.conn.poll(POLL_S):
                    continue
                reply = worker.conn.recv()
                kind = reply[0]
                if kind == 'progress':
                    if progress is not None:
                        progress(*reply[1:])
                elif kind == 'done':
                    fitness, env_steps, wall, sim, learn = reply[1:]
                    return EvaluationOutcome(fitness, env_steps, wall, sim, learn)
                elif kind == 'cancelled':
                    raise Cancelled()
                elif kind == 'refused':
                    raise ValueError(reply[1])
                else:
                    raise RuntimeError(reply[1])
        except (EOFError, OSError):  # the worker died (killed, out of memory): start a fresh one
            worker.process.join(1)
            code = worker.process.exitcode
            worker = self._replace(worker)
            raise RuntimeError(f'evaluation worker process died (exit code {code})') from None
        finally:
            worker.cancel.value = 0
            self._free.put(worker)

    def _replace(self, dead: _Worker) -> _Worker:
        fresh = _Worker(self._ctx, self._warm_up_task, self._mode)
        fresh.conn.recv()
        self._workers[self._workers.index(dead)] = fresh
        return fresh

    def close(self):
        for w in self._workers:
            w.stop()
