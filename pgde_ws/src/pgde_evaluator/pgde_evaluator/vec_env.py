"""The worlds of one :class:`~pgde_evaluator.tasks.TaskBatch` as a stable-baselines3 ``VecEnv``: PPO's N_ENVS envs of
one body stepped as one batch, instead of N gymnasium envs stepped one after the other (``DummyVecEnv``).

What the per-env stack ``DummyVecEnv([Monitor(RescaleAction(TimedEnv(gymnasium.make(task)), -1, 1))] * N)`` gives,
it gives the same, value for value: actions in [-1, 1] rescaled with gymnasium's own rescaling, episodes cut at the
task's ``max_steps`` (``TimeLimit.truncated`` in the info when cut there and not terminated), a world whose episode
ended reset at once with its last observation in ``terminal_observation``, Monitor's ``episode`` info (return,
length, seconds), float32 rewards, and each world's reset seeded once with ``seed + k`` by :meth:`seed`.  So a PPO
training on it is the training on the per-env stack, bit for bit (tested), at a fraction of the Python around the
simulator.  Imports no rclpy and no torch.
"""

from __future__ import annotations

import time

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.wrappers.utils import rescale_box
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from . import sim
from .episodes import SimClock
from .tasks import task_class


class TaskVecEnv(VecEnv):
    """``n_envs`` worlds of ``task`` (an EvoGym name or a ``pgde/...`` id) with the robot ``body``.  With
    ``rescale_actions`` the policy acts in [-1, 1] (as through gymnasium's RescaleAction), else in the task's
    [0.6, 1.6].  Time and steps in the simulator are added to ``clock``."""

    def __init__(self, body, task: str, n_envs: int, clock: SimClock | None = None, rescale_actions: bool = True,
                 physics: sim.Physics = sim.PHYSICS):
        self.clock = clock if clock is not None else SimClock()
        t0 = time.perf_counter()
        self.tasks = task_class(task)(body, n_envs, physics)
        self.clock.seconds += time.perf_counter() - t0
        self.max_steps = self.tasks.max_steps
        n_act = self.tasks.n_actuators
        task_box = spaces.Box(sim.ACTION_LOW, sim.ACTION_HIGH, (n_act,), np.float32)
        if rescale_actions:
            one = np.ones(n_act, dtype=np.float32)
            action_space, _, self._to_task = rescale_box(task_box, -one, one)
        else:
            action_space, self._to_task = task_box, None
        observation_space = spaces.Box(-np.inf, np.inf, (self.tasks.obs_size(self.tasks.n_points),), np.float32)
        self.render_mode = None
        super().__init__(n_envs, observation_space, action_space)
        self._actions = None
        self._lengths = np.zeros(n_envs, dtype=np.int64)
        self._returns = [0.0] * n_envs                 # Python floats, summed as Monitor sums them
        self._t_start = time.time()

    # ---- VecEnv API ----------------------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        t0 = time.perf_counter()
        for k in range(self.num_envs):
            self._reset_world(k)
        self._reset_seeds()
        self._reset_options()
        obs = self.tasks.observe()
        self.clock.seconds += time.perf_counter() - t0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        t0 = time.perf_counter()
        actions = np.asarray(self._actions)
        obs, rewards, terminated = self.tasks.step(self._to_task(actions) if self._to_task else actions)
        self._lengths += 1
        truncated = self._lengths >= self.max_steps
        dones = terminated | truncated
        infos = [{'TimeLimit.truncated': bool(truncated[k] and not terminated[k])} for k in range(self.num_envs)]
        returns = self._returns
        for k, r in enumerate(rewards.tolist()):
            returns[k] += r
        if dones.any():
            obs = obs.copy()
            for k in np.flatnonzero(dones).tolist():
                infos[k]['episode'] = {'r': round(returns[k], 6), 'l': int(self._lengths[k]),
                                       't': round(time.time() - self._t_start, 6)}
                infos[k]['terminal_observation'] = obs[k].copy()
                self._reset_world(k)
                obs[k] = self.tasks.observe()[k]
        self.clock.seconds += time.perf_counter() - t0
        self.clock.steps += self.num_envs
        return obs, rewards.astype(np.float32), dones, infos

    def _reset_world(self, k: int) -> None:
        seed = self._seeds[k]
        self.tasks.reset_world(k, seeding.np_random(seed)[0] if seed is not None else None)
        self._lengths[k] = 0
        self._returns[k] = 0.0

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self, attr_name) if attr_name == 'render_mode' else getattr(self.tasks, attr_name)
                for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        raise AttributeError(f'TaskVecEnv has no per-env attributes to set ({attr_name!r})')

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        raise AttributeError(f'TaskVecEnv has no per-env methods to call ({method_name!r})')

    def env_is_wrapped(self, wrapper_class, indices=None) -> list:
        return [False for _ in self._get_indices(indices)]
