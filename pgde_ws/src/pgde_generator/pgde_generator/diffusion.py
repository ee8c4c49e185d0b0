"""DDPM over bodies: the paper's representation, the noise schedule, eq. 3, and reverse sampling.

Representation (paper, eq. 2): one channel H x W; voxel type k in 0..4 maps to the
evenly spaced level x = 2k/4 - 1, i.e. empty -1, rigid -0.5, soft 0, h_act 0.5,
v_act 1.  Decoding rounds to the nearest level.

Steps are numbered as in the paper: t = 0 is the clean body x_0 (abar_0 = 1) and
t = 1..T are the noising steps; reverse sampling starts from x_T ~ N(0, I).

Schedule: the cosine schedule of Nichol & Dhariwal (2021), abar_t =
f(t)/f(0) with f(t) = cos^2(((t/T + s)/(1 + s)) pi/2), s = 0.008, betas clipped to
0.999.  It keeps a useful signal at every step with a small T, which is what
makes 64 guided samples cost well under a second on one core.  The reverse step
uses the posterior variance sigma_t^2 = beta_t (1 - abar_{t-1}) / (1 - abar_t).
"""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

import numpy as np
import torch

from pgde_core import NUM_TYPES

COSINE_S = 0.008
MAX_BETA = 0.999


def encode(bodies: Sequence[np.ndarray]) -> torch.Tensor:
    """Bodies (uint8 grids) -> x_0 of shape (N, 1, H, W), levels in [-1, 1]."""
    grids = np.stack([np.asarray(b, dtype=np.float32) for b in bodies])
    return torch.from_numpy(2.0 * grids / (NUM_TYPES - 1) - 1.0)[:, None]


def decode(x: torch.Tensor) -> np.ndarray:
    """Continuous samples (N, 1, H, W) -> voxel types (N, H, W) uint8, nearest level."""
    levels = torch.round((x[:, 0].detach() + 1.0) * (NUM_TYPES - 1) / 2.0)
    return levels.clamp(0, NUM_TYPES - 1).to(torch.uint8).numpy()


class CosineSchedule:
    """betas, alphas, abar indexed by step t = 0..T (index 0 is the clean data)."""

    def __init__(self, T: int):
        self.T = int(T)
        steps = torch.arange(self.T + 1, dtype=torch.float64)
        f = torch.cos((steps / self.T + COSINE_S) / (1 + COSINE_S) * math.pi / 2) ** 2
        abar = f / f[0]
        betas = torch.zeros(self.T + 1, dtype=torch.float64)
        betas[1:] = (1 - abar[1:] / abar[:-1]).clamp(max=MAX_BETA)
        self.betas = betas.float()
        self.alphas = (1 - betas).float()
        self.abar = torch.cumprod(1 - betas, 0).float()
        post_var = torch.zeros(self.T + 1, dtype=torch.float64)
        post_var[1:] = betas[1:] * (1 - self.abar[:-1].double()) / (1 - self.abar[1:].double())
        self.sigma2 = post_var.float()

    def q_sample(self, x0: torch.Tensor, t: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Eq. 3: x_t = sqrt(abar_t) x_0 + sqrt(1 - abar_t) eps, with t of shape (N,)."""
        abar = self.abar[t][:, None, None, None]
        return abar.sqrt() * x0 + (1 - abar).sqrt() * eps


def prior_loss(eps_model, schedule: CosineSchedule, x0: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """DDPM 'simple' loss: || eps - eps_theta(x_t, t) ||^2 with t ~ U{1..T}."""
    t = torch.randint(1, schedule.T + 1, (x0.shape[0],), generator=generator)
    eps = torch.randn(x0.shape, generator=generator)
    return torch.mean((eps_model(schedule.q_sample(x0, t, eps), t) - eps) ** 2)


# A guide maps (x_t, t) to a mean shift (same shape as x_t) for this reverse step,
# or None when it does not act at step t.  See guidance.ConfidenceGuide (eq. 5-8).
Guide = Callable[[torch.Tensor, int], Optional[torch.Tensor]]


def sample(eps_model, schedule: CosineSchedule, n: int, shape: tuple, generator: torch.Generator,
           guide: Optional[Guide] = None, start: Optional[tuple] = None) -> torch.Tensor:
    """Ancestral DDPM sampling x_T -> x_0; returns continuous x_0 of shape (n, 1, H, W).

    Step t: mu = (x_t - beta_t / sqrt(1 - abar_t) * eps_theta(x_t, t)) / sqrt(alpha_t),
    plus the guide's shift, then x_{t-1} = mu + sigma_t z (z = 0 at t = 1).

    ``start=(x0, t0)`` begins at step t0 instead of T, from x_t0 = q_sample(x0, t0, eps) (eq. 3): the
    bodies x0 (n, 1, H, W) noised part of the way and denoised back, as in SDEdit (Meng et al. 2022),
    so that the samples stay near x0 the less the smaller t0 is.
    """
    if start is None:
        t_first = schedule.T
        x = torch.randn((n, 1) + tuple(shape), generator=generator)
    else:
        x0, t_first = start
        if not 1 <= t_first <= schedule.T or tuple(x0.shape) != (n, 1) + tuple(shape):
            raise ValueError(f'start needs x0 of shape {(n, 1) + tuple(shape)} and 1 <= t0 <= {schedule.T}, '
                             f'got {tuple(x0.shape)} and {t_first}')
        x = schedule.q_sample(x0, torch.full((n,), t_first, dtype=torch.long),
                              torch.randn(x0.shape, generator=generator))
    for t in range(t_first, 0, -1):
        steps = torch.full((n,), t, dtype=torch.long)
        with torch.no_grad():
            eps = eps_model(x, steps)
        beta, alpha, abar = schedule.betas[t], schedule.alphas[t], schedule.abar[t]
        mean = (x - beta / (1 - abar).sqrt() * eps) / alpha.sqrt()
        if guide is not None:
            shift = guide(x, t)
            if shift is not None:
                mean = mean + shift
        noise = torch.randn(x.shape, generator=generator) if t > 1 else torch.zeros_like(x)
        x = mean + schedule.sigma2[t].sqrt() * noise
    return x
