"""Voxel robot bodies: the grid type, EvoGym's validity rule, sampling, mutation, repair.

A body is a 2-D ``numpy.uint8`` array, row 0 at the top (as EvoGym's
``structure`` arrays), with voxel types

    0 empty, 1 rigid, 2 soft, 3 horizontal actuator, 4 vertical actuator.

Valid (EvoGym's rule): the non-empty voxels form one 4-connected component and
at least one of them is an actuator.  Every function here is pure numpy; no ROS.
"""

from __future__ import annotations

import hashlib
from collections import deque
from typing import Iterable, Optional

import numpy as np

EMPTY, RIGID, SOFT, H_ACT, V_ACT = 0, 1, 2, 3, 4
VOXEL_TYPES = (EMPTY, RIGID, SOFT, H_ACT, V_ACT)
VOXEL_NAMES = {EMPTY: 'empty', RIGID: 'rigid', SOFT: 'soft', H_ACT: 'h_act', V_ACT: 'v_act'}
ACTUATORS = (H_ACT, V_ACT)
NUM_TYPES = len(VOXEL_TYPES)

DEFAULT_SHAPE = (5, 5)
# EvoGym's sample_robot weights for types 0..4 (empty is three times as likely).
EVOGYM_TYPE_WEIGHTS = (0.6, 0.2, 0.2, 0.2, 0.2)
# Largest grid accepted anywhere; keeps a hostile message from allocating a huge body.
MAX_SIDE = 32


class InvalidBodyError(ValueError):
    """A body that cannot be simulated.  ``reason`` is a short machine-readable code.

    Codes: ``not_2d``, ``bad_size``, ``unknown_type``, ``empty``, ``disconnected``,
    ``no_actuator``.
    """

    def __init__(self, reason: str, message: str):
        super().__init__(f'invalid body ({reason}): {message}')
        self.reason = reason


def as_body(grid, shape: Optional[tuple] = None) -> np.ndarray:
    """Return ``grid`` as a uint8 body array, checking shape and voxel values only.

    ``shape`` (rows, cols), when given, is the required size.  Connectivity is not
    checked here; use :func:`check_valid` for the full rule.
    """
    try:
        arr = np.asarray(grid)
    except (TypeError, ValueError) as exc:
        raise InvalidBodyError('not_2d', f'cannot read a grid from {type(grid).__name__}: {exc}')
    if arr.ndim != 2:
        raise InvalidBodyError('not_2d', f'expected a 2-D grid, got shape {arr.shape}')
    rows, cols = arr.shape
    if not (1 <= rows <= MAX_SIDE and 1 <= cols <= MAX_SIDE):
        raise InvalidBodyError('bad_size', f'grid {rows}x{cols} is outside 1..{MAX_SIDE} per side')
    if shape is not None and tuple(arr.shape) != tuple(shape):
        raise InvalidBodyError('bad_size', f'grid is {rows}x{cols}, expected {shape[0]}x{shape[1]}')
    if not np.issubdtype(arr.dtype, np.number) and arr.dtype != bool:
        raise InvalidBodyError('unknown_type', f'voxel values must be integers, got dtype {arr.dtype}')
    if np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr) & (arr == np.round(arr))):
        raise InvalidBodyError('unknown_type', 'voxel values must be whole numbers')
    bad = (arr < 0) | (arr >= NUM_TYPES)
    if np.any(bad):
        r, c = np.argwhere(bad)[0]
        raise InvalidBodyError(
            'unknown_type', f'voxel ({r},{c}) has type {arr[r, c]!r}; known types are 0..{NUM_TYPES - 1}')
    return arr.astype(np.uint8)


def components(body: np.ndarray) -> list:
    """The 4-connected components of the non-empty voxels, each a list of (row, col)."""
    rows, cols = body.shape
    seen = np.zeros(body.shape, dtype=bool)
    out = []
    for r0, c0 in zip(*np.nonzero(body)):
        if seen[r0, c0]:
            continue
        comp, queue = [], deque([(r0, c0)])
        seen[r0, c0] = True
        while queue:
            r, c = queue.popleft()
            comp.append((int(r), int(c)))
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < rows and 0 <= cc < cols and body[rr, cc] and not seen[rr, cc]:
                    seen[rr, cc] = True
                    queue.append((rr, cc))
        out.append(comp)
    return out


