"""Preference targets and the online training of s_phi, eq. 1-4 of the paper.

    y_i   = rank(f_i) / (K - 1)                                        (1)
    s_phi(x_t, t) -> [0, 1]                                            (2)  (model.PreferenceRegressor)
    x_t   = sqrt(abar_t) x_0 + sqrt(1 - abar_t) eps                    (3)  (diffusion.CosineSchedule.q_sample)
    L     = E_{(x_0, y), t} || s_phi(x_t, t) - y ||^2                  (4)

Ties: tied fitness values share the mean of the ranks they span (fractional
ranking), so equal bodies get equal targets and the targets still average 0.5.
K = 1: there is nothing to compare, the single target is 0.5.
Binary labels (CDMEO): the ceil(q K) best bodies get 1, the rest 0; a body tied
with the last of those gets 1 too.
"""

from __future__ import annotations

import math

import numpy as np
import torch

LABEL_MODES = ('soft', 'binary')


def soft_targets(fitness) -> np.ndarray:
    """Eq. 1 with fractional ranks for ties; [0.5] for K = 1."""
    f = np.asarray(fitness, dtype=float)
    K = f.size
    if K == 1:
        return np.array([0.5])
    order = np.argsort(f, kind='stable')
    ranks = np.empty(K)
    ranks[order] = np.arange(K, dtype=float)
    for value in np.unique(f):  # ties share their mean rank
        tied = f == value
        ranks[tied] = ranks[tied].mean()
    return ranks / (K - 1)


def binary_targets(fitness, top_fraction: float) -> np.ndarray:
    """CDMEO labels: 1 for the top ceil(top_fraction * K) bodies (and ties with the last), else 0."""
    if not 0.0 < top_fraction <= 1.0:
        raise ValueError(f'binary_top_fraction must be in (0, 1], got {top_fraction}')
    f = np.asarray(fitness, dtype=float)
    n_top = max(1, math.ceil(top_fraction * f.size))
    threshold = np.sort(f)[::-1][n_top - 1]
    return (f >= threshold).astype(float)


def preference_targets(fitness, label_mode: str, top_fraction: float) -> np.ndarray:
    if label_mode == 'soft':
        return soft_targets(fitness)
    if label_mode == 'binary':
        return binary_targets(fitness, top_fraction)
    raise ValueError(f"unknown label_mode {label_mode!r}; use one of {', '.join(LABEL_MODES)}")


def soft_loss(regressor, schedule, x0: torch.Tensor, y: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Eq. 4 on one draw of t ~ U{0..T} and eps per row, the inputs corrupted by eq. 3."""
    t = torch.randint(0, schedule.T + 1, (x0.shape[0],), generator=generator)
    eps = torch.randn(x0.shape, generator=generator)
    return torch.mean((regressor(schedule.q_sample(x0, t, eps), t) - y) ** 2)


def train_regressor(regressor, schedule, x0: torch.Tensor, y: np.ndarray, generator: torch.Generator,
                    steps: int, lr: float, min_batch: int, eval_draws: int) -> float:
    """Fit s_phi to (x0, y) by eq. 4 for ``steps`` Adam steps; returns eq. 4 on the batch after training.

    Each step uses the whole batch, repeated to at least ``min_batch`` rows so that
    every body is seen under several noise levels.  The optimiser is fresh for each
    batch: the parameters carry over between generations, its moments do not, so a
    snapshot of the parameters is all the state there is.  The returned loss is eq. 4
    averaged over ``eval_draws`` fresh draws of (t, eps) per body.
    """
    y_t = torch.as_tensor(y, dtype=torch.float32)
    reps = max(1, math.ceil(min_batch / x0.shape[0]))
    xb, yb = x0.repeat(reps, 1, 1, 1), y_t.repeat(reps)
    opt = torch.optim.Adam(regressor.parameters(), lr=lr)
    regressor.train()
    for _ in range(steps):
        loss = soft_loss(regressor, schedule, xb, yb, generator)
        opt.zero_grad()
        loss.backward()
        opt.step()
    regressor.eval()
    with torch.no_grad():
        return soft_loss(regressor, schedule, x0.repeat(eval_draws, 1, 1, 1), y_t.repeat(eval_draws),
                         generator).item()
