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


class TransformerBlock(nn.Module):
    """Pre-norm self-attention + MLP over the grid tokens, modulated by the step (adaLN).

    The step embedding sets a per-channel scale and shift of each layer norm and a
    gate of each residual branch; the gates start at zero, so a fresh block is the
    identity (DiT's adaLN-Zero, Peebles & Xie 2023).
    """

    def __init__(self, dim: int, heads: int, mlp_ratio: int):
        super().__init__()
        self.heads = heads
        self.scale = (dim // heads) ** -0.5
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=False)
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)
        self.norm2 = nn.LayerNorm(dim, elementwise_affine=False)
        self.mlp = nn.Sequential(nn.Linear(dim, mlp_ratio * dim), nn.SiLU(), nn.Linear(mlp_ratio * dim, dim))
        self.mod = nn.Linear(dim, 6 * dim)
        nn.init.zeros_(self.mod.weight)
        nn.init.zeros_(self.mod.bias)

    def forward(self, h: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        n, tokens, dim = h.shape
        shift1, scale1, gate1, shift2, scale2, gate2 = self.mod(F.silu(emb))[:, None].chunk(6, dim=2)
        z = self.norm1(h) * (1 + scale1) + shift1
        q, k, v = self.qkv(z).view(n, tokens, 3, self.heads, dim // self.heads).permute(2, 0, 3, 1, 4)
        attn = torch.softmax(q @ k.transpose(-2, -1) * self.scale, dim=-1)
        a = (attn @ v).transpose(1, 2).reshape(n, tokens, dim)
        h = h + gate1 * self.proj(a)
        z = self.norm2(h) * (1 + scale2) + shift2
        return h + gate2 * self.mlp(z)


class TransformerNoisePredictor(nn.Module):
    """eps_theta(x_t, t) as a transformer over the H*W grid tokens.

    A 3x3 conv stem gives each token its neighbourhood, a learned position
    embedding says where it is, then ``blocks`` step-modulated self-attention
    blocks let every voxel attend to every other (content-dependent global mixing:
    whether a voxel joins the main piece depends on the whole grid).
    """

    def __init__(self, shape: tuple = (5, 5), channels: int = 64, blocks: int = 3, heads: int = 4,
                 mlp_ratio: int = 2):
        super().__init__()
        self.channels = channels
        self.stem = nn.Conv2d(1, channels, 3, padding=1)
        self.pos = nn.Parameter(0.02 * torch.randn(1, shape[0] * shape[1], channels))
        self.embed = nn.Sequential(nn.Linear(channels, channels), nn.SiLU(), nn.Linear(channels, channels))
        self.blocks = nn.ModuleList(TransformerBlock(channels, heads, mlp_ratio) for _ in range(blocks))
        self.norm = nn.LayerNorm(channels, elementwise_affine=False)
        self.mod = nn.Linear(channels, 2 * channels)
        self.out = nn.Linear(channels, 1)
        nn.init.zeros_(self.mod.weight)
        nn.init.zeros_(self.mod.bias)

    def forward(self, x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        emb = self.embed(step_embedding(t, self.channels))
        h = self.stem(x).flatten(2).transpose(1, 2) + self.pos
        for block in self.blocks:
            h = block(h, emb)
        shift, scale = self.mod(F.silu(emb))[:, None].chunk(2, dim=2)
        h = self.norm(h) * (1 + scale) + shift
        return self.out(h).transpose(1, 2).view_as(x)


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
