import numpy as np
import pytest

from pgde_core import body_hash, is_valid, sample_random_body
from pgde_generator.generator import GeneratorError, GuidanceConfig, OffspringGenerator
from pgde_generator.prior import save_prior

FAST = GuidanceConfig(regressor_steps=10)


@pytest.fixture(scope='module')
def tiny_weights(tiny_prior, tmp_path_factory):
    path = tmp_path_factory.mktemp('prior') / 'tiny.pt'
    save_prior(tiny_prior, path)
    return path


def batch(seed, k=8):
    rng = np.random.default_rng(seed)
    bodies = [sample_random_body(rng) for _ in range(k)]
    return bodies, [float((b == 1).sum()) for b in bodies]


def request(**over):
    req = dict(run_id='run-a', generation=1, history=[batch(0), batch(1)], seen=[], count=12, seed=5,
               regressor_seed=3)
    req.update(over)
    return req


def as_tuple(res):
    return ([b.tobytes() for b in res.bodies], res.preference, res.confidence, res.regressor_loss,
            res.mean_confidence, res.valid_raw_fraction)


def test_result_is_count_valid_new_bodies(tiny_weights):
    gen = OffspringGenerator(FAST, weights=tiny_weights)
    hist = [batch(0), batch(1)]
    seen = [b for b, _ in [(sample_random_body(np.random.default_rng(9)), 0)]]
    res = gen.generate(**request(history=hist, seen=seen + ['deadbeefdeadbeef'], count=20))
    assert len(res.bodies) == 20 == len(res.preference) == len(res.confidence)
    keys = [body_hash(b) for b in res.bodies]
    assert len(set(keys)) == 20
    old = {body_hash(b) for bodies, _ in hist for b in bodies} | {body_hash(s) for s in seen}
    assert not old & set(keys)
    assert all(is_valid(b) and b.dtype == np.uint8 and b.shape == (5, 5) for b in res.bodies)
    assert all(0 <= p <= 1 for p in res.preference) and all(0 <= c <= 1 for c in res.confidence)
    assert 0 <= res.valid_raw_fraction <= 1 and 0 <= res.mean_confidence <= 1 and res.regressor_loss >= 0


def test_deterministic_by_request_across_fresh_and_cached_generators(tiny_weights):
    cached = OffspringGenerator(FAST, weights=tiny_weights)
    cached.generate(**request(history=[batch(0)], generation=0))  # trains batch 0, then batch 1 from cache
    warm = cached.generate(**request())
    fresh = OffspringGenerator(FAST, weights=tiny_weights).generate(**request())  # replays both batches
    again = cached.generate(**request())  # repeated generation: nothing new to train
    assert as_tuple(warm) == as_tuple(fresh) == as_tuple(again)
    other_seed = cached.generate(**request(seed=6))
    assert [b.tobytes() for b in other_seed.bodies] != [b.tobytes() for b in warm.bodies]
    other_regressor = cached.generate(**request(regressor_seed=4))
    assert other_regressor.preference != warm.preference  # regressor init and training follow regressor_seed
    # run_id only names the cache entry: a run repeated under a new run_id (the default one carries the
    # start time) gets the same answer from its seed.
    assert as_tuple(cached.generate(**request(run_id='run-b'))) == as_tuple(warm)


def test_regressor_state_carries_over_between_generations(tiny_weights):
    gen = OffspringGenerator(FAST, weights=tiny_weights)
    both = gen.generate(**request(history=[batch(0), batch(1)]))
    only_latest = gen.generate(**request(run_id='run-c', history=[batch(1)]))
    fresh_c = OffspringGenerator(FAST, weights=tiny_weights).generate(**request(run_id='run-c', history=[batch(1)]))
    assert both.preference != pytest.approx(only_latest.preference, abs=1e-6)
    assert as_tuple(only_latest) == as_tuple(fresh_c)


def test_regressor_batches_keeps_older_batches_in_the_loss(tiny_weights):
    from dataclasses import replace
    from pgde_generator.diffusion import encode
    from pgde_generator.preference import soft_targets
    hist = [batch(0), batch(1), batch(2)]
    latest = OffspringGenerator(FAST, weights=tiny_weights)
    memory = OffspringGenerator(replace(FAST, regressor_batches=3), weights=tiny_weights)
    # The first batch has nothing before it: both train on it alone, identically.
    a, b = (g.regressor_for('r', 3, hist[:1], 'soft', 0.5) for g in (latest, memory))
    assert a[1] == b[1]
    (reg_l, _), (reg_m, _) = (g.regressor_for('r', 3, hist, 'soft', 0.5) for g in (latest, memory))
    # Trained on all three batches, the memory regressor fits batch 0's ranks better than the one that
    # saw batch 0 only in its first generation (the same 10 Adam steps per batch in both).
    import torch
    x0, y0 = encode(hist[0][0]), torch.as_tensor(soft_targets(hist[0][1]), dtype=torch.float32)
    t = torch.zeros(len(y0), dtype=torch.long)
    with torch.no_grad():
        err_l, err_m = (float(((reg(x0, t) - y0) ** 2).mean()) for reg in (reg_l, reg_m))
    assert err_m < err_l
    # The state after n batches is still a function of those n batches (replayed from the cache or fresh).
    fresh = OffspringGenerator(replace(FAST, regressor_batches=3), weights=tiny_weights)
    assert fresh.generate(**request(history=hist)).preference == memory.generate(**request(history=hist)).preference
    with pytest.raises(ValueError, match='regressor_batches'):
        GuidanceConfig(regressor_batches=0)


