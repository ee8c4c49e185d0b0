"""Malformed inputs for the nodes, drawn from a seeded generator (bounded, reproducible)."""

import math

import numpy as np

from pgde_interfaces.msg import Morphology

GOOD_BODY = np.array([[0, 0, 0, 0, 0], [2, 3, 3, 3, 1], [1, 3, 3, 3, 1], [3, 1, 0, 1, 3], [3, 0, 0, 0, 3]], np.uint8)


def body_msg(grid, height=None, width=None):
    grid = np.asarray(grid, dtype=np.uint8)
    return Morphology(id='x', height=grid.shape[0] if height is None else height,
                      width=grid.shape[1] if width is None else width, voxels=grid.reshape(-1).tobytes())


def bad_body(rng: np.random.Generator) -> Morphology:
    """One malformed body message: wrong size, unknown voxel value, disconnected, no actuator, empty."""
    kind = rng.integers(7)
    if kind == 0:   # voxel count does not match height*width
        return body_msg(GOOD_BODY, height=5, width=int(rng.integers(6, 9)))
    if kind == 1:   # zero-size grid
        return Morphology(height=0, width=int(rng.integers(0, 5)), voxels=b'')
    if kind == 2:   # unknown voxel values
        grid = GOOD_BODY.copy()
        grid[rng.integers(1, 5), rng.integers(5)] = rng.integers(5, 256)
        return body_msg(grid)
    if kind == 3:   # two pieces
        grid = np.zeros((5, 5), np.uint8)
        grid[0, 0] = 3
        grid[4, 4] = 3
        return body_msg(grid)
    if kind == 4:   # no actuator
        return body_msg(rng.choice([1, 2], size=(5, 5)))
    if kind == 5:   # empty
        return body_msg(np.zeros((5, 5)))
    return body_msg(np.full((rng.integers(40, 70), 3), 3))  # far too large


def bad_fitness(rng: np.random.Generator) -> float:
    return float(rng.choice([math.nan, math.inf, -math.inf]))
