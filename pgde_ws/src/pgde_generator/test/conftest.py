import sys
from pathlib import Path

import pytest

# Run from the source tree without an install: this package and pgde_core.
_SRC = Path(__file__).resolve().parents[2]
for pkg in ('pgde_generator', 'pgde_core'):
    if str(_SRC / pkg) not in sys.path:
        sys.path.insert(0, str(_SRC / pkg))

import torch  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture(scope='session')
def tiny_prior():
    """An untrained small prior: enough for tests of plumbing, fast to build."""
    from pgde_generator.prior import PriorArch, build_prior
    torch.manual_seed(0)
    prior = build_prior(PriorArch(T=20, channels=8, blocks=1))
    prior.eps_model.eval()
    return prior
