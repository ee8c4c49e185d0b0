import math

import pytest
import torch

from pgde_generator.diffusion import sample
from pgde_generator.guidance import ConfidenceGuide, binary_entropy, confidence, guidance_strength
from pgde_generator.model import PreferenceRegressor

EPS = 1e-3


def test_confidence_is_zero_at_one_half():
    assert confidence(torch.tensor([0.5]), EPS).item() == pytest.approx(0.0, abs=1e-7)


def test_confidence_tends_to_one_at_the_clipped_ends():
    top = 1 - binary_entropy(torch.tensor(EPS, dtype=torch.float64)).item() / math.log(2)
    assert top > 0.985
    ends = confidence(torch.tensor([0.0, EPS, 1 - EPS, 1.0]), EPS)
    assert torch.allclose(ends, torch.full((4,), top, dtype=torch.float32), atol=1e-5)
    assert confidence(torch.tensor([1e-6]), 1e-6).item() > 0.9999  # -> 1 as eps -> 0


def test_confidence_is_symmetric_and_monotone():
    s = torch.linspace(0.5, 1.0, 51)
    c = confidence(s, EPS)
    assert torch.all(c[1:] >= c[:-1])
    assert torch.allclose(c, confidence(1 - s, EPS), atol=1e-6)
    assert torch.all((c >= 0) & (c <= 1))


def test_guidance_strength_eq8():
    conf = torch.tensor([0.0, 0.1, 0.5, 0.9])
    assert guidance_strength(conf, 10.0, 0.2, True).tolist() == pytest.approx([2.0, 2.0, 5.0, 9.0])
    assert guidance_strength(conf, 10.0, 0.2, False).tolist() == pytest.approx([10.0] * 4)


class RecordingRegressor(torch.nn.Module):
    """Wraps s_phi and records the diffusion steps it is asked about."""

    def __init__(self, inner):
        super().__init__()
        self.inner, self.steps = inner, []

    def forward(self, x, t):
        self.steps.append(int(t[0]))
        return self.inner(x, t)


@pytest.mark.parametrize('t_thresh', [0, 7, 20])
def test_guidance_acts_only_for_t_le_t_thresh(tiny_prior, t_thresh):
    reg = RecordingRegressor(PreferenceRegressor((5, 5), 8, 1))
    guide = ConfidenceGuide(reg, tiny_prior.schedule.betas, lam=5.0, rho=0.2, t_thresh=t_thresh, eps=EPS)
    sample(tiny_prior.eps_model, tiny_prior.schedule, 4, (5, 5), torch.Generator().manual_seed(0), guide)
    assert sorted(reg.steps) == list(range(1, t_thresh + 1))
    assert [t for t, _, _ in guide.trace] == list(range(t_thresh, 0, -1))


def test_guide_changes_samples_and_apply_false_is_the_plain_prior(tiny_prior):
    reg = PreferenceRegressor((5, 5), 8, 1).eval()

    def run(guide):
        return sample(tiny_prior.eps_model, tiny_prior.schedule, 8, (5, 5), torch.Generator().manual_seed(3), guide)

    plain = run(None)
    watch = ConfidenceGuide(reg, tiny_prior.schedule.betas, 50.0, 0.2, 10, EPS, apply=False)
    assert torch.equal(run(watch), plain)
    assert len(watch.trace) == 10 and 0 <= watch.mean_confidence <= 1
    guided = run(ConfidenceGuide(reg, tiny_prior.schedule.betas, 50.0, 0.2, 10, EPS))
    assert not torch.equal(guided, plain)