def test_elite_start_draws_near_the_best_bodies_evaluated(tiny_weights):
    from dataclasses import replace
    from pgde_generator.generator import ELITE_POOL, _elites
    hist = [batch(0), batch(1)]
    elites = _elites(hist)
    fitness = sorted((f for _, fit in hist for f in fit), reverse=True)
    assert len(elites) == ELITE_POOL and [float((b == 1).sum()) for b in elites] == fitness[:ELITE_POOL]

    def apart(res):  # voxels from the nearest elite, per body
        return [min(int((b != e).sum()) for e in elites) for b in res.bodies]

    near = OffspringGenerator(replace(FAST, start_from='elite', start_t=2), weights=tiny_weights)
    noise = OffspringGenerator(FAST, weights=tiny_weights)
    res_near, res_noise = (g.generate(**request(history=hist, count=6)) for g in (near, noise))
    old = {body_hash(b) for bodies, _ in hist for b in bodies}
    assert all(is_valid(b) for b in res_near.bodies) and not old & {body_hash(b) for b in res_near.bodies}
    # Noised two steps of 20 and denoised, a body keeps most of its elite; from x_T nothing of it.
    assert np.mean(apart(res_near)) + 5 < np.mean(apart(res_noise))
    assert as_tuple(res_near) == as_tuple(near.generate(**request(history=hist, count=6)))  # deterministic
    with pytest.raises(ValueError, match='start_from'):
        GuidanceConfig(start_from='population')
    with pytest.raises(ValueError, match='start_t'):
        GuidanceConfig(start_t=0)
    with pytest.raises(ValueError, match="prior's T = 20"):
        OffspringGenerator(replace(FAST, start_from='elite', start_t=21), weights=tiny_weights)


def test_lru_cache_is_capped(tiny_weights):
    gen = OffspringGenerator(FAST, weights=tiny_weights, max_runs=2)
    for run in ('r1', 'r2', 'r3'):
        gen.generate(**request(run_id=run, count=2))
    assert [run_id for run_id, _ in gen._runs] == ['r2', 'r3']


def test_switches_soft_binary_confidence_guidance(tiny_weights):
    gen = OffspringGenerator(FAST, weights=tiny_weights)
    soft = gen.generate(**request())
    binary = gen.generate(**request(label_mode='binary', binary_top_fraction=0.25))
    assert binary.regressor_loss != soft.regressor_loss
    plain_a = gen.generate(**request(use_guidance=False))
    plain_b = gen.generate(**request(use_guidance=False, use_confidence=False))
    assert as_tuple(plain_a)[0] == as_tuple(plain_b)[0]  # no guidance: confidence cannot matter


bad_requests = {
    'empty history': (dict(history=[]), 'history is empty'),
    'empty latest batch': (dict(history=[batch(0), ([], [])]), 'latest batch is empty'),
    'length mismatch': (dict(history=[(batch(0)[0], [1.0, 2.0])]), '8 bodies but 2 fitness'),
    'non-finite fitness': (dict(history=[(batch(0)[0][:2], [1.0, float('nan')])]), 'non-finite fitness at index 1'),
    'wrong size body': (dict(history=[([np.full((4, 4), 3)], [1.0])]), 'body 0.*expected 5x5'),
    'unknown voxel type': (dict(history=[([np.full((5, 5), 7)], [1.0])]), 'unknown_type'),
    'disconnected body': (dict(history=[([np.pad(np.array([[3, 0, 3]]), ((0, 4), (0, 2)))], [1.0])]),
                          'disconnected'),
    'count 0': (dict(count=0), 'count must be'),
    'count 257': (dict(count=257), 'count must be'),
    'label mode': (dict(label_mode='hard'), 'unknown label_mode'),
    'top fraction': (dict(label_mode='binary', binary_top_fraction=1.5), 'binary_top_fraction'),
    'shape': (dict(shape=(7, 7)), 'generates 5x5'),
    'bad history entry': (dict(history=[42]), 'pair'),
}


@pytest.mark.parametrize('name', sorted(bad_requests))
def test_bad_requests_raise_generator_error(tiny_weights, name):
    gen = OffspringGenerator(FAST, weights=tiny_weights)
    over, message = bad_requests[name]
    with pytest.raises(GeneratorError, match=message):
        gen.generate(**request(**over))
    assert issubclass(GeneratorError, ValueError)


def test_bad_config():
    with pytest.raises(ValueError, match='rho'):
        GuidanceConfig(rho=1.5)
