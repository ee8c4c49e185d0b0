"""Task worlds read from the package's JSON files (data/terrain/<Task>.json).

A world file holds ``rows`` (strings, top row first, bottom row is y = 0) with
``F`` fixed terrain, ``S`` soft simulated voxel, ``R`` rigid simulated voxel and
``.`` empty, the robot's ``start_voxel`` (x, y) and ``anchor_soft_to_fixed``
(soft voxels share, and are held by, the corners of fixed neighbours: BridgeWalker's
deck on its pillars).  Everything here is in voxels until :meth:`World.terrain_boxes`
converts to world units.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from pgde_core import RIGID, SOFT

from .sim import VOXEL

PACKAGE = 'pgde_evaluator'


def terrain_dir() -> Path:
    """Installed share/pgde_evaluator/terrain, else the source tree's data/terrain."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory(PACKAGE)) / 'terrain'
        if path.is_dir():
            return path
    except (ImportError, LookupError, OSError):   # not installed, or no ament environment
        pass
    return Path(__file__).parent / 'data' / 'terrain'


@dataclass(frozen=True)
class TaskWorld:
    name: str
    start_voxel: tuple
    cells: np.ndarray            # (H, W) chars, row 0 = y 0 (bottom), i.e. cells[y, x]
    anchor_soft_to_fixed: bool

    @property
    def width(self) -> int:
        return self.cells.shape[1]

    def fixed(self) -> np.ndarray:
        return self.cells == 'F'

    def top_heights(self) -> np.ndarray:
        """Per column, the top of its highest fixed voxel in voxels (0 where a column has none)."""
        f = self.fixed()
        has = f.any(0)
        top = f.shape[0] - np.argmax(f[::-1], axis=0)
        return np.where(has, top, 0)

    def surface_tops(self) -> np.ndarray:
        """(W, K) tops (world units) of each run of fixed voxels per column, padded with -inf.

        A run's top is a surface a point can stand on; the floor observation looks for the
        highest one below the robot.
        """
        f = self.fixed()
        runs = [[(y + 1) * VOXEL for y in range(f.shape[0]) if f[y, x] and (y + 1 == f.shape[0] or not f[y + 1, x])]
                for x in range(f.shape[1])]
        k = max(1, max(len(r) for r in runs))
        out = np.full((f.shape[1], k), -np.inf)
        for x, r in enumerate(runs):
            out[x, :len(r)] = r
        return out

    def terrain_boxes(self) -> list:
        """Fixed voxels merged into few boxes (x0, y0, x1, y1) in world units.

        Rows are cut into horizontal runs; runs with the same extent in consecutive rows merge.
        """
        f = self.fixed()
        open_runs, boxes = {}, []
        for y in range(f.shape[0]):
            row_runs, x = set(), 0
            while x < f.shape[1]:
                if f[y, x]:
                    x1 = x
                    while x1 < f.shape[1] and f[y, x1]:
                        x1 += 1
                    row_runs.add((x, x1))
                    x = x1
                else:
                    x += 1
            for run in list(open_runs):
                if run not in row_runs:
                    boxes.append((run[0], open_runs.pop(run), run[1], y))
            for run in row_runs:
                open_runs.setdefault(run, y)
        boxes += [(x0, y0, x1, f.shape[0]) for (x0, x1), y0 in open_runs.items()]
        return [tuple(v * VOXEL for v in b) for b in sorted(boxes)]

    def objects(self, kind: str) -> list:
        """4-connected components of ``kind`` ('S' or 'R') as (grid, origin) with grid row 0 on top
        (pgde_core's orientation) and origin its bottom-left corner in world units."""
        mask = self.cells == kind
        seen = np.zeros_like(mask)
        out = []
        for y0, x0 in zip(*np.nonzero(mask)):
            if seen[y0, x0]:
                continue
            comp, stack = [], [(y0, x0)]
            seen[y0, x0] = True
            while stack:
                y, x = stack.pop()
                comp.append((y, x))
                for yy, xx in ((y - 1, x), (y + 1, x), (y, x - 1), (y, x + 1)):
                    if 0 <= yy < mask.shape[0] and 0 <= xx < mask.shape[1] and mask[yy, xx] and not seen[yy, xx]:
                        seen[yy, xx] = True
                        stack.append((yy, xx))
            ys, xs = zip(*comp)
            bottom, left = min(ys), min(xs)
            grid = np.zeros((max(ys) - bottom + 1, max(xs) - left + 1), np.uint8)
            for y, x in comp:
                grid[max(ys) - y, x - left] = SOFT if kind == 'S' else RIGID
            out.append((grid, (left * VOXEL, bottom * VOXEL)))
        return out

    def rigid_boxes(self) -> list:
        """Rigid objects as boxes (x0, y0, x1, y1), world units; each must be a full rectangle."""
        boxes = []
        for grid, (x0, y0) in self.objects('R'):
            if not grid.all():
                raise ValueError(f'{self.name}: a rigid object must be a full rectangle, got\n{grid}')
            boxes.append((x0, y0, x0 + grid.shape[1] * VOXEL, y0 + grid.shape[0] * VOXEL))
        return boxes

    def soft_objects(self) -> list:
        """Soft objects as (grid, origin, pinned) for :class:`pgde_evaluator.sim.World`; ``pinned`` marks
        mesh points on a fixed voxel's corner when the world anchors soft voxels, else None."""
        from .sim import build_mesh
        f = self.fixed()
        corner_fixed = np.zeros((f.shape[0] + 1, f.shape[1] + 1), bool)   # [y, x] corner lattice
        for y, x in zip(*np.nonzero(f)):
            corner_fixed[y:y + 2, x:x + 2] = True
        out = []
        for grid, origin in self.objects('S'):
            pinned = None
            if self.anchor_soft_to_fixed:
                pts = np.rint(build_mesh(grid, origin).points / VOXEL).astype(int)
                pinned = corner_fixed[pts[:, 1], pts[:, 0]]
            out.append((grid, origin, pinned))
        return out


@lru_cache(maxsize=None)
def load_world(task: str) -> TaskWorld:
    """The world of ``task`` (e.g. 'Walker-v0'), from its JSON file."""
    path = terrain_dir() / f'{task}.json'
    if not path.is_file():
        raise FileNotFoundError(f'no terrain file for task {task!r} at {path}')
    data = json.loads(path.read_text())
    rows = data['rows']
    width = max(len(r) for r in rows)
    cells = np.array([list(r.ljust(width, '.')) for r in reversed(rows)])
    bad = set(np.unique(cells)) - set('FSR.')
    if bad:
        raise ValueError(f'{path}: unknown cell characters {sorted(bad)}')
    return TaskWorld(name=data.get('task', task), start_voxel=tuple(data['start_voxel']), cells=cells,
                     anchor_soft_to_fixed=bool(data.get('anchor_soft_to_fixed', False)))
