"""The pretrained DDPM prior: what it is trained on, where its weights live, how they are saved and loaded.

The weights file holds only tensors and plain values (state dict + architecture),
saved with torch.save and loaded with ``torch.load(..., weights_only=True)``, so
loading a file never unpickles code.  The recipe and metrics of the training run
sit beside it as JSON (``prior.json``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional, Union

import numpy as np
import torch

from pgde_core import DEFAULT_SHAPE, sample_random_body

from .diffusion import CosineSchedule
from .model import NoisePredictor

PACKAGE = 'pgde_generator'
WEIGHTS_NAME = 'prior.pt'
RECIPE_NAME = 'prior.json'


@dataclass(frozen=True)
class PriorArch:
    """What is needed to rebuild the prior: diffusion steps T, net size, grid shape."""

    T: int = 50
    channels: int = 48
    blocks: int = 3
    height: int = 5
    width: int = 5

    @property
    def shape(self) -> tuple:
        return (self.height, self.width)


@dataclass
class Prior:
    eps_model: NoisePredictor
    schedule: CosineSchedule
    arch: PriorArch
    path: Optional[Path] = None


def feasible_bodies(n: int, seed: int, shape: tuple = DEFAULT_SHAPE) -> list:
    """The prior's training distribution: ``n`` valid bodies from EvoGym's sampler, seeded."""
    rng = np.random.default_rng(seed)
    return [sample_random_body(rng, shape) for _ in range(n)]


def shipped_weights_dir() -> Path:
    """share/pgde_generator/weights when installed, else the source tree's weights/."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            installed = Path(get_package_share_directory(PACKAGE)) / 'weights'
            if (installed / WEIGHTS_NAME).is_file():
                return installed
        except (PackageNotFoundError, OSError):  # not installed, or no AMENT_PREFIX_PATH at all
            pass
    except ImportError:
        pass
    return Path(__file__).resolve().parent.parent / 'weights'


def build_prior(arch: PriorArch) -> Prior:
    return Prior(NoisePredictor(arch.shape, arch.channels, arch.blocks), CosineSchedule(arch.T), arch)


def save_prior(prior: Prior, path: Union[str, Path]) -> None:
    state = {k: v.detach().clone() for k, v in prior.eps_model.state_dict().items()}
    torch.save({'arch': asdict(prior.arch), 'state_dict': state}, str(path))


def load_prior(path: Union[str, Path, None] = None) -> Prior:
    """Load a prior saved by :func:`save_prior`; ``None`` loads the shipped one."""
    path = Path(path) if path else shipped_weights_dir() / WEIGHTS_NAME
    if not path.is_file():
        raise FileNotFoundError(f'no prior weights at {path}; run `python -m pgde_generator.pretrain`')
    # weights_only=True: tensors and plain containers only; a file carrying code fails here.
    blob = torch.load(str(path), map_location='cpu', weights_only=True)
    if not isinstance(blob, dict) or 'arch' not in blob or 'state_dict' not in blob:
        raise ValueError(f'{path} is not a PGDE prior file (expected keys arch, state_dict)')
    prior = build_prior(PriorArch(**blob['arch']))
    prior.eps_model.load_state_dict(blob['state_dict'])
    prior.eps_model.eval()
    prior.path = path
    return prior

