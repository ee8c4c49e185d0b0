"""Tasks where the robot moves itself: Walker, BridgeWalker, BidirectionalWalker and the terrain
tasks (DownStepper, UpStepper, ObstacleTraverser, PlatformJumper, GapJumper).  Rewards, thresholds
and observation layouts as EvoGym 2.0's (docs/tasks.md)."""

from __future__ import annotations

import math

import numpy as np

from .. import sim
from .base import FLOOR_COLUMNS, TaskBatch, flipped

FAIL_PENALTY = -3.0          # EvoGym's reward for falling / flipping


class LocomotionTask(TaskBatch):
    """Reward Δx_com per step; ends with ``success_bonus`` once x_com > ``success_x``, with -3 when
    flipped (if ``flip_margin`` is set) or when y_com < ``fall_y`` (if set).  The observation is
    vel_com, then ort if ``with_ort``, rel_pos, then floor if ``with_floor``."""

    success_x: float | None = None
    success_bonus: float = 1.0
    flip_margin: float | None = None
    fall_y: float | None = None
    with_ort: bool = False
    with_floor: bool = False

    @classmethod
    def obs_size(cls, n_points: int) -> int:
        return 2 + int(cls.with_ort) + 2 * n_points + FLOOR_COLUMNS * int(cls.with_floor)

    def _observe(self) -> np.ndarray:
        parts = [self.vel_com()]
        if self.with_ort:
            parts.append(self.ort()[:, None])
        parts.append(self.rel_pos())
        if self.with_floor:
            parts.append(self.floor())
        return np.concatenate(parts, axis=1).astype(np.float32)

    def _reward(self):
        x, y = self.com()[:, 0], self.com()[:, 1]
        reward, self._x_prev = x - self._x_prev, x.copy()
        terminated = np.zeros(self.n_worlds, dtype=bool)
        # the first of these that holds decides a world's end
        if self.success_x is not None:
            success = x > self.success_x
            reward = np.where(success, reward + self.success_bonus, reward)
            terminated |= success
        if self.fall_y is not None:
            fell = ~terminated & (y < self.fall_y)
            reward = np.where(fell, reward + FAIL_PENALTY, reward)
            terminated |= fell
        if self.flip_margin is not None:
            flips = ~terminated & flipped(self.ort(), self.flip_margin)
            reward = np.where(flips, reward + FAIL_PENALTY, reward)
            terminated |= flips
        return reward, terminated


class Walker(LocomotionTask):
    task, max_steps, success_x = 'Walker-v0', 500, 9.9


class BridgeWalker(LocomotionTask):
    task, max_steps, success_x, with_ort = 'BridgeWalker-v0', 500, 6.0, True


class DownStepper(LocomotionTask):
    task, max_steps, success_x, success_bonus = 'DownStepper-v0', 500, 7.4, 2.0
    flip_margin, with_ort, with_floor = 0.0, True, True


class UpStepper(LocomotionTask):
    task, max_steps, success_x, success_bonus = 'UpStepper-v0', 600, 6.9, 2.0
    flip_margin, with_ort, with_floor = math.pi / 12, True, True


class ObstacleTraverser(LocomotionTask):
    task, max_steps, success_x, success_bonus = 'ObstacleTraverser-v0', 1000, 7.9, 2.0
    flip_margin, with_ort, with_floor = 0.0, True, True


class PlatformJumper(LocomotionTask):
    task, max_steps, fall_y, flip_margin = 'PlatformJumper-v0', 1000, 0.4, 0.0
    with_ort, with_floor = True, True


class GapJumper(LocomotionTask):
    task, max_steps, fall_y = 'GapJumper-v0', 1000, 0.4
    with_ort, with_floor = True, True


class BidirectionalWalker(TaskBatch):
    """Walk to a sequence of goal columns drawn from each world's seeded generator (EvoGym draws them from
    Python's global random).  Reward: distance to the current goal before minus after the step."""

    task, max_steps = 'BidirectionalWalker-v0', 1000
    memory = ('_dist_prev',)
    GOAL_START = 35              # voxels: where the goal sequence starts
    GOAL_RANGE = (20, 50)        # goal columns drawn uniformly from [20, 50)
    GOAL_TOTAL = 100             # voxels of summed goal-to-goal distance
    GOAL_REACHED = 2             # voxels

    @classmethod
    def obs_size(cls, n_points: int) -> int:
        return 5 + 2 * n_points

    def __init__(self, body, n_worlds: int = 1, physics: sim.Physics = sim.PHYSICS, np_random=None):
        self.goals = [None] * n_worlds                  # per world: its goal positions
        self.goal_index = np.zeros(n_worlds, dtype=np.int64)
        super().__init__(body, n_worlds, physics, np_random)

    def _start_state(self, worlds):
        for k in worlds.tolist():
            goals, prev, total = [], self.GOAL_START, 0
            while total < self.GOAL_TOTAL:
                g = int(self.np_random[k].integers(*self.GOAL_RANGE))
                total += abs(g - prev)
                goals.append(g)
                prev = g
            self.goals[k] = np.array(goals, dtype=np.float64) * 0.1
            self.goal_index[k] = 0
            self._dist_prev[k] = abs(self.goals[k][0] - self.com()[k, 0])

    def _observe(self):
        goal = np.array([g[min(i, len(g) - 1)] for g, i in zip(self.goals, self.goal_index.tolist())])
        x = self.com()[:, 0]
        return np.concatenate([self.vel_com(), self.rel_pos(), self.goal_index[:, None], goal[:, None],
                               (goal - x)[:, None]], axis=1).astype(np.float32)

    def _reward(self):
        rewards, terminated = np.zeros(self.n_worlds), np.zeros(self.n_worlds, dtype=bool)
        for k, x in enumerate(self.com()[:, 0].tolist()):
            goals = self.goals[k]
            dist = abs(goals[self.goal_index[k]] - x)
            rewards[k] = self._dist_prev[k] - dist
            if dist < self.GOAL_REACHED * 0.1:
                self.goal_index[k] += 1
                if self.goal_index[k] == len(goals):
                    rewards[k] += 1.0
                    terminated[k] = True
                    continue
                dist = abs(goals[self.goal_index[k]] - x)
            self._dist_prev[k] = dist
        return rewards, terminated
