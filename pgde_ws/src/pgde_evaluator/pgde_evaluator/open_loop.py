"""Cheap evaluation mode ``'open_loop'``: a periodic open-loop gait fitted by a few dozen rollouts.

Every actuator i (row-major order, as the tasks order actions) follows one sine wave

    a_i(t) = A_MID + A_AMP * sin(2 pi t / T + phi_i),   phi_i = kappa * col_i + nu * row_i + psi * [i vertical]

so a gait is four numbers theta = (T, kappa, nu, psi): the period in env steps,
a travelling wave along the columns and rows, and a phase between vertical and
horizontal actuators.  theta is fitted by the cross-entropy method (CEM) whose
candidates are screened on short rollouts: each generation draws 16 gaits from the
search distribution, runs them on the first quarter of an episode, and runs the best
4 of them on whole episodes; the best 3 of those set the next distribution.  A
generation costs as many env steps as 8 whole episodes, so it looks at twice as many
gaits as CEM on whole episodes did.  The fitness is the return of the best gait on a
separate evaluation episode.  No observation is used, so this ranks bodies by how
well they can move with a simple rhythm - a real but weaker evaluation than PPO's,
meant for tests and quick runs, never the paper's.

Why the screening (docs/bench.md, "How repeatable one open-loop evaluation is"): at
the same 12,000 steps, against the best gait that any fit (a 48,000-step one
included) found for each body, the screened CEM came 0.96 below it on 24 bodies that
evolution found on Pusher-v0, where CEM on whole episodes came 1.62 below, and ranked
them as that best at rho 0.69 (0.51); on random bodies it came 0.47-0.53 below
(0.68-0.70), ranked them as it at 0.82-0.83 (0.79-0.80), and two evaluator seeds
agreed at rho 0.76-0.87 (0.55-0.58).  Random gaits halved onto whole episodes
(successive halving) ranked random bodies better still but evolved ones worse than
CEM: a good body's good gaits are a small region, found by following the
distribution, not by drawing more at random.
"""

from __future__ import annotations

import math

import numpy as np

from pgde_core import ACTUATORS, V_ACT

from .episodes import make_env, rollout, seed32
from .sim import libm

A_MID, A_AMP = 1.1, 0.5           # the whole action box [0.6, 1.6]
T_MIN, T_MAX = 6.0, 120.0         # gait period range in env steps (0.018-0.36 s of EvoGym time), log-uniform
SCREEN, SCREEN_SHARE = 16, 0.25   # gaits drawn per generation, and the share of an episode each is screened on
WHOLE = 4                         # the best screened gaits of a generation run on whole episodes
N_ELITE = 3                       # whole-episode gaits that set the next generation's distribution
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
        a = A_MID + A_AMP * libm(math.sin, 2 * np.pi * self.t / self.period + self.phase)
        self.t += 1
        return a.astype(np.float32)


def fit_and_evaluate(body, task, steps, seed, clock, progress=None, should_cancel=None):
    """Fit a gait with screened CEM in ``steps`` env steps, then score it.  Generations go on until the
    budget is spent; the last is cut short there, but every generation runs at least one whole episode
    (so the fit may overrun the budget by up to a quarter episode's screening and one whole episode).

    Returns (fitness, controller).  Raises Cancelled when ``should_cancel`` says so.
    """
    rng = np.random.default_rng(seed32(seed))
    env = make_env(body, task, clock)
    episode = env.spec.max_episode_steps
    screen_steps = max(1, round(SCREEN_SHARE * episode))
    fit_seed = seed32(seed, FIT_SEED_OFFSET)
    mu, sigma = np.full(4, 0.5), np.full(4, SIGMA_0)
    best_z, best_return, reported = mu, -np.inf, 0

    def report(returns):
        nonlocal reported
        done = min(clock.steps, steps)
        if progress is not None and done > reported:
            progress(done, steps, float(np.mean(returns)))
            reported = done

    while clock.steps < steps:
        zs = np.clip(mu + sigma * rng.standard_normal((SCREEN, 4)), 0.0, 1.0)
        screened = []
        for z in zs:
            if clock.steps >= steps:
                break
            screened.append(rollout(env, PeriodicGait(body, z), fit_seed, should_cancel, screen_steps))
            report(screened)
        finalists = zs[np.argsort(-np.array(screened), kind='stable')[:WHOLE]]
        returns = []
        for z in finalists:
            if returns and clock.steps >= steps:
                break
            returns.append(rollout(env, PeriodicGait(body, z), fit_seed, should_cancel))
            if returns[-1] > best_return:
                best_z, best_return = z, returns[-1]
            report(returns)
        elite = finalists[np.argsort(-np.array(returns), kind='stable')[:N_ELITE]]
        mu, sigma = elite.mean(axis=0), np.maximum(elite.std(axis=0), SIGMA_MIN)
    controller = PeriodicGait(body, best_z)
    fitness = rollout(env, controller, seed32(seed, EVAL_SEED_OFFSET), should_cancel)
    env.close()
    return fitness, controller
