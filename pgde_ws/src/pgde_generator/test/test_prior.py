import json
import pickle

import numpy as np
import pytest
import torch

from pgde_core import VOXEL_TYPES
from pgde_generator.diffusion import CosineSchedule, decode, encode, sample
from pgde_generator.prior import (RECIPE_NAME, WEIGHTS_NAME, PriorArch, build_prior, load_prior, save_prior,
                                  shipped_weights_dir)


def test_encode_decode_round_trip():
    bodies = [np.array(VOXEL_TYPES * 5, dtype=np.uint8).reshape(5, 5)]
    x = encode(bodies)
    assert x.shape == (1, 1, 5, 5) and x.min() == -1 and x.max() == 1
    assert np.array_equal(decode(x)[0], bodies[0])
    assert np.array_equal(decode(x + 0.2)[0], bodies[0])  # within half a level
    assert decode(torch.tensor([[[[-3.0, 0.24, 0.26, 9.0]]]])).tolist() == [[[0, 2, 3, 4]]]


def test_cosine_schedule():
    s = CosineSchedule(100)
    assert s.abar[0] == 1 and s.betas[0] == 0 and s.abar[-1] < 1e-3
    assert torch.all(s.abar[1:] < s.abar[:-1]) and s.sigma2[1] == 0


def test_sample_from_a_start_begins_at_its_step(tiny_prior):
    x0 = encode([np.full((5, 5), 3, dtype=np.uint8)] * 4)
    draw = lambda start: sample(tiny_prior.eps_model, tiny_prior.schedule, 4, (5, 5),  # noqa: E731
                                torch.Generator().manual_seed(1), start=start)
    kept = lambda t0: (decode(draw((x0, t0))) == 3).mean()  # noqa: E731
    assert kept(1) > 0.9 and kept(tiny_prior.schedule.T) < 0.5  # beta_1's noise keeps nearly every voxel; T's not
    for bad in ((x0[:2], 3), (x0, 0), (x0, tiny_prior.schedule.T + 1)):
        with pytest.raises(ValueError, match='start needs'):
            draw(bad)


def test_save_load_round_trip(tiny_prior, tmp_path):
    save_prior(tiny_prior, tmp_path / 'p.pt')
    loaded = load_prior(tmp_path / 'p.pt')
    assert loaded.arch == tiny_prior.arch
    for a, b in zip(loaded.eps_model.state_dict().values(), tiny_prior.eps_model.state_dict().values()):
        assert torch.equal(a, b)


def test_eps_model_treats_samples_independently_and_sees_the_whole_grid(tmp_path):
    torch.manual_seed(0)
    prior = build_prior(PriorArch(T=10, channels=8, blocks=2))
    save_prior(prior, tmp_path / 'p.pt')
    loaded = load_prior(tmp_path / 'p.pt')
    x, t = torch.randn(4, 1, 5, 5), torch.tensor([1, 4, 7, 10])
    with torch.no_grad():
        out = loaded.eps_model(x, t)
        assert out.shape == x.shape and torch.equal(out, prior.eps_model(x, t))
        # Guidance differentiates each sample's own output: no mixing across the batch.
        assert torch.allclose(out[1:2], loaded.eps_model(x[1:2], t[1:2]), atol=1e-5)
        # ... but the output at one corner depends on the input at the opposite one.
        x2 = x.clone()
        x2[:, :, 0, 0] += 1.0
        assert torch.all((loaded.eps_model(x2, t) - out)[:, :, 4, 4].abs() > 0)
        # and on the diffusion step.
        assert not torch.allclose(out, loaded.eps_model(x, t.flip(0)))


class _Payload:
    """Unpickling this object would run code (create a file)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), 'w'))


def test_loading_a_checkpoint_never_unpickles_code(tmp_path):
    marker = tmp_path / 'code_ran'
    torch.save({'arch': {'T': 10}, 'state_dict': {}, 'x': _Payload(marker)}, str(tmp_path / 'evil.pt'))
    with pytest.raises(pickle.UnpicklingError):
        load_prior(tmp_path / 'evil.pt')
    assert not marker.exists()


def test_not_a_prior_file(tmp_path):
    torch.save({'weights': torch.zeros(2)}, str(tmp_path / 'other.pt'))
    with pytest.raises(ValueError, match='not a PGDE prior'):
        load_prior(tmp_path / 'other.pt')
    with pytest.raises(FileNotFoundError):
        load_prior(tmp_path / 'missing.pt')


def test_shipped_prior_is_small_and_documented():
    folder = shipped_weights_dir()
    assert (folder / WEIGHTS_NAME).stat().st_size < 2_000_000
    recipe = json.loads((folder / RECIPE_NAME).read_text())
    for key in ('arch', 'data', 'training', 'metrics'):
        assert key in recipe
    assert recipe['training']['steps'] > 0 and recipe['data']['size'] > 0
    prior = load_prior()
    assert prior.arch.shape == (5, 5) and prior.schedule.T == recipe['arch']['T']
