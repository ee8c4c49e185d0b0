"""Tasks where the robot moves an object: Pusher (a soft 3x2 box) and BeamSlider (a rigid 10x2 beam on
pegs).  Rewards and observation layouts as EvoGym 2.0's (docs/tasks.md)."""

from __future__ import annotations

import numpy as np

from .base import TWO_PI, TaskBatch


class Pusher(TaskBatch):
    """Reward 0.75 Δx_box + 0.5 Δx_robot + (gap before - gap after), gap = |x_robot - x_box|; ends with
    +1 once the robot's x_com > 9.9.  Observation: robot vel_com, box com - robot com, box vel_com,
    rel_pos (6 + 2P)."""

    task, max_steps = 'Pusher-v0', 500
    memory = ('_robot_prev', '_box_prev')
    SUCCESS_X = 9.9

    @classmethod
    def obs_size(cls, n_points: int) -> int:
        return 6 + 2 * n_points

    def _box(self) -> np.ndarray:
        """The box's points' state, (K, B, 4)."""
        box = self.worlds[0].objects[0].sl
        return self.batch.state[self.batch.first[:, None] + np.arange(box.start, box.stop)]

    def box_com(self) -> np.ndarray:
        return self._box()[:, :, :2].mean(1)

    def _start_state(self, worlds):
        self._robot_prev[worlds], self._box_prev[worlds] = self.com()[worlds, 0], self.box_com()[worlds, 0]

    def _observe(self):
        box = self._box()
        return np.concatenate([self.vel_com(), box[:, :, :2].mean(1) - self.com(), box[:, :, 2:].mean(1),
                               self.rel_pos()], axis=1).astype(np.float32)

    def _reward(self):
        xr, xb = self.com()[:, 0], self.box_com()[:, 0]
        reward = (0.75 * (xb - self._box_prev) + 0.5 * (xr - self._robot_prev)
                  + np.abs(self._robot_prev - self._box_prev) - np.abs(xr - xb))
        self._robot_prev, self._box_prev = xr.copy(), xb.copy()
        success = xr > self.SUCCESS_X
        return np.where(success, reward + 1.0, reward), success


class BeamSlider(TaskBatch):
    """Reward (gap before - gap after) + Δx_beam, gap = |x_beam - x_robot|; no early end (EvoGym's
    success check effectively never fires).  Observation: beam com - robot com, robot vel_com, beam
    vel_com, beam ort, rel_pos (7 + 2P)."""

    task, max_steps = 'BeamSlider-v0', 1000
    memory = ('_robot_prev', '_beam_prev')

    @classmethod
    def obs_size(cls, n_points: int) -> int:
        return 7 + 2 * n_points

    def _beam(self) -> np.ndarray:
        """The beam's state, (K, 4)."""
        return self.batch.state[self.batch.first + self.worlds[0].rigid[0].index]

    def _start_state(self, worlds):
        self._robot_prev[worlds], self._beam_prev[worlds] = self.com()[worlds, 0], self._beam()[worlds, 0]

    def _observe(self):
        beam = self._beam()
        ort = np.array([world.rigid[0].angle for world in self.worlds]) % TWO_PI
        return np.concatenate([beam[:, :2] - self.com(), self.vel_com(), beam[:, 2:], ort[:, None],
                               self.rel_pos()], axis=1).astype(np.float32)

    def _reward(self):
        xr, xb = self.com()[:, 0], self._beam()[:, 0]
        reward = np.abs(self._beam_prev - self._robot_prev) - np.abs(xb - xr) + (xb - self._beam_prev)
        self._robot_prev, self._beam_prev = xr.copy(), xb.copy()
        return reward, np.zeros(self.n_worlds, dtype=bool)
