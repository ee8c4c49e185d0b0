"""What the ten tasks share: K worlds of one task and one body stepped as one batch (:class:`TaskBatch`, with
observations (K, D), rewards (K,) and terminations (K,)), the gymnasium env that is a batch of one
(:class:`VoxelEnv`), and EvoGym's action and observation pieces.

Conventions (EvoGym's, docs/tasks.md): action = one target length ratio per actuator in [0.6, 1.6]
(clipped; actuators row-major); observation float32 built from

* ``vel_com`` (2): mean velocity of the robot's point masses,
* ``rel_pos`` (2P): each point mass minus the centre of mass, all x then all y (points row-major from
  the body's top-left corner),
* ``ort`` (1): rotation from the start pose in [0, 2pi),
* ``floor`` (11): for the 11 voxel columns centred on the robot, how far below the centre of mass the
  highest terrain surface lies, clipped to [0, 0.5].

Every figure is computed with the same floating-point operations, in the same order, for each world of a batch
as for a world alone, so that a batch of 16 gives each world the returns it has in a batch of 1, bit for bit.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numba
import numpy as np

from pgde_core import check_valid

from .. import sim
from ..terrain import TaskWorld, load_world

FLOOR_COLUMNS = 11          # EvoGym's floor observation width (voxel columns)
FLOOR_CLIP = 0.5            # EvoGym's clip of the floor distance
TWO_PI = 2.0 * math.pi


class TaskBatch:
    """``n_worlds`` worlds of one task, each with the robot ``body`` (a valid pgde_core grid: validated with
    :func:`pgde_core.check_valid`, which raises ``InvalidBodyError``), stepped as one :class:`sim.WorldBatch`.

    Subclasses set ``task``, ``max_steps`` and implement :meth:`_observe` / :meth:`_reward` /
    :meth:`_start_state` over all worlds at once; ``obs_size(P)`` gives the observation length for P points.
    The task's draws for world k (BidirectionalWalker's goals) come from ``np_random[k]`` (random if not given).
    World k's episode starts again with :meth:`reset_world`.  Episode length is the caller's (gymnasium's
    TimeLimit, or :class:`pgde_evaluator.vec_env.TaskVecEnv`).
    """

    task: str = ''
    max_steps: int = 500
    memory: tuple = ('_x_prev',)    # the task's per-world values remembered from step to step, (K,) each

    def __init__(self, body, n_worlds: int = 1, physics: sim.Physics = sim.PHYSICS, np_random=None):
        if n_worlds < 1:
            raise ValueError(f'a task batch needs at least one world, got {n_worlds}')
        self.body = check_valid(body)
        self.physics = physics
        self.world: TaskWorld = load_world(self.task)
        self._terrain_boxes = self.world.terrain_boxes()
        tops = self.world.surface_tops()
        pad = np.full((FLOOR_COLUMNS, tops.shape[1]), -np.inf)
        self._padded_tops = np.concatenate([pad, tops, pad])
        self.worlds = [self._make_world() for _ in range(n_worlds)]
        self.batch = sim.WorldBatch(self.worlds)
        robot = self.worlds[0].robot
        self.n_points, self.n_actuators = len(robot.mesh.points), self.worlds[0].n_actuators
        self._robot_rows = self.batch.first[:, None] + robot.sl.start + np.arange(self.n_points)   # (K, P)
        self.np_random = (list(np_random) if np_random is not None
                          else [np.random.default_rng() for _ in range(n_worlds)])
        if len(self.np_random) != n_worlds:
            raise ValueError(f'{len(self.np_random)} generators for {n_worlds} worlds')
        p0 = self.worlds[0].pos0[robot.sl]
        self._r0 = p0 - p0.mean(0)
        for name in self.memory:
            setattr(self, name, np.zeros(n_worlds))
        self._cache()
        self._start_state(np.arange(n_worlds))

    @property
    def n_worlds(self) -> int:
        return len(self.worlds)

    # ---- subclass interface ------------------------------------------------------------------------
    @classmethod
    def obs_size(cls, n_points: int) -> int:
        raise NotImplementedError

    def _observe(self) -> np.ndarray:
        """(K, obs_size) float32."""
        raise NotImplementedError

    def _reward(self) -> tuple:
        """(rewards (K,), terminated (K,)) of the step just simulated; updates the task's 'before' values."""
        raise NotImplementedError

    def _start_state(self, worlds: np.ndarray) -> None:
        """Task values remembered when the episodes of ``worlds`` (indices) start."""
        self._x_prev[worlds] = self.com()[worlds, 0]

    # ---- episodes ----------------------------------------------------------------------------------
    def reset_world(self, k: int, np_random: np.random.Generator | None = None) -> None:
        """World k's episode starts again from the task's start pose (a new world, as EvoGym's reset); the task's
        draws for it (BidirectionalWalker's goals) come from ``np_random`` if given, else from its generator."""
        if np_random is not None:
            self.np_random[k] = np_random
        self.worlds[k] = self._make_world()
        self.batch.replace(k, self.worlds[k])
        self._cache()
        self._start_state(np.array([k]))

    def observe(self) -> np.ndarray:
        return self._observe()

    def step(self, actions: np.ndarray) -> tuple:
        """Advance every world with ``actions`` (K, n_actuators), clipped to [0.6, 1.6] here.  Returns
        (observations (K, D) float32, rewards (K,) float64, terminated (K,) bool).  Raises FloatingPointError
        when a world's simulation became non-finite (the other worlds are left as they are)."""
        a = np.array(actions, dtype=np.float64).reshape(self.n_worlds, self.n_actuators)
        # np.clip's Python wrapper costs more than the two ufuncs it comes to (the same values, NaN included)
        a = np.minimum(np.maximum(a, sim.ACTION_LOW, out=a), sim.ACTION_HIGH, out=a)
        self.batch.step(list(a) if self.n_worlds > 1 else [a[0]])
        self._cache()
        bad = ~np.isfinite(self._c).all(1)
        if bad.any():   # never seen in the stability sweep; fail loudly if it happens
            k = int(np.flatnonzero(bad)[0])
            raise FloatingPointError(f'{self.task}: the simulation of world {k} became non-finite at '
                                     f't={self.worlds[k].time:.3f}')
        rewards, terminated = self._reward()
        return self._observe(), rewards, terminated

    # ---- pieces ------------------------------------------------------------------------------------
    def _make_world(self) -> sim.World:
        return sim.World(self.body, self.world.start_voxel, terrain_boxes=self._terrain_boxes,
                         soft_objects=self.world.soft_objects(), rigid_objects=self.world.rigid_boxes(),
                         physics=self.physics)

    def _cache(self) -> None:
        """Robot state of this step, computed once: mean of x, y, vx, vy per world (numpy's sum over the points in
        order, not a BLAS product, whose rounding depends on the CPU's kernel; docs/evaluator.md, "Determinism")."""
        self._r = self.batch.state[self._robot_rows]            # (K, P, 4)
        self._c = self._r.sum(1) / self.n_points

    def com(self) -> np.ndarray:
        return self._c[:, :2]

    def vel_com(self) -> np.ndarray:
        return self._c[:, 2:]

    def rel_pos(self) -> np.ndarray:
        return (self._r[:, :, :2] - self._c[:, None, :2]).transpose(0, 2, 1).reshape(self.n_worlds, -1)

    def ort(self) -> np.ndarray:
        """EvoGym's orientation estimate, per world: the mean over points of the angle between each point's
        direction from the centre of mass now and at the start, weighted by its start distance, taken as
        clockwise (2 pi minus it) when the summed cross products say so.  A body that only deforms reads a
        small angle too, which is what EvoGym's flip checks see."""
        return _orientations(np.ascontiguousarray(self._r[:, :, :2]), np.ascontiguousarray(self._c[:, :2]), self._r0)

    def floor(self) -> np.ndarray:
        x, y = self._c[:, 0], self._c[:, 1]
        # surface tops padded with FLOOR_COLUMNS empty columns each side: columns off the world see none
        half = FLOOR_COLUMNS // 2
        col = np.minimum(np.maximum(np.floor(x / sim.VOXEL).astype(np.int64), -half - 1), self.world.width + half)
        tops = self._padded_tops[(col + FLOOR_COLUMNS - half)[:, None] + np.arange(FLOOR_COLUMNS)]   # (K, 11, T)
        below = np.where(tops <= y[:, None, None], tops, -np.inf).max(2)
        return np.minimum(np.maximum(y[:, None] - below, 0.0), FLOOR_CLIP)


