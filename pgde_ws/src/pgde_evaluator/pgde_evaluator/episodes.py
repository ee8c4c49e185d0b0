"""Episodes of a task for one evaluation, shared by the entry point and both fitting modes.

The task's env timed into a :class:`SimClock`, 32-bit seeds, one seeded rollout of a controller,
and :class:`Cancelled`, raised when the caller's ``should_cancel`` says stop.  Imports no rclpy
and no torch.
"""

from __future__ import annotations

import time
from typing import Callable, Optional

import gymnasium
import numpy as np

CancelFn = Callable[[], bool]


class Cancelled(Exception):
    """The evaluation was stopped because ``should_cancel`` returned True."""


class SimClock:
    """Time and steps spent in the simulator, summed over every env of one evaluation."""

    def __init__(self):
        self.seconds = 0.0
        self.steps = 0


class TimedEnv(gymnasium.Wrapper):
    """Adds the time spent in reset/step, and the number of steps, to a :class:`SimClock`."""

    def __init__(self, env, clock: SimClock):
        super().__init__(env)
        self.clock = clock

    def reset(self, **kwargs):
        t0 = time.perf_counter()
        out = self.env.reset(**kwargs)
        self.clock.seconds += time.perf_counter() - t0
        return out

    def step(self, action):
        t0 = time.perf_counter()
        out = self.env.step(action)
        self.clock.seconds += time.perf_counter() - t0
        self.clock.steps += 1
        return out


def task_ids() -> tuple:
    import pgde_evaluator.tasks as tasks  # registers the pgde/* ids with gymnasium
    return tuple(tasks.TASK_IDS)


def check_task(task: str) -> str:
    known = task_ids()
    if task not in known:
        raise ValueError(f'unknown task {task!r}; known tasks: {", ".join(known)}')
    return task


def make_env(body: np.ndarray, task: str, clock: SimClock) -> TimedEnv:
    """The task's env for ``body``, timed into ``clock``."""
    return TimedEnv(gymnasium.make(check_task(task), body=body), clock)


def seed32(seed: int, offset: int = 0) -> int:
    """A 32-bit seed (numpy and sb3 need one) from any integer seed plus an offset."""
    return (int(seed) + offset) % 2**32


def rollout(env, controller, seed: int, should_cancel: Optional[CancelFn] = None,
            max_steps: Optional[int] = None) -> float:
    """Return of one episode of ``controller`` on ``env`` reset with ``seed``; with ``max_steps``, of its
    first ``max_steps`` steps at most."""
    obs, _ = env.reset(seed=seed)
    controller.reset()
    total, done, steps = 0.0, False, 0
    while not done and (max_steps is None or steps < max_steps):
        if should_cancel is not None and should_cancel():
            raise Cancelled('evaluation cancelled')
        obs, reward, terminated, truncated, _ = env.step(controller(obs))
        total += float(reward)
        done = terminated or truncated
        steps += 1
    return total
