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
import time

import numpy as np
from gymnasium.utils import seeding

from pgde_core import ACTUATORS, V_ACT

from .episodes import Cancelled, make_env, rollout, seed32
from .sim import libm
from .tasks import task_class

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


def fit_and_evaluate(body, task, steps, seed, clock, progress=None, should_cancel=None, max_batch=None):
    """Fit a gait with screened CEM in ``steps`` env steps, then score it.  Generations go on until the
    budget is spent; the last is cut short there, but every generation runs at least one whole episode
    (so the fit may overrun the budget by up to a quarter episode's screening and one whole episode).
    A generation's screening rollouts run as one batch of worlds, and so do its whole episodes
    (:func:`batch_returns`); the gaits run are those that one rollout after the other within the budget
    would run, so the fit does not depend on the batching.  ``max_batch`` caps a batch's worlds (1: one rollout
    after the other, as a baseline for ``bench_open_loop``).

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

    def within_budget(zs, max_steps, first_always):
        """The returns of the gaits ``zs`` that rollouts one after the other would run before the budget is
        spent (all of them while it lasts; the first always if ``first_always``), in batches of those sure to."""
        returns = []
        while len(returns) < len(zs) and (clock.steps < steps or (first_always and not returns)):
            sure = max(1, math.ceil((steps - clock.steps) / max_steps))   # each uses max_steps at most
            sure = sure if max_batch is None else min(sure, max_batch)
            chunk = zs[len(returns):len(returns) + sure]
            returns += batch_returns(body, task, chunk, fit_seed, clock, should_cancel, max_steps)
            report(returns)
        return returns

    while clock.steps < steps:
        zs = np.clip(mu + sigma * rng.standard_normal((SCREEN, 4)), 0.0, 1.0)
        screened = within_budget(zs, screen_steps, first_always=False)
        finalists = zs[np.argsort(-np.array(screened), kind='stable')[:WHOLE]]
        returns = within_budget(finalists, episode, first_always=True)
        for z, r in zip(finalists, returns):
            if r > best_return:
                best_z, best_return = z, r
        elite = finalists[np.argsort(-np.array(returns), kind='stable')[:N_ELITE]]
        mu, sigma = elite.mean(axis=0), np.maximum(elite.std(axis=0), SIGMA_MIN)
    controller = PeriodicGait(body, best_z)
    fitness = rollout(env, controller, seed32(seed, EVAL_SEED_OFFSET), should_cancel)
    env.close()
    return fitness, controller


def batch_returns(body, task, zs, seed, clock, should_cancel=None, max_steps=None) -> list:
    """The return of each gait of ``zs`` on one episode (its first ``max_steps`` steps at most) of ``task`` reset
    with ``seed``, all gaits as the worlds of one batch: each world's return is what :func:`episodes.rollout` of that
    gait alone gives.  A world whose episode ended is stepped on with the others until all have, its steps not
    counted (``clock`` gets the steps and time of the episodes)."""
    t0 = time.perf_counter()
    cls = task_class(task)
    limit = cls.max_steps if max_steps is None else min(max_steps, cls.max_steps)
    tasks = cls(body, len(zs), np_random=[seeding.np_random(seed)[0] for _ in zs])
    gaits = [PeriodicGait(body, z) for z in zs]
    totals, running, used = [0.0] * len(zs), np.ones(len(zs), dtype=bool), 0
    for _ in range(limit):
        if should_cancel is not None and should_cancel():
            raise Cancelled('evaluation cancelled')
        _, rewards, terminated = tasks.step(np.stack([gait(None) for gait in gaits]))
        used += int(running.sum())
        for k in np.flatnonzero(running).tolist():
            totals[k] += float(rewards[k])
        running &= ~terminated
        if not running.any():
            break
    clock.steps += used
    clock.seconds += time.perf_counter() - t0
    return totals
