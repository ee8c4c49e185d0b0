import numpy as np
import pytest
import torch

from pgde_generator.diffusion import CosineSchedule, encode
from pgde_generator.model import PreferenceRegressor
from pgde_generator.preference import binary_targets, preference_targets, soft_targets, train_regressor
from pgde_core import sample_random_body


def test_soft_targets_are_ranks_over_k_minus_1():
    assert soft_targets([3.0, -1.0, 10.0, 0.5]).tolist() == pytest.approx([2 / 3, 0.0, 1.0, 1 / 3])


def test_soft_targets_ignore_reward_scale():
    f = np.array([0.1, 5.0, -2.0, 0.3, 7.0])
    assert np.allclose(soft_targets(f), soft_targets(100 * f - 3))


def test_soft_targets_ties_share_mean_rank():
    y = soft_targets([1.0, 2.0, 2.0, 3.0])
    assert y.tolist() == pytest.approx([0.0, 0.5, 0.5, 1.0])
    assert soft_targets([4.0, 4.0, 4.0]).tolist() == pytest.approx([0.5, 0.5, 0.5])


def test_soft_targets_k1_and_k2():
    assert soft_targets([7.0]).tolist() == [0.5]
    assert soft_targets([2.0, 1.0]).tolist() == [1.0, 0.0]
    assert soft_targets([1.0, 1.0]).tolist() == [0.5, 0.5]


def test_binary_targets_top_fraction_and_ties():
    f = [5.0, 1.0, 3.0, 4.0, 2.0]
    assert binary_targets(f, 0.4).tolist() == [1, 0, 0, 1, 0]
    assert binary_targets(f, 0.5).tolist() == [1, 0, 1, 1, 0]  # ceil(2.5) = 3
    assert binary_targets([1.0, 2.0, 2.0, 0.0], 0.25).tolist() == [0, 1, 1, 0]  # tie with the last one in
    assert binary_targets([3.0], 0.5).tolist() == [1]
    with pytest.raises(ValueError):
        binary_targets(f, 0.0)


def test_unknown_label_mode():
    with pytest.raises(ValueError, match='label_mode'):
        preference_targets([1.0, 2.0], 'hard', 0.5)


def test_train_regressor_fits_a_synthetic_preference():
    rng = np.random.default_rng(0)
    bodies = [sample_random_body(rng) for _ in range(32)]
    y = soft_targets([float((b == 1).sum()) for b in bodies])
    torch.manual_seed(0)
    reg = PreferenceRegressor((5, 5), 16, 1)
    sched = CosineSchedule(100)
    gen = torch.Generator().manual_seed(0)
    before = train_regressor(reg, sched, encode(bodies), y, gen, 0, 1e-3, 64, 8)
    after = train_regressor(reg, sched, encode(bodies), y, gen, 150, 2e-3, 64, 8)
    assert after < 0.6 * before
    with torch.no_grad():
        s0 = reg(encode(bodies), torch.zeros(32, dtype=torch.long)).numpy()
    assert np.corrcoef(s0, y)[0, 1] > 0.8
