"""Tasks where the robot moves itself: Walker, BridgeWalker, BidirectionalWalker and the terrain
tasks (DownStepper, UpStepper, ObstacleTraverser, PlatformJumper, GapJumper).  Rewards, thresholds
and observation layouts as EvoGym 2.0's (shared/TASKS.md)."""

from __future__ import annotations

import math

import numpy as np

from .base import FLOOR_COLUMNS, VoxelEnv, flipped

FAIL_PENALTY = -3.0          # EvoGym's reward for falling / flipping


class LocomotionEnv(VoxelEnv):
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
            parts.append([self.ort()])
        parts.append(self.rel_pos())
        if self.with_floor:
            parts.append(self.floor())
        return np.concatenate(parts).astype(np.float32)

    def _reward(self):
        x, y = self.com()
        reward, self._x_prev = x - self._x_prev, x
        if self.success_x is not None and x > self.success_x:
            return reward + self.success_bonus, True
        if self.fall_y is not None and y < self.fall_y:
            return reward + FAIL_PENALTY, True
        if self.flip_margin is not None and flipped(self.ort(), self.flip_margin):
            return reward + FAIL_PENALTY, True
        return reward, False


class Walker(LocomotionEnv):
    task, max_steps, success_x = 'Walker-v0', 500, 9.9


class BridgeWalker(LocomotionEnv):
    task, max_steps, success_x, with_ort = 'BridgeWalker-v0', 500, 6.0, True


class DownStepper(LocomotionEnv):
    task, max_steps, success_x, success_bonus = 'DownStepper-v0', 500, 7.4, 2.0
    flip_margin, with_ort, with_floor = 0.0, True, True


class UpStepper(LocomotionEnv):
    task, max_steps, success_x, success_bonus = 'UpStepper-v0', 600, 6.9, 2.0
    flip_margin, with_ort, with_floor = math.pi / 12, True, True


class ObstacleTraverser(LocomotionEnv):
    task, max_steps, success_x, success_bonus = 'ObstacleTraverser-v0', 1000, 7.9, 2.0
    flip_margin, with_ort, with_floor = 0.0, True, True


class PlatformJumper(LocomotionEnv):
    task, max_steps, fall_y, flip_margin = 'PlatformJumper-v0', 1000, 0.4, 0.0
    with_ort, with_floor = True, True


class GapJumper(LocomotionEnv):
    task, max_steps, fall_y = 'GapJumper-v0', 1000, 0.4
    with_ort, with_floor = True, True


class BidirectionalWalker(VoxelEnv):
    """Walk to a sequence of goal columns drawn from the env's seeded generator (EvoGym draws them from
    Python's global random).  Reward: distance to the current goal before minus after the step."""

    task, max_steps = 'BidirectionalWalker-v0', 1000
    GOAL_START = 35              # voxels: where the goal sequence starts
    GOAL_RANGE = (20, 50)        # goal columns drawn uniformly from [20, 50)
    GOAL_TOTAL = 100             # voxels of summed goal-to-goal distance
    GOAL_REACHED = 2             # voxels

    @classmethod
    def obs_size(cls, n_points: int) -> int:
        return 5 + 2 * n_points

    def _start_state(self):
        goals, prev, total = [], self.GOAL_START, 0
        while total < self.GOAL_TOTAL:
            g = int(self.np_random.integers(*self.GOAL_RANGE))
            total += abs(g - prev)
            goals.append(g)
            prev = g
        self.goals = np.array(goals, dtype=np.float64) * 0.1
        self.goal_index = 0
        self._dist_prev = abs(self.goals[0] - self.com()[0])

    def _observe(self):
        goal = self.goals[min(self.goal_index, len(self.goals) - 1)]
        x = self.com()[0]
        return np.concatenate([self.vel_com(), self.rel_pos(), [self.goal_index, goal, goal - x]]).astype(np.float32)

    def _reward(self):
        x = self.com()[0]
        dist = abs(self.goals[self.goal_index] - x)
        reward = self._dist_prev - dist
        if dist < self.GOAL_REACHED * 0.1:
            self.goal_index += 1
            if self.goal_index == len(self.goals):
                return reward + 1.0, True
            dist = abs(self.goals[self.goal_index] - x)
        self._dist_prev = dist
        return reward, False