def check_valid(grid, shape: Optional[tuple] = None) -> np.ndarray:
    """Return the body as uint8 if it is valid, else raise :class:`InvalidBodyError`."""
    body = as_body(grid, shape)
    if not body.any():
        raise InvalidBodyError('empty', 'the body has no voxels')
    parts = components(body)
    if len(parts) > 1:
        sizes = sorted((len(p) for p in parts), reverse=True)
        raise InvalidBodyError(
            'disconnected', f'voxels form {len(parts)} separate pieces (sizes {sizes}); they must be 4-connected')
    if not np.isin(body, ACTUATORS).any():
        raise InvalidBodyError('no_actuator', 'the body has no actuator voxel (type 3 or 4)')
    return body


def is_valid(grid, shape: Optional[tuple] = None) -> bool:
    try:
        check_valid(grid, shape)
    except InvalidBodyError:
        return False
    return True


def body_hash(grid) -> str:
    """Canonical hash for de-duplication: the body cropped to its bounding box.

    A body moved inside its grid is the same robot (the simulator places the
    bottom-left of its bounding box at the task's start voxel), so both hash equal.
    """
    body = as_body(grid)
    nz = np.argwhere(body)
    if len(nz):
        (r0, c0), (r1, c1) = nz.min(0), nz.max(0) + 1
        body = body[r0:r1, c0:c1]
    key = f'{body.shape[0]}x{body.shape[1]}:'.encode() + body.tobytes()
    return hashlib.sha1(key).hexdigest()[:16]


def sample_random_body(rng: np.random.Generator, shape: tuple = DEFAULT_SHAPE,
                       weights: Iterable[float] = EVOGYM_TYPE_WEIGHTS, max_tries: int = 10_000) -> np.ndarray:
    """EvoGym's sampler: each voxel drawn independently with ``weights``, redrawn until valid."""
    p = np.asarray(list(weights), dtype=float)
    p = p / p.sum()
    for _ in range(max_tries):
        body = rng.choice(NUM_TYPES, size=shape, p=p).astype(np.uint8)
        if is_valid(body):
            return body
    raise RuntimeError(f'no valid body in {max_tries} draws with weights {p.tolist()}')


def mutate(parent, rng: np.random.Generator, rate: float = 0.1, max_tries: int = 50,
           seen: Optional[set] = None, weights: Iterable[float] = EVOGYM_TYPE_WEIGHTS) -> Optional[np.ndarray]:
    """EvoGym's GA mutation: each voxel resampled with probability ``rate``.

    Up to ``max_tries`` children are drawn; the first that is valid, differs from the
    parent and whose :func:`body_hash` is not in ``seen`` is returned, else None.
    """
    if not 0.0 < rate <= 1.0:
        raise ValueError(f'mutation rate must be in (0, 1], got {rate}')
    parent = check_valid(parent)
    p = np.asarray(list(weights), dtype=float)
    p = p / p.sum()
    parent_key = body_hash(parent)
    for _ in range(max_tries):
        child = parent.copy()
        mask = rng.random(parent.shape) < rate
        child[mask] = rng.choice(NUM_TYPES, size=int(mask.sum()), p=p)
        if not is_valid(child):
            continue
        key = body_hash(child)
        if key == parent_key or (seen is not None and key in seen):
            continue
        return child
    return None


def repair(grid, rng: Optional[np.random.Generator] = None) -> Optional[np.ndarray]:
    """Make a body valid with the fewest changes this rule allows, or return None.

    Keeps the largest 4-connected component (ties: the one with most actuators,
    then the first in row-major order) and empties the rest; if it then has no
    actuator, one of its rigid or soft voxels (random with ``rng``, else the first)
    becomes a horizontal actuator.  Returns None for an empty grid.
    """
    body = as_body(grid).copy()
    parts = components(body)
    if not parts:
        return None
    n_act = [sum(body[r, c] in ACTUATORS for r, c in p) for p in parts]
    keep = max(range(len(parts)), key=lambda i: (len(parts[i]), n_act[i], -i))
    out = np.zeros_like(body)
    for r, c in parts[keep]:
        out[r, c] = body[r, c]
    if n_act[keep] == 0:
        cells = parts[keep]
        r, c = cells[int(rng.integers(len(cells)))] if rng is not None else cells[0]
        out[r, c] = H_ACT
    return out


def render_ascii(grid) -> str:
    """A body drawn as text, one character per voxel: ``.`` empty, R rigid, S soft, H, V actuators."""
    chars = '.RSHV'
    body = as_body(grid)
    return '\n'.join(''.join(chars[v] for v in row) for row in body)