class VoxelEnv(gym.Env):
    """A robot body in one task: the gymnasium env, a :class:`TaskBatch` of one world (``tasks``), so that a single
    env and the worlds of a batch run the same code.  Each task's env class sets ``task_class``.

    Construction: ``VoxelEnv(body, render_mode=None)``; ``body`` is any valid pgde_core grid.
    """

    metadata = {'render_modes': ['rgb_array'], 'render_fps': 50}
    task_class: type = TaskBatch

    def __init__(self, body, render_mode: str | None = None, physics: sim.Physics = sim.PHYSICS):
        if render_mode not in (None, 'rgb_array'):
            raise ValueError(f'render_mode must be None or "rgb_array", got {render_mode!r}')
        self.render_mode = render_mode
        self.tasks = self.task_class(body, 1, physics)
        self.task, self.max_steps = self.tasks.task, self.tasks.max_steps
        self.body, self.physics, self.world, self.n_points = self.tasks.body, physics, self.tasks.world, \
            self.tasks.n_points
        self.action_space = gym.spaces.Box(sim.ACTION_LOW, sim.ACTION_HIGH, (self.tasks.n_actuators,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.task_class.obs_size(self.n_points),),
                                                np.float32)

    @property
    def sim(self) -> sim.World:
        return self.tasks.worlds[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.tasks.reset_world(0, self.np_random)
        return self.tasks.observe()[0], {}

    def step(self, action):
        obs, rewards, terminated = self.tasks.step(np.asarray(action)[None])
        return obs[0], float(rewards[0]), bool(terminated[0]), False, {}

    def com(self) -> np.ndarray:
        return self.tasks.com()[0]

    def render(self):
        if self.render_mode != 'rgb_array':
            return None
        from ..render import render_frame
        return render_frame(self)


def flipped(ort: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """EvoGym's 'upside down' test: rotation inside (pi/2 - margin, 3pi/2 + margin)."""
    return (math.pi / 2 - margin < ort) & (ort < 3 * math.pi / 2 + margin)


@numba.njit(cache=True)
def _orientations(points, com, r0):
    """:meth:`TaskBatch.ort` of each world (``points`` (K, P, 2), ``com`` (K, 2), the start pose ``r0`` (P, 2)), in
    numpy's operations and order of summation (:func:`numpy_sum`) and the C library's acos (as ``math.acos``)."""
    n_worlds, n_points = points.shape[0], points.shape[1]
    out = np.empty(n_worlds)
    mag0 = np.empty(n_points)
    for i in range(n_points):
        mag0[i] = np.sqrt(r0[i, 0] * r0[i, 0] + r0[i, 1] * r0[i, 1])
    total0 = numpy_sum(mag0, n_points)
    weighted, cross = np.empty(n_points), np.empty(n_points)
    for k in range(n_worlds):
        n = 0
        for i in range(n_points):
            rx, ry = points[k, i, 0] - com[k, 0], points[k, i, 1] - com[k, 1]
            mag = np.sqrt(rx * rx + ry * ry)
            if mag0[i] * mag > 1e-12:
                ux, uy = rx / mag, ry / mag
                u0x, u0y = r0[i, 0] / mag0[i], r0[i, 1] / mag0[i]
                weighted[n] = math.acos(min(max(ux * u0x + uy * u0y, -1.0), 1.0)) * mag0[i]
                cross[n] = ux * u0y - uy * u0x
                n += 1
        angle = numpy_sum(weighted, n) / total0
        out[k] = TWO_PI - angle if numpy_sum(cross, n) > 0 else angle
    return out


@numba.njit(cache=True)
def numpy_sum(a, n):
    """``a[:n].sum()`` as numpy computes it for a contiguous float64 array, bit for bit: pairwise, in blocks of at
    most 128 summed with 8 accumulators."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    if n <= 128:
        r = a[:8].copy()
        i = 8
        while i < n - n % 8:
            for j in range(8):
                r[j] += a[i + j]
            i += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        while i < n:
            res += a[i]
            i += 1
        return res
    half = n // 2
    half -= half % 8
    return numpy_sum(a, half) + numpy_sum(a[half:], n - half)
