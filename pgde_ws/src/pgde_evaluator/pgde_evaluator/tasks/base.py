"""Base gymnasium env shared by the ten tasks: world construction, EvoGym's action and observation pieces.

Conventions (EvoGym's, shared/TASKS.md): action = one target length ratio per actuator in [0.6, 1.6]
(clipped; actuators row-major); observation float32 built from

* ``vel_com`` (2): mean velocity of the robot's point masses,
* ``rel_pos`` (2P): each point mass minus the centre of mass, all x then all y (points row-major from
  the body's top-left corner),
* ``ort`` (1): rotation from the start pose in [0, 2pi),
* ``floor`` (11): for the 11 voxel columns centred on the robot, how far below the centre of mass the
  highest terrain surface lies, clipped to [0, 0.5].
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from pgde_core import check_valid

from .. import sim
from ..terrain import TaskWorld, load_world

FLOOR_COLUMNS = 11          # EvoGym's floor observation width (voxel columns)
FLOOR_CLIP = 0.5            # EvoGym's clip of the floor distance
TWO_PI = 2.0 * math.pi


class VoxelEnv(gym.Env):
    """A robot body in one task world.  Subclasses set ``task``, ``max_steps`` and implement
    :meth:`_observe` / :meth:`_reward`; ``obs_size(P)`` gives the observation length for P points.

    Construction: ``VoxelEnv(body, render_mode=None)``; ``body`` is any valid pgde_core grid
    (validated with :func:`pgde_core.check_valid`, which raises ``InvalidBodyError``).
    """

    metadata = {'render_modes': ['rgb_array'], 'render_fps': 50}
    task: str = ''
    max_steps: int = 500

    def __init__(self, body, render_mode: str | None = None, physics: sim.Physics = sim.PHYSICS):
        self.body = check_valid(body)
        self.physics = physics
        if render_mode not in (None, 'rgb_array'):
            raise ValueError(f'render_mode must be None or "rgb_array", got {render_mode!r}')
        self.render_mode = render_mode
        self.world: TaskWorld = load_world(self.task)
        self._terrain_boxes = self.world.terrain_boxes()
        tops = self.world.surface_tops()
        pad = np.full((FLOOR_COLUMNS, tops.shape[1]), -np.inf)
        self._padded_tops = np.concatenate([pad, tops, pad])
        self.sim = self._make_sim()
        self.n_points = len(self.sim.robot.mesh.points)
        n_act = self.sim.n_actuators
        self.action_space = gym.spaces.Box(sim.ACTION_LOW, sim.ACTION_HIGH, (n_act,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.obs_size(self.n_points),), np.float32)
        self._cache()
        self._start_pose()
        self._start_state()

    # ---- subclass interface ------------------------------------------------------------------------
    @classmethod
    def obs_size(cls, n_points: int) -> int:
        raise NotImplementedError

    def _observe(self) -> np.ndarray:
        raise NotImplementedError

    def _reward(self) -> tuple:
        """(reward, terminated) of the step just simulated; may update the task's 'before' values."""
        raise NotImplementedError

    def _start_state(self) -> None:
        """Task values remembered at reset (positions before the first step)."""
        self._x_prev = self.com()[0]

    # ---- gymnasium API -----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.sim = self._make_sim()
        self._cache()
        self._start_pose()
        self._start_state()
        return self._observe(), {}

    def step(self, action):
        a = np.array(action, dtype=np.float64).reshape(self.action_space.shape)
        # np.clip's Python wrapper costs more than the two ufuncs it comes to (the same values, NaN included)
        self.sim.step(np.minimum(np.maximum(a, sim.ACTION_LOW, out=a), sim.ACTION_HIGH, out=a))
        self._cache()
        if not np.isfinite(self._c).all():   # never seen in the stability sweep; fail loudly if it happens
            raise FloatingPointError(f'{self.task}: simulation became non-finite at t={self.sim.time:.3f}')
        reward, terminated = self._reward()
        return self._observe(), float(reward), bool(terminated), False, {}

    def render(self):
        if self.render_mode != 'rgb_array':
            return None
        from ..render import render_frame
        return render_frame(self)

    # ---- pieces ------------------------------------------------------------------------------------
    def _make_sim(self) -> sim.World:
        return sim.World(self.body, self.world.start_voxel, terrain_boxes=self._terrain_boxes,
                         soft_objects=self.world.soft_objects(), rigid_objects=self.world.rigid_boxes(),
                         physics=self.physics)

    def _start_pose(self) -> None:
        p0 = self.sim.pos0[self.sim.robot.sl]
        self._r0 = p0 - p0.mean(0)

    def _cache(self) -> None:
        """Robot state of this step, computed once: mean of x, y, vx, vy (numpy's sum, not a BLAS product, whose
        rounding depends on the CPU's kernel; docs/evaluator.md, "Determinism").  ``sum(0) / n`` is what
        ``mean(0)`` computes, bit for bit, without its Python wrapper."""
        self._r = self.sim.state[self.sim.robot.sl]
        self._c = self._r.sum(0) / len(self._r)

    def com(self) -> np.ndarray:
        return self._c[:2]

    def vel_com(self) -> np.ndarray:
        return self._c[2:]

    def rel_pos(self) -> np.ndarray:
        return (self._r[:, :2] - self._c[:2]).T.ravel()

    def ort(self) -> float:
        """EvoGym's orientation estimate: the mean over points of the angle between each point's
        direction from the centre of mass now and at the start, weighted by its start distance,
        taken as clockwise (2 pi minus it) when the summed cross products say so.  A body that only
        deforms reads a small angle too, which is what EvoGym's flip checks see."""
        r = self._r[:, :2] - self._c[:2]
        r0 = self._r0
        mag0 = np.sqrt((r0 * r0).sum(1))
        mag = np.sqrt((r * r).sum(1))
        ok = mag0 * mag > 1e-12
        u = r[ok] / mag[ok, None]
        u0 = r0[ok] / mag0[ok, None]
        angle = float((sim.libm(math.acos, np.clip((u * u0).sum(1), -1.0, 1.0)) * mag0[ok]).sum() / mag0.sum())
        cross = float((u[:, 0] * u0[:, 1] - u[:, 1] * u0[:, 0]).sum())
        return TWO_PI - angle if cross > 0 else angle

    def floor(self) -> np.ndarray:
        x, y = self._c[0], self._c[1]
        # surface tops padded with FLOOR_COLUMNS empty columns each side: columns off the world see none
        half = FLOOR_COLUMNS // 2
        col = min(max(int(math.floor(x / sim.VOXEL)), -half - 1), self.world.width + half)
        tops = self._padded_tops[col - half + FLOOR_COLUMNS:col + half + 1 + FLOOR_COLUMNS]
        below = np.where(tops <= y, tops, -np.inf).max(1)
        return np.minimum(np.maximum(y - below, 0.0), FLOOR_CLIP)


def flipped(ort: float, margin: float = 0.0) -> bool:
    """EvoGym's 'upside down' test: rotation inside (pi/2 - margin, 3pi/2 + margin)."""
    return math.pi / 2 - margin < ort < 3 * math.pi / 2 + margin
