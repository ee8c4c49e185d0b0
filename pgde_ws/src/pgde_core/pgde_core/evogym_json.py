"""Robot files in EvoGym's JSON world-object format.

EvoGym stores an object as ``{"grid_width", "grid_height", "objects": {name:
{"indices", "types", "neighbors"}}}``; a voxel's index is ``y * grid_width + x``
with y counted from the *bottom* row, and ``neighbors`` maps each index (as a
string) to the indices it is attached to.  Our bodies are row 0 at the top, as
EvoGym's ``structure`` arrays, so rows are flipped on the way in and out.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .morphology import as_body, check_valid


def body_to_json_dict(body, name: str = 'robot') -> dict:
    body = check_valid(body)
    rows, cols = body.shape
    indices, types, neighbors = [], [], {}
    for r in range(rows):
        for c in range(cols):
            if not body[r, c]:
                continue
            y = rows - 1 - r
            idx = y * cols + c
            indices.append(idx)
            types.append(int(body[r, c]))
            nbrs = []
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < rows and 0 <= cc < cols and body[rr, cc]:
                    nbrs.append((rows - 1 - rr) * cols + cc)
            neighbors[str(idx)] = sorted(nbrs)
    order = np.argsort(indices)
    return {
        'grid_width': cols,
        'grid_height': rows,
        'objects': {name: {
            'indices': [indices[i] for i in order],
            'types': [types[i] for i in order],
            'neighbors': neighbors,
        }},
    }


def body_from_json_dict(data: dict, name: str | None = None) -> np.ndarray:
    """Read a body from EvoGym's object JSON; ``name`` picks the object (default: the only/first one).

    Also accepts ``{"structure": [[...], ...]}`` (a plain grid, row 0 at the top).
    Raises ValueError (``InvalidBodyError`` for bodies) naming what is wrong.
    """
    if not isinstance(data, dict):
        raise ValueError('robot JSON must be an object')
    if 'structure' in data:
        return check_valid(data['structure'])
    try:
        cols, rows = int(data['grid_width']), int(data['grid_height'])
        objects = data['objects']
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f'robot JSON lacks grid_width/grid_height/objects: {exc}') from None
    if not objects:
        raise ValueError('robot JSON has no objects')
    if name is None:
        name = 'robot' if 'robot' in objects else next(iter(objects))
    if name not in objects:
        raise ValueError(f'robot JSON has no object {name!r} (has {sorted(objects)})')
    obj = objects[name]
    indices, types = obj.get('indices', []), obj.get('types', [])
    if len(indices) != len(types):
        raise ValueError(f'object {name!r}: {len(indices)} indices but {len(types)} types')
    grid = np.zeros((rows, cols), dtype=np.int64)
    for idx, t in zip(indices, types):
        idx = int(idx)
        if not 0 <= idx < rows * cols:
            raise ValueError(f'object {name!r}: index {idx} is outside the {cols}x{rows} grid')
        x, y = idx % cols, idx // cols
        grid[rows - 1 - y, x] = int(t)
    grid = as_body(grid)
    # EvoGym crops an object to its bounding box; do the same so sizes match its loader.
    nz = np.argwhere(grid)
    if len(nz):
        (r0, c0), (r1, c1) = nz.min(0), nz.max(0) + 1
        grid = grid[r0:r1, c0:c1]
    return check_valid(grid)


def save_body_json(body, path, name: str = 'robot') -> None:
    Path(path).write_text(json.dumps(body_to_json_dict(body, name), indent=2))


def load_body_json(path, name: str | None = None) -> np.ndarray:
    try:
        data = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f'{path}: not valid JSON ({exc})') from None
    return body_from_json_dict(data, name)
