"""Tasks where the robot moves an object: Pusher (a soft 3x2 box) and BeamSlider (a rigid 10x2 beam on
pegs).  Rewards and observation layouts as EvoGym 2.0's (shared/TASKS.md)."""

from __future__ import annotations

import math

import numpy as np

from .base import TWO_PI, VoxelEnv


class Pusher(VoxelEnv):
    """Reward 0.75 Δx_box + 0.5 Δx_robot + (gap before - gap after), gap = |x_robot - x_box|; ends with
    +1 once the robot's x_com > 9.9.  Observation: robot vel_com, box com - robot com, box vel_com,
    rel_pos (6 + 2P)."""

    task, max_steps = 'Pusher-v0', 500
    SUCCESS_X = 9.9

    @classmethod
    def obs_size(cls, n_points: int) -> int:
        return 6 + 2 * n_points

    def box_com(self):
        return self.sim.pos[self.sim.objects[0].sl].mean(0)

    def _start_state(self):
        self._robot_prev, self._box_prev = self.com()[0], self.box_com()[0]

    def _observe(self):
        box = self.sim.objects[0].sl
        return np.concatenate([self.vel_com(), self.box_com() - self.com(), self.sim.vel[box].mean(0),
                               self.rel_pos()]).astype(np.float32)

    def _reward(self):
        xr, xb = self.com()[0], self.box_com()[0]
        reward = (0.75 * (xb - self._box_prev) + 0.5 * (xr - self._robot_prev)
                  + abs(self._robot_prev - self._box_prev) - abs(xr - xb))
        self._robot_prev, self._box_prev = xr, xb
        if xr > self.SUCCESS_X:
            return reward + 1.0, True
        return reward, False


class BeamSlider(VoxelEnv):
    """Reward (gap before - gap after) + Δx_beam, gap = |x_beam - x_robot|; no early end (EvoGym's
    success check effectively never fires).  Observation: beam com - robot com, robot vel_com, beam
    vel_com, beam ort, rel_pos (7 + 2P)."""

    task, max_steps = 'BeamSlider-v0', 1000

    @classmethod
    def obs_size(cls, n_points: int) -> int:
        return 7 + 2 * n_points

    def _beam(self):
        return self.sim.rigid[0].index

    def _start_state(self):
        self._robot_prev, self._beam_prev = self.com()[0], self.sim.pos[self._beam(), 0]

    def _observe(self):
        i = self._beam()
        ort = self.sim.rigid[0].angle % TWO_PI
        return np.concatenate([self.sim.pos[i] - self.com(), self.vel_com(), self.sim.vel[i], [ort],
                               self.rel_pos()]).astype(np.float32)

    def _reward(self):
        xr, xb = self.com()[0], self.sim.pos[self._beam(), 0]
        reward = abs(self._beam_prev - self._robot_prev) - abs(xb - xr) + (xb - self._beam_prev)
        self._robot_prev, self._beam_prev = xr, xb
        return reward, False
