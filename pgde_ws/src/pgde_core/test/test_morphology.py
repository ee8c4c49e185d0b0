import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from pgde_core import (SPEED_BOT, InvalidBodyError, as_body, body_hash, check_valid, components, is_valid, mutate,
                       render_ascii, repair, sample_random_body)

grids = arrays(np.uint8, st.tuples(st.integers(1, 6), st.integers(1, 6)), elements=st.integers(0, 4))


def reason(grid):
    with pytest.raises(InvalidBodyError) as info:
        check_valid(grid)
    return info.value.reason


def test_speed_bot_is_valid():
    assert check_valid(SPEED_BOT).dtype == np.uint8


@pytest.mark.parametrize('grid, code', [
    ([[3, 0, 3]], 'disconnected'),
    ([[1, 1], [2, 2]], 'no_actuator'),
    ([[0, 0], [0, 0]], 'empty'),
    ([[3, 7]], 'unknown_type'),
    ([[3, -1]], 'unknown_type'),
    ([[3.5, 1]], 'unknown_type'),
    ([3, 1], 'not_2d'),
    (np.full((40, 2), 3), 'bad_size'),
])
def test_invalid_bodies_name_the_reason(grid, code):
    assert reason(grid) == code


def test_required_shape():
    with pytest.raises(InvalidBodyError, match='expected 5x5') as info:
        as_body(np.full((4, 5), 3), shape=(5, 5))
    assert info.value.reason == 'bad_size'


def test_diagonal_is_not_connected():
    assert reason([[3, 0], [0, 3]]) == 'disconnected'


@given(grids)
def test_validity_matches_definition(grid):
    """valid <=> non-empty, one 4-connected component, at least one actuator."""
    expected = grid.any() and len(components(grid)) == 1 and bool(np.isin(grid, (3, 4)).any())
    assert is_valid(grid) == expected


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=50)
def test_random_sampling_is_valid_and_seeded(seed):
    a = sample_random_body(np.random.default_rng(seed))
    b = sample_random_body(np.random.default_rng(seed))
    assert is_valid(a) and a.shape == (5, 5) and np.array_equal(a, b)


@given(st.integers(0, 2**32 - 1), st.floats(0.05, 1.0))
@settings(max_examples=50)
def test_mutation_gives_valid_new_children(seed, rate):
    rng = np.random.default_rng(seed)
    parent = sample_random_body(rng)
    seen = {body_hash(parent)}
    child = mutate(parent, rng, rate=rate, seen=seen)
    if child is not None:
        assert is_valid(child) and child.shape == parent.shape
        assert body_hash(child) not in seen


def test_mutation_rate_bounds_and_determinism():
    parent = np.array(SPEED_BOT)
    a = mutate(parent, np.random.default_rng(3), rate=0.1)
    b = mutate(parent, np.random.default_rng(3), rate=0.1)
    assert np.array_equal(a, b)
    with pytest.raises(ValueError):
        mutate(parent, np.random.default_rng(0), rate=0.0)


def test_mutation_changes_few_voxels_at_low_rate():
    parent = np.array(SPEED_BOT)
    rng = np.random.default_rng(0)
    changed = [int((mutate(parent, rng, rate=0.1) != parent).sum()) for _ in range(200)]
    assert 1 <= np.mean(changed) <= 4  # 25 voxels x 0.1, minus resamples to the same type


@given(grids)
def test_repair_gives_valid_or_none(grid):
    fixed = repair(grid, np.random.default_rng(0))
    if not grid.any():
        assert fixed is None
    else:
        assert is_valid(fixed)
        if is_valid(grid):
            assert np.array_equal(fixed, grid)  # valid bodies are left alone
        # repair only removes voxels or turns one into an actuator
        assert ((fixed == 0) | (fixed == grid) | (fixed == 3)).all()


def test_hash_ignores_translation_only():
    body = np.zeros((5, 5), np.uint8)
    body[1:3, 1:3] = 3
    moved = np.roll(body, 2, axis=1)
    assert body_hash(body) == body_hash(moved)
    other = body.copy()
    other[1, 1] = 4
    assert body_hash(other) != body_hash(body)


def test_render_ascii():
    assert render_ascii([[3, 0], [1, 4]]) == 'H.\nRV'
