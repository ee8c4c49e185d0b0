"""Confidence-aware guidance, eq. 5-8 of the paper, all in this module.

    g_t        = grad_{x_t} s_phi(x_t, t)                          (5)
    conf(x_t,t)= 1 - H(s_phi(x_t, t)) / log 2                      (6)
    H(p)       = -p log p - (1 - p) log(1 - p)                     (7)
    lambda_t   = lambda * max(rho, conf(x_t, t))                   (8)

s is clipped to [eps, 1 - eps] before the entropy.  Guidance acts only at
reverse steps t <= t_thresh.  The guided mean of a reverse step is
mu + beta_t * lambda_t * g_t: classifier guidance (Dhariwal & Nichol 2021,
mu + s Sigma grad) with the step's beta_t as Sigma, so the push shrinks with the
noise level as the body settles.  conf and lambda_t are per sample.
"""

from __future__ import annotations

import math
from typing import List, Optional, Tuple

import torch


def binary_entropy(p: torch.Tensor) -> torch.Tensor:
    """Eq. 7 (natural log)."""
    return -p * torch.log(p) - (1 - p) * torch.log(1 - p)


def confidence(s: torch.Tensor, eps: float) -> torch.Tensor:
    """Eq. 6 with s clipped to [eps, 1 - eps]: 0 at s = 0.5, 1 - H(eps)/log 2 at the clipped ends."""
    s = s.clamp(eps, 1 - eps)
    return 1 - binary_entropy(s) / math.log(2)


def guidance_strength(conf: torch.Tensor, lam: float, rho: float, use_confidence: bool) -> torch.Tensor:
    """Eq. 8; with use_confidence off, lambda_t = lambda (the 'PGDE w/o Conf.' ablation and CDMEO)."""
    if not use_confidence:
        return torch.full_like(conf, lam)
    return lam * torch.clamp(conf, min=rho)


class ConfidenceGuide:
    """The guide passed to :func:`pgde_generator.diffusion.sample`.

    ``apply=False`` still evaluates s_phi and conf at the steps t <= t_thresh (for
    the reported mean confidence) but shifts nothing, so the samples are exactly
    the plain prior's.  ``trace`` records (t, mean conf, mean lambda_t) of every
    step at which the guide acted.
    """

    def __init__(self, regressor, betas: torch.Tensor, lam: float, rho: float, t_thresh: int, eps: float,
                 use_confidence: bool = True, apply: bool = True):
        self.regressor = regressor
        self.betas = betas
        self.lam, self.rho, self.t_thresh, self.eps = lam, rho, int(t_thresh), eps
        self.use_confidence, self.apply = use_confidence, apply
        self.trace: List[Tuple[int, float, float]] = []

    def __call__(self, x_t: torch.Tensor, t: int) -> Optional[torch.Tensor]:
        if t > self.t_thresh:
            return None
        steps = torch.full((x_t.shape[0],), t, dtype=torch.long)
        if not self.apply:
            with torch.no_grad():
                conf = confidence(self.regressor(x_t, steps), self.eps)
            self.trace.append((t, conf.mean().item(), 0.0))
            return None
        x = x_t.detach().requires_grad_(True)
        s = self.regressor(x, steps)
        (g_t,) = torch.autograd.grad(s.sum(), x)                                        # eq. 5
        conf = confidence(s.detach(), self.eps)                                         # eq. 6-7
        lam_t = guidance_strength(conf, self.lam, self.rho, self.use_confidence)        # eq. 8
        self.trace.append((t, conf.mean().item(), lam_t.mean().item()))
        return self.betas[t] * lam_t[:, None, None, None] * g_t

    @property
    def mean_confidence(self) -> float:
        return float(sum(c for _, c, _ in self.trace) / len(self.trace)) if self.trace else float('nan')
