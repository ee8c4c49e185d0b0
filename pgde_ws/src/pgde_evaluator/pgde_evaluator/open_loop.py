"""Cheap evaluation mode ``'open_loop'``: a periodic open-loop gait fitted by a few dozen rollouts.

Every actuator i (row-major order, as the tasks order actions) follows one sine wave

    a_i(t) = A_MID + A_AMP * sin(2 pi t / T + phi_i),   phi_i = kappa * col_i + nu * row_i + psi * [i vertical]

so a gait is four numbers theta = (T, kappa, nu, psi): the period in env steps,
a travelling wave along the columns and rows, and a phase between vertical and
horizontal actuators.  theta is fitted by the cross-entropy method (CEM) on full
episodes until the step budget is spent; the fitness is the return of the best
gait on a separate evaluation episode.  No observation is used, so this ranks
bodies by how well they can move with a simple rhythm - a real but weaker
evaluation than PPO's, meant for tests and quick runs, never the paper's.
"""

from __future__ import annotations

import numpy as np

from pgde_core import ACTUATORS, V_ACT

from .episodes import make_env, rollout, seed32

A_MID, A_AMP = 1.1, 0.5           # the whole action box [0.6, 1.6]
T_MIN, T_MAX = 6.0, 120.0         # gait period range in env steps (0.018-0.36 s of EvoGym time), log-uniform
POP = 8                           # CEM candidates per generation
N_ELITE = 3                       # CEM elites per generation
SIGMA_0, SIGMA_MIN = 0.3, 0.05    # CEM spread in the unit cube of theta: initial, floor
FIT_SEED_OFFSET = 17              # every fitting rollout resets with seed + FIT_SEED_OFFSET (common random numbers)
EVAL_SEED_OFFSET = 1_000_003      # the evaluation episode resets with seed + EVAL_SEED_OFFSET


class PeriodicGait:
    """Open-loop controller: a_i(t) as in the module docstring; ignores observations."""

    def __init__(self, body: np.ndarray, z: np.ndarray):
        rows, cols = np.nonzero(np.isin(body, ACTUATORS))  # row-major, the tasks' actuator order
        vertical = body[rows, cols] == V_ACT
        self.period = T_MIN * (T_MAX / T_MIN) ** z[0]
        kappa, nu, psi = 2 * np.pi * (z[1] - 0.5), 2 * np.pi * (z[2] - 0.5), 2 * np.pi * z[3]
        self.phase = kappa * cols + nu * rows + psi * vertical
        self.t = 0

    def reset(self):
        self.t = 0

    def __call__(self, obs):
        a = A_MID + A_AMP * np.sin(2 * np.pi * self.t / self.period + self.phase)
        self.t += 1
        return a.astype(np.float32)


def fit_and_evaluate(body, task, steps, seed, clock, progress=None, should_cancel=None):
    """Fit a gait with CEM in ``steps`` env steps (whole episodes; the last may overrun), then score it.

    Returns (fitness, controller).  Raises Cancelled when ``should_cancel`` says so.
    """
    rng = np.random.default_rng(seed32(seed))
    env = make_env(body, task, clock)
    mu, sigma = np.full(4, 0.5), np.full(4, SIGMA_0)
    best_z, best_return = mu, -np.inf
    while clock.steps < steps:
        zs = np.clip(mu + sigma * rng.standard_normal((POP, 4)), 0.0, 1.0)
        returns = []
        for z in zs:
            if clock.steps >= steps:
                break
            returns.append(rollout(env, PeriodicGait(body, z), seed32(seed, FIT_SEED_OFFSET), should_cancel))
            if returns[-1] > best_return:
                best_z, best_return = z, returns[-1]
            if progress is not None:
                progress(min(clock.steps, steps), steps, float(np.mean(returns)))
        elite = zs[np.argsort(returns)[::-1][:N_ELITE]]
        mu, sigma = elite.mean(axis=0), np.maximum(elite.std(axis=0), SIGMA_MIN)
    controller = PeriodicGait(body, best_z)
    fitness = rollout(env, controller, seed32(seed, EVAL_SEED_OFFSET), should_cancel)
    env.close()
    return fitness, controller
