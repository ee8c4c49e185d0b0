"""PPO evaluation of a body (the paper's fitness): train, then score the trained policy.

A stable-baselines3 PPO controller is trained for one body on one task within a
budget of environment steps; the fitness is the mean return of the trained
policy on ``N_EVAL_EPISODES`` separate evaluation episodes, reset with seeds
derived from the evaluation seed.  Everything runs in this process on the CPU
with one torch thread (one evaluation per core; run more evaluators for more
cores).  Hyper-parameters and where each comes from: ``PPO_KWARGS`` below and
docs/evaluator.md.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from .episodes import Cancelled, SimClock, make_env, rollout, seed32
from .vec_env import TaskVecEnv

# Parallel envs, the worlds of one batch (TaskVecEnv).  EvoGym 1.0 used 4; 16 short rollouts give the same
# 512-step update with policy inference batched over 16 envs, and a batch of 16 worlds steps several times
# faster per world than one (python -m pgde_evaluator.bench_sim --batch 1 16).
N_ENVS = 16
# Tuned on speed_bot/Walker at 50k steps (seeds 0, 1; docs/evaluator.md has the sweep).
PPO_KWARGS = dict(
    learning_rate=1e-3,    # ours: EvoGym's 2.5e-4 learns ~2x slower here with 512-step updates; constant
    n_steps=32,            # per env; x N_ENVS = 512 steps per update as EvoGym 1.0 (4 envs x 128)
    batch_size=128,        # EvoGym 1.0 (4 minibatches of 512); EvoGym 2.0's 4 costs ~30x more updates
    n_epochs=4,            # EvoGym example
    gamma=0.99,            # EvoGym example
    gae_lambda=0.95,       # EvoGym example
    clip_range=0.2,        # ours (sb3 default): EvoGym's 0.1 held back the larger learning rate
    ent_coef=0.01,         # EvoGym example
    vf_coef=0.5,           # EvoGym example
    max_grad_norm=0.5,     # EvoGym example
    # EvoGym example: sb3 MlpPolicy, separate 64-64 tanh actor and critic.  log_std_init -1 (ours; sb3's
    # default 0) starts exploration at std 0.37 of the half-range instead of saturating most actions.
    policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.Tanh, log_std_init=-1.0),
)
# Fitness episodes.  The tasks' physics is deterministic, so with the deterministic
# policy episodes differ only where a task draws from its reset seed (e.g.
# BidirectionalWalker's goals); 2 episodes keep that honest at 2-4 % of the budget.
N_EVAL_EPISODES = 2
# Seeds of the evaluation episodes: seed + EVAL_SEED_OFFSET + i, apart from the training envs' seed + i.
EVAL_SEED_OFFSET = 1_000_003
# Fitness uses the policy's mean action (see docs/evaluator.md for why).
DETERMINISTIC_EVAL = True


class PPOController:
    """The trained policy as a controller of the task's env: obs -> action in the task's action box."""

    def __init__(self, model: PPO, normalizer: VecNormalize, low: np.ndarray, high: np.ndarray,
                 deterministic: bool = DETERMINISTIC_EVAL):
        self.model, self.normalizer, self.low, self.high = model, normalizer, low, high
        self.deterministic = deterministic

    def reset(self):
        pass

    def __call__(self, obs):
        # The policy was trained on normalised observations (frozen running mean/std of training).
        a, _ = self.model.predict(self.normalizer.normalize_obs(obs), deterministic=self.deterministic)
        # The policy acts in [-1, 1] (RescaleAction in training); map back to the task's box.
        return self.low + (np.clip(a, -1.0, 1.0) + 1.0) * 0.5 * (self.high - self.low)


class _Hooks(BaseCallback):
    """Progress after each rollout; cancel checked at every env step."""

    def __init__(self, total, progress, should_cancel):
        super().__init__()
        self.total, self.progress, self.should_cancel = total, progress, should_cancel
        self.cancelled = False

    def _on_step(self) -> bool:
        if self.should_cancel is not None and self.should_cancel():
            self.cancelled = True
            return False
        return True

    def _on_rollout_end(self) -> None:
        if self.progress is not None:
            latest = list(self.model.ep_info_buffer)[-N_ENVS:]  # the latest finished training episodes
            mean = float(np.mean([e['r'] for e in latest])) if latest else float('nan')
            self.progress(min(self.num_timesteps, self.total), self.total, mean)


def training_envs(body, task: str, clock: SimClock) -> VecEnv:
    """The N_ENVS training envs: one batch of worlds.  The policy's Gaussian starts at mean 0: rescaling the task's
    [0.6, 1.6] box to [-1, 1] centres it instead of clipping most early actions to 0.6 (EvoGym acts in the raw
    box)."""
    return TaskVecEnv(body, task, N_ENVS, clock, rescale_actions=True)


def train_and_evaluate(body, task, steps, seed, clock, progress=None, should_cancel=None, make_envs=training_envs):
    """Train PPO for ``steps`` env steps (rounded up to whole rollouts of N_ENVS * n_steps) on
    ``make_envs(body, task, clock)``, then score it.

    Returns (fitness, controller).  Raises Cancelled when ``should_cancel`` says so.
    """
    torch.set_num_threads(1)
    # Observation and reward normalisation as EvoGym 1.0's PPO: Walker's rewards are ~1e-3 per step.
    envs = VecNormalize(make_envs(body, task, clock), gamma=PPO_KWARGS['gamma'])
    model = PPO('MlpPolicy', envs, seed=seed32(seed), device='cpu', verbose=0, **PPO_KWARGS)
    # Without a logger of its own, learn() makes an empty /tmp/SB3-<time> folder: one per evaluation.
    model.set_logger(Logger(folder=None, output_formats=[]))
    hooks = _Hooks(steps, progress, should_cancel)
    model.learn(total_timesteps=steps, callback=hooks)
    envs.close()
    envs.training = False  # freeze the observation statistics for the controller
    if hooks.cancelled:
        raise Cancelled(f'PPO training cancelled after {model.num_timesteps} of {steps} steps')

    env = make_env(body, task, clock)
    controller = PPOController(model, envs, env.action_space.low, env.action_space.high)
    torch.manual_seed(seed32(seed, EVAL_SEED_OFFSET))  # only used by a stochastic policy
    returns = [rollout(env, controller, seed32(seed, EVAL_SEED_OFFSET + i), should_cancel)
               for i in range(N_EVAL_EPISODES)]
    env.close()
    return float(np.mean(returns)), controller
