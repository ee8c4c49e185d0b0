"""The two networks of PGDE, sharing one small time-conditioned conv trunk.

* :class:`NoisePredictor` eps_theta(x_t, t): the DDPM prior (noise prediction).
* :class:`PreferenceRegressor` s_phi(x_t, t) -> [0, 1] (eq. 2).

Bodies are 5x5, so the trunk is a residual conv net at full resolution (a
U-Net's down-sampling has nothing to gain on 5x5): a 3x3 input conv, then
``blocks`` residual blocks of two 3x3 convs with the diffusion step added after
the first and a linear mixing over all grid positions between them.  No batch or
group norm: each sample's output (and so its guidance gradient) depends on that
sample only.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

# Period of the slowest sinusoid of the step embedding; steps are integers 0..T.
MAX_PERIOD = 1000.0


def step_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of integer diffusion steps ``t`` (shape (N,)) -> (N, dim)."""
    half = dim // 2
    freqs = torch.exp(-math.log(MAX_PERIOD) * torch.arange(half, dtype=torch.float32) / half)
    angles = t.float()[:, None] * freqs[None]
    return torch.cat([angles.sin(), angles.cos()], dim=1)


class ResBlock(nn.Module):
    """conv -> + step embedding -> + spatial mixing -> conv, with a skip connection.

    The spatial mixing is one linear map over the H*W positions, shared by all
    channels (an MLP-Mixer token-mixing layer): it lets every block see the whole
    grid at once, which the validity rule (one connected piece) needs.
    """

    def __init__(self, channels: int, shape: tuple):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1)
        self.step = nn.Linear(channels, channels)
        self.mix = nn.Linear(shape[0] * shape[1], shape[0] * shape[1])

    def forward(self, h: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        z = self.conv1(F.silu(h)) + self.step(emb)[:, :, None, None]
        z = z + self.mix(F.silu(z).flatten(2)).view_as(z)
        return h + self.conv2(F.silu(z))


class TimeConvTrunk(nn.Module):
    """x (N, 1, H, W), t (N,) -> features (N, channels, H, W)."""

    def __init__(self, channels: int, blocks: int, shape: tuple):
        super().__init__()
        self.channels = channels
        self.inp = nn.Conv2d(1, channels, 3, padding=1)
        self.embed = nn.Sequential(nn.Linear(channels, channels), nn.SiLU(), nn.Linear(channels, channels))
        self.blocks = nn.ModuleList(ResBlock(channels, shape) for _ in range(blocks))

    def forward(self, x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        emb = self.embed(step_embedding(t, self.channels))
        h = self.inp(x)
        for block in self.blocks:
            h = block(h, emb)
        return F.silu(h)


class NoisePredictor(nn.Module):
    """eps_theta(x_t, t): predicts the noise that eq. 3 added to x_0."""

    def __init__(self, shape: tuple = (5, 5), channels: int = 48, blocks: int = 3):
        super().__init__()
        self.trunk = TimeConvTrunk(channels, blocks, shape)
        self.out = nn.Conv2d(channels, 1, 3, padding=1)

    def forward(self, x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return self.out(self.trunk(x, t))


class PreferenceRegressor(nn.Module):
    """s_phi(x_t, t) -> [0, 1] (eq. 2).

    The head flattens a 1x1-reduced feature map rather than pooling it, so the
    score can depend on where voxels are (shape preferences), not only on counts.
    """

    REDUCED = 4  # channels kept before flattening

    def __init__(self, shape: tuple = (5, 5), channels: int = 32, blocks: int = 2):
        super().__init__()
        self.trunk = TimeConvTrunk(channels, blocks, shape)
        self.reduce = nn.Conv2d(channels, self.REDUCED, 1)
        self.head = nn.Linear(self.REDUCED * shape[0] * shape[1], 1)

    def forward(self, x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        h = F.silu(self.reduce(self.trunk(x, t)))
        return torch.sigmoid(self.head(h.flatten(1))).squeeze(1)
