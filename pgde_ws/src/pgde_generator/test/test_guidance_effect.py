"""Guidance works: with a regressor trained on a synthetic preference, guided samples score higher.

Preference: a target shape, 'stand on a wide base': fitness = non-empty voxels in the
two bottom rows minus non-empty voxels in the two top rows.  The shipped prior and
the default GuidanceConfig are used; each comparison is between requests that differ
only in the switch under test (same run, history and seed).
"""

import numpy as np
import pytest

from pgde_core import sample_random_body
from pgde_generator.generator import OffspringGenerator

COUNT = 64


def shape_score(body) -> float:
    occupied = np.asarray(body) > 0
    return float(occupied[3:].sum() - occupied[:2].sum())


def history(noise: float, seed: int = 0, batches: int = 4, k: int = 32):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(batches):
        bodies = [sample_random_body(rng) for _ in range(k)]
        out.append((bodies, [shape_score(b) + noise * rng.normal() for b in bodies]))
    return out


@pytest.fixture(scope='module')
def gen():
    return OffspringGenerator()


def mean_score(gen, run_id, hist, **switches):
    res = gen.generate(run_id, len(hist), hist, [], COUNT, seed=1, **switches)
    assert len(res.bodies) == COUNT
    return np.mean([shape_score(b) for b in res.bodies]), res


def test_guided_samples_score_higher_than_the_plain_prior(gen):
    hist = history(noise=0.0)
    plain, _ = mean_score(gen, 'clean', hist, use_guidance=False)
    guided, res = mean_score(gen, 'clean', hist)
    guided_no_conf, _ = mean_score(gen, 'clean', hist, use_confidence=False)
    print(f'plain {plain:.2f} guided {guided:.2f} guided w/o conf {guided_no_conf:.2f} '
          f'mean conf {res.mean_confidence:.3f} valid raw {res.valid_raw_fraction:.2f}')
    assert guided - plain >= 0.8
    assert guided_no_conf - plain >= 1.6
    assert res.valid_raw_fraction >= 0.7


def test_confidence_weakens_guidance_of_an_uncertain_regressor(gen):
    # First generation: one small batch with noisy fitness, so s_phi stays near 0.5.
    # Averaged over three runs (regressor inits) because a single one is noisy.
    gains_on, gains_off, confs = [], [], []
    for run in ('u0', 'u1', 'u2'):
        hist = history(noise=6.0, seed=int(run[1]), batches=1, k=16)
        plain, _ = mean_score(gen, run, hist, use_guidance=False)
        with_conf, res = mean_score(gen, run, hist)
        without_conf, _ = mean_score(gen, run, hist, use_confidence=False)
        gains_on.append(with_conf - plain)
        gains_off.append(without_conf - plain)
        confs.append(res.mean_confidence)
    on, off = np.mean(gains_on), np.mean(gains_off)
    print(f'gain with conf {on:.2f}, w/o conf {off:.2f}, mean conf {np.mean(confs):.3f}')
    assert np.mean(confs) < 0.35
    assert off >= 0.6  # the gradient alone still pushes ...
    assert on < 0.7 * off  # ... and confidence scales it down
