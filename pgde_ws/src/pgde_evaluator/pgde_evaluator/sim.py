"""Voxel soft-body simulator with EvoGym's semantics, on pymunk (Chipmunk2D).

Model (what EvoGym computes, docs/simulator.md "EvoGym's physics"; measured against EvoGym itself by
``bench_fidelity``, docs/simulator.md):

* a point mass at every voxel corner, shared by voxels that meet there through an edge (two
  voxels that touch only at that corner each have a point there, as in EvoGym);
* a damped spring on each voxel's 4 edges and 2 diagonals (an edge shared by two voxels is one
  spring: stiffness the mean of the two voxels', travel limit the tighter of the two), with
  EvoGym's effective stiffness and a damping that closes any spring's gap in the same time
  (:func:`spring_damping`), as EvoGym's per-substep rest-length reset does;
* rigid voxels are stiffer than soft ones; after every substep each edge past +-25 % of its initial
  length has its ends moved back by 80 % of the excess, and each edge of a rigid voxel all the way
  back within +-3 %, positions only (:class:`EdgeLimits`, as EvoGym does: not momentum-conserving,
  and it is what turns EvoGym's bodies);
* a horizontal actuator drives its top and bottom edges, a vertical one its left and right edges:
  rest length = initial length x action (mean over the actuators sharing that edge), action in
  [0.6, 1.6];
* a ground plane at y = 0 under every world;
* the robot's contact with itself as EvoGym's point-in-voxel test: a point inside another of its
  surface voxels is pushed out through the surface edge it came in by (:class:`SelfContact`).
* the terrain's points tested against the robot's voxels too, as EvoGym's test runs both ways: a convex
  terrain corner inside a robot voxel pushes the voxel's edge off it (:class:`TerrainCorners`).

Route: every point mass is a pymunk ``Body`` (infinite moment: points do not spin) carrying a
``Circle`` for contacts; Chipmunk's C solver does the springs and contacts of each substep, loops
compiled with numba (:mod:`kernels`) the travel limits, the robot's self-contact and the terrain's
corners after it.  Worlds are stepped in batches (:class:`WorldBatch`; a world alone is a batch of one):
each world in a Chipmunk space of its own, every body of every world a row of one state array, read
with one C call per space after each substep and written back where a rule moved something
(:mod:`chipmunk_io`), the rules run once over all the worlds' rows; once per env step the actuated rest
lengths and every point's friction are set for all worlds in one pass.

Contacts: a point's circle has a small radius ``Physics.point_radius`` (a circle rounds every corner it
meets by its radius, and EvoGym's voxels have sharp ones); fixed terrain (and the robot-facing shape of a
rigid object) is inset by that radius, and a soft object meets the robot at thick segments along its outer
edges that follow the object's points (:class:`ObjectSurface`), so a point touches everything at the true
voxel surface, as EvoGym's point-in-voxel test does.  Friction on voxels is EvoGym's drag, viscous and
proportional to the load (:meth:`WorldBatch.step`); on the ground plane it is Coulomb friction 2.

Units are EvoGym's: one voxel is 0.1 long, point mass 1.0, gravity 110, one env step is 0.003 s
of simulated time, so rewards, thresholds and velocities come out on EvoGym's scale.  This
module imports no gymnasium and no ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymunk

from pgde_core import H_ACT, RIGID, SOFT, V_ACT

from . import chipmunk_io, kernels

# ---- constants (each in one place; EvoGym's value where it has one) -----------------------------------
VOXEL = 0.1                 # EvoGym: one voxel is 0.1 long
POINT_MASS = 1.0            # EvoGym: 1.0 at every voxel corner
GRAVITY = 110.0             # EvoGym: -110 per unit mass
DRAG = 0.1                  # EvoGym: drag -0.1 v  -> pymunk keeps exp(-0.1) of velocity per second
ENV_DT = 0.003              # EvoGym: one env step = 0.003 s (30 x 1e-4 s there)
# EvoGym's ratios: edges rigid : actuator : soft = 1.7 : 1.2 : 1; diagonals are rigid 1/2, soft 1/4,
# actuator 1/2 of the voxel's edge stiffness.
EDGE_STIFFNESS = {RIGID: 1.7, SOFT: 1.0, H_ACT: 1.2, V_ACT: 1.2}
DIAGONAL_RATIO = {RIGID: 0.5, SOFT: 0.25, H_ACT: 0.5, V_ACT: 0.5}
TRAVEL_LIMIT = {RIGID: 0.03, SOFT: 0.25, H_ACT: 0.25, V_ACT: 0.25}   # EvoGym: +-3 % rigid, +-25 % others
SOFT_LIMIT = TRAVEL_LIMIT[SOFT]
# EvoGym moves the ends of an edge past +-25 % back by this share of the excess after every substep, and
# then the edges of rigid voxels all the way back within +-3 %: positions only, velocities untouched.
# That is not momentum-conserving, and it is how EvoGym's bodies turn (a free body with a rigid voxel on
# an actuator spins up; docs/simulator.md), so it is done the same way here, not with Chipmunk joints.
LIMIT_CORRECTION = 0.8
ACTION_LOW, ACTION_HIGH = 0.6, 1.6   # EvoGym's actuation range (target length ratio)
CONTACT_CORRECTION = 0.2    # fraction of a penetration removed per substep
SURFACE_RADIUS = 0.03       # radius of a soft object's surface segments (ObjectSurface): a thickness to stand on
FLOOR_HALF_WIDTH = 1000.0   # EvoGym has a ground plane at y = 0 under every world, beyond its terrain
# ... with a contact of its own (not its voxels' drag): a stiff penalty force N and a friction of
# 2 N tanh(0.2 N v), i.e. Coulomb friction 2 at any real sliding speed.
FLOOR_FRICTION = 2.0
# A point inside a voxel is within 0.1 of the mean of its corners (0.071 for a square, edges and diagonals
# stay within +-25 %); one farther than this at the start of an env step cannot enter the voxel within the
# step (a quarter voxel more: 8 m/s for 3 ms, ``STEP_TRAVEL``).  SelfContact tests only the nearer pairs.
STEP_TRAVEL = 0.025
SELF_CONTACT_REACH = 0.1 + STEP_TRAVEL
# EvoGym's penalty contact (docs/simulator.md, "EvoGym's physics"), for a terrain corner inside a robot voxel: a
# force of CORNER_STIFFNESS x (CORNER_OFFSET + depth) on the voxel's edge, less CORNER_DAMPING x the edge's speed away
# from the corner, never pulling, half on each end (TerrainCorners).  EvoGym's constants, no fitted one: it
# builds up with depth over substeps where a push out at once with the velocity reversed stalled voxels that
# slide over a corner (docs/simulator.md).  Stable at our substep: omega x dt = sqrt(2.1e6 / 2) x 5e-4 = 0.5.
CORNER_STIFFNESS = 2.1e6
CORNER_OFFSET = 0.005
CORNER_DAMPING = 140.0
# A batch of worlds steps them in groups of at most this many bodies (rows) in all, one world at least: a group's
# substeps then stay within the CPU's caches (WorldBatch; bench_sim --batch measures it).
GROUP_ROWS = 512


@dataclass(frozen=True)
class Physics:
    """The free constants of the model, chosen on the calibration part of EvoGym's reference
    (docs/simulator.md: how, what each did to the agreement, and what ``calibrate`` found)."""
    # Chipmunk steps per env step (EvoGym: 30 RK4 steps of 1e-4 s); calibrate's score 0.677 / 0.679 / 0.685 / 0.690 at
    # 3 / 4 / 5 / 6; 7 leaves speed_bot under 1.2x bench_sim's target
    substeps: int = 6
    iterations: int = 8             # solver iterations: fewer let the sequential solver push symmetric bodies sideways
    k_soft: float = 3.0e5           # soft edge stiffness: EvoGym's 5e7 x 0.006, the share that pulls to the goal
    relax_time: float = 0.009       # s: a spring's gap closes with this time; EvoGym's rest-length reset gives ~9 ms
    friction: float = 0.0333        # a point's friction coefficient at rest (calibrate --search local: 0.05 / 1.5) ...
    friction_per_speed: float = 0.1  # ... plus this times its speed (s per unit): EvoGym's contact drag is viscous
    point_radius: float = 0.005     # a point's contact radius on terrain and objects: small, as EvoGym's corners are
    #                                 sharp
    contact_slop: float = 0.0002    # overlap left uncorrected (Chipmunk's slop): points rest this far inside terrain
    contact_restitution: float = 0.5  # normal velocity kept, reversed, where a robot point is pushed out of its own
    #                                   voxel


PHYSICS = Physics()

# Collision categories: robot points hit terrain, rigid objects and the surfaces of soft objects (not
# each other: SelfContact); a rigid object has one shape for terrain (expanded by r) and one for points
# (inset by r); a soft object's points hit terrain only, and the robot meets the object at its
# ObjectSurface, so that it touches the object's true surface (as EvoGym's point-in-voxel test).
CAT_TERRAIN, CAT_POINTS, CAT_RIGID_T, CAT_RIGID_P, CAT_OBJECT_POINTS, CAT_OBJECT_SURFACE = 1, 2, 4, 8, 16, 32
# Collision types: the ground plane's contacts with mesh points get the plane's own friction.
COLLIDE_FLOOR, COLLIDE_POINT = 1, 2


def _bias(substep_dt: float) -> float:
    """Chipmunk's error bias: the part of a penetration left after 1 s."""
    return (1.0 - CONTACT_CORRECTION) ** (1.0 / substep_dt)


@dataclass
class Mesh:
    """The point masses and springs of a voxel grid (row 0 on top), before it enters a Space.

    ``points`` (P, 2) are world positions, ordered row-major from the top-left corner.
    ``springs`` (S, 2) point indices; ``rest`` initial lengths; ``stiffness`` relative to a soft edge
    (times ``Physics.k_soft``); ``limit`` travel limits.
    ``act_springs`` indices of actuated springs and ``act_matrix`` (len(act_springs), n_actuators)
    averaging weights, so that rest lengths = rest[act_springs] * act_matrix @ action.
    ``voxels`` (V, 4) point indices of each voxel (top-left, top-right, bottom-right, bottom-left) and
    ``voxel_types`` its type, for rendering.
    """
    points: np.ndarray
    springs: np.ndarray
    rest: np.ndarray
    stiffness: np.ndarray
    limit: np.ndarray
    act_springs: np.ndarray
    act_matrix: np.ndarray
    voxels: np.ndarray
    voxel_types: np.ndarray
    n_actuators: int = 0


def crop(body: np.ndarray) -> np.ndarray:
    """The body cut to its bounding box (its bottom-left voxel is what gets placed)."""
    nz = np.argwhere(body)
    (r0, c0), (r1, c1) = nz.min(0), nz.max(0) + 1
    return body[r0:r1, c0:c1]


def build_mesh(grid: np.ndarray, origin: tuple) -> Mesh:
    """Mesh of ``grid`` (types 1..4, 0 empty) with its bottom-left voxel corner at ``origin`` (world units).

    Actuators are numbered row-major over the grid (EvoGym's order of the action vector).
    """
    grid = np.asarray(grid)
    rows, cols = grid.shape
    x0, y0 = origin
    cells = [(r, c) for r in range(rows) for c in range(cols) if grid[r, c]]

    def corner_key(r, c, cell):
        """Corner (r, c) of ``cell`` (r = 0 is the top edge of row 0).  Voxels meeting at a corner share
        its point, except two that touch only there, diagonally: EvoGym gives each its own point."""
        around = [(r + dr, c + dc) for dr in (-1, 0) for dc in (-1, 0)
                  if 0 <= r + dr < rows and 0 <= c + dc < cols and grid[r + dr, c + dc]]
        diagonal_only = len(around) == 2 and around[0][0] != around[1][0] and around[0][1] != around[1][1]
        return (r, c, cell if diagonal_only else None)

    # points numbered in row-major corner order, so the order does not depend on the voxel scan
    keys = {corner_key(r + dr, c + dc, (r, c)) for r, c in cells for dr in (0, 1) for dc in (0, 1)}
    index = {k: i for i, k in enumerate(sorted(keys, key=lambda k: (k[0], k[1], k[2] or (-1, -1))))}

    def point(r, c, cell):
        return index[corner_key(r, c, cell)]

    actuator_id = {cell: i for i, cell in enumerate(cl for cl in cells if grid[cl] in (H_ACT, V_ACT))}

    edges = {}                            # (i, j) -> list of (voxel type, is_diagonal, driving actuator)
    voxels = []
    for r, c in cells:
        t = int(grid[r, c])
        tl, tr, br, bl = (point(r, c, (r, c)), point(r, c + 1, (r, c)), point(r + 1, c + 1, (r, c)),
                          point(r + 1, c, (r, c)))
        voxels.append((tl, tr, br, bl))
        act = actuator_id.get((r, c))
        for i, j, kind in ((tl, tr, 'h'), (bl, br, 'h'), (tl, bl, 'v'), (tr, br, 'v'), (tl, br, 'd'),
                           (tr, bl, 'd')):
            drives = act if (t == H_ACT and kind == 'h') or (t == V_ACT and kind == 'v') else None
            edges.setdefault((min(i, j), max(i, j)), []).append((t, kind == 'd', drives))

    points = np.array([(x0 + c * VOXEL, y0 + (rows - r) * VOXEL) for r, c, _ in index])
    springs, stiffness, limit, act_rows = [], [], [], []
    for n, ((i, j), users) in enumerate(edges.items()):
        springs.append((i, j))
        stiffness.append(np.mean([EDGE_STIFFNESS[t] * (DIAGONAL_RATIO[t] if diag else 1.0)
                                  for t, diag, _ in users]))     # relative to a soft edge
        limit.append(min(TRAVEL_LIMIT[t] for t, _, _ in users))
        drivers = [a for _, _, a in users if a is not None]
        if drivers:
            act_rows.append((n, drivers))
    springs = np.array(springs, dtype=np.int64).reshape(-1, 2)
    rest = np.linalg.norm(points[springs[:, 1]] - points[springs[:, 0]], axis=1)
    act_matrix = np.zeros((len(act_rows), len(actuator_id)))
    for row, (_, drivers) in enumerate(act_rows):
        for a in drivers:
            act_matrix[row, a] += 1.0 / len(drivers)
    return Mesh(points=points, springs=springs, rest=rest, stiffness=np.array(stiffness),
                limit=np.array(limit), act_springs=np.array([n for n, _ in act_rows], dtype=np.int64),
                act_matrix=act_matrix, voxels=np.array(voxels, dtype=np.int64).reshape(-1, 4),
                voxel_types=np.array([grid[c] for c in cells], dtype=np.uint8), n_actuators=len(actuator_id))


def surface_edges(voxels: np.ndarray) -> np.ndarray:
    """(V, 4) bool: edge k of voxel v (from corner k to corner k+1, corners clockwise) belongs to that voxel
    only, so it is on the mesh's outside."""
    edge = np.stack([voxels, np.roll(voxels, -1, axis=1)], axis=-1)            # (V, 4, 2)
    _, inverse, counts = np.unique(np.sort(edge, axis=-1).reshape(-1, 2), axis=0, return_inverse=True,
                                   return_counts=True)
    return (counts[inverse] == 1).reshape(-1, 4)


@dataclass
class SoftBody:
    """A mesh living in a Space: ``sl`` is its slice of the dynamic-body state arrays."""
    mesh: Mesh
    sl: slice
    pinned: np.ndarray                    # bool per point: fixed in the world (static body)
    dyn_index: np.ndarray                 # per point: row in the state arrays, or -1 when pinned
    springs: list = field(default_factory=list)
    surface: 'ObjectSurface | None' = None   # a soft object's surface for the robot to touch


@dataclass
class RigidObject:
    """A rigid voxel block simulated as one pymunk body (EvoGym: rigid voxels, +-3 %)."""
    body: pymunk.Body
    size: tuple                           # (width, height) in world units
    index: int                            # row in the state arrays
    angle: float = 0.0


class EdgeLimits:
    """EvoGym's travel limits, applied after every substep to the points of ``meshes`` ((SoftBody, first row)
    pairs: a mesh's moving points are its world's rows ``first + sl`` of a batch's state array; pinned points stay
    where they are).

    An edge past +-25 % of its initial length has both ends moved towards (or away from) each other by
    half of ``LIMIT_CORRECTION`` times the excess; an edge of a rigid voxel past +-3 % by half of all
    of its excess.  Positions only: the velocities are left as they are, as in EvoGym (which does the
    rigid edges in a second pass, one edge after the other; here all go in one simultaneous pass, and a
    point at several edges past their limits takes the mean of their moves: their sum overshoots at our
    longer substep and blows a rigid cluster apart).  All meshes' edges are in one list: their two ends'
    rows in the state arrays (-1 for a pinned end, at its fixed position), and each edge's bounds and
    share; :func:`kernels.limits` does the pass.
    """

    def __init__(self, meshes, n_rows: int):
        ends, fixed = [np.zeros((0, 2), dtype=np.int64)], [np.zeros((0, 2, 2))]     # seeds: no meshes, no edges
        low, high, share = [np.zeros(0)], [np.zeros(0)], [np.zeros(0)]
        for soft, first in meshes:
            mesh = soft.mesh
            keep = (~soft.pinned[mesh.springs]).any(1)           # both ends pinned: nothing to do
            springs, rest, rigid = mesh.springs[keep], mesh.rest[keep], mesh.limit[keep] < SOFT_LIMIT
            limit = np.where(rigid, TRAVEL_LIMIT[RIGID], SOFT_LIMIT)
            ends.append(np.where(soft.pinned, -1, soft.dyn_index + first)[springs])
            fixed.append(mesh.points[springs])
            low.append(rest * (1 - limit))
            high.append(rest * (1 + limit))
            share.append(0.5 * np.where(rigid, 1.0, LIMIT_CORRECTION))
        self.ends, self.fixed, self.low, self.high, self.half_share = map(np.concatenate,
                                                                          (ends, fixed, low, high, share))
        # a row for every body, not only the meshes': LimitFriction looks up any contact's bodies here
        self.moves, self._count = np.zeros((n_rows, 2)), np.zeros(n_rows)      # the last pass's moves; scratch

    def apply(self, state: np.ndarray, row_world: np.ndarray, changed: np.ndarray) -> bool:
        """Move the points of ``state`` (rows x, y, vx, vy of every body, changed in place); True if any moved,
        and ``changed[row_world[row]]`` set for each row moved.  ``moves`` then holds each row's move (zero where
        none)."""
        return kernels.limits(state, self.ends, self.fixed, self.low, self.high, self.half_share, self.moves,
                              self._count, row_world, changed)


class LimitFriction:
    """The friction that the travel limits' moves meet, applied after every substep in which they moved a point.

    EvoGym's friction acts against a point's "true" velocity, its position change over the substep, and that
    change holds the travel limits' moves (positions only).  A foot moved along the ground by a limit, as
    every gait that drives its actuators into the limits does, so meets the same viscous friction as a foot
    that slides; without it, it would slide by the limits for free.  Here the friction of the model
    (``Physics.friction_per_speed`` x speed x load; the part at rest is a Chipmunk friction, which does not
    see the moves) is applied to the speed of each contact's move over the substep: its impulse, against the
    move, changes the two bodies' velocities (the normal impulse of the contact is Chipmunk's of the substep
    just stepped, read with :class:`chipmunk_io.ContactRows`; :func:`kernels.limit_friction`).  Each world's
    contacts are one segment of the kernel's input, ordered on their own.
    """

    def __init__(self, per_speed: float, substep_dt: float, n_rows: int, n_worlds: int):
        self.per_speed, self.substep_dt = per_speed, substep_dt
        self.inv_mass = np.zeros(n_rows)
        self._ids, self._rows = [None] * n_worlds, [None] * n_worlds
        self.body_ids = self.rows = np.zeros(0, dtype=np.int64)

    def index(self, k: int, world: 'World', first: int) -> None:
        """World ``k``'s dynamic bodies (its first row ``first``): their Chipmunk ids and masses.  Made again whenever
        the world is replaced (its bodies are new); then call :meth:`sort`."""
        bodies = world.dynamic_bodies
        self._ids[k] = np.array([b.id for b in bodies], dtype=np.int64)
        self._rows[k] = first + np.arange(len(bodies), dtype=np.int64)
        self.inv_mass[first:first + len(bodies)] = [1.0 / b.mass for b in bodies]

    def sort(self) -> None:
        ids, rows = np.concatenate(self._ids), np.concatenate(self._rows)
        order = np.argsort(ids)
        self.body_ids, self.rows = ids[order], rows[order]

    def apply(self, state: np.ndarray, moves: np.ndarray, ids: np.ndarray, impulses: np.ndarray,
              starts: np.ndarray) -> bool:
        """Change the velocities of ``state`` (in place) by the friction against ``moves``, at the contacts ``ids``,
        ``impulses`` (those of one world from row ``starts[k]`` to ``starts[k + 1]``: the worlds whose points the
        limits moved; only those worlds' velocities change); True if any changed."""
        return len(ids) > 0 and kernels.limit_friction(state, moves, self.inv_mass, self.body_ids, self.rows, ids[:, 0],
                                                       ids[:, 1], impulses, starts, self.per_speed, self.substep_dt)


class SelfContact:
    """EvoGym's self-contact of the robot, applied after every substep: a point inside one of the robot's
    surface voxels that it is not a corner of is pushed out through the nearest of that voxel's surface
    edges that one of the point's own edges crosses (the edge it came in by), and the edge's two ends
    back by half as much each (the reaction shared as EvoGym shares it); the normal velocity between
    the point and the edge is reversed, keeping ``restitution`` of it.

    EvoGym's own contact is a stiff penalty spring with little damping (docs/simulator.md, "EvoGym's physics");
    removing the whole depth in one substep and reflecting the velocity is that spring's effect over our
    0.5-ms substep.  The (point, voxel) pairs that can meet within an env step are found at its start
    (:meth:`prepare`: the point within ``SELF_CONTACT_REACH`` of the voxel's centre); each substep
    tests only those (:func:`kernels.self_contact`), and one without any does nothing.  ``robots`` are
    (SoftBody, first row) pairs, one per world of a batch: every index here is a row of the batch's state
    array, every voxel one of all the robots' voxels.
    """

    def __init__(self, robots, restitution: float, n_rows: int):
        self.restitution = restitution
        corners, surface, pair_point, pair_voxel = [], [], [], []
        self.neighbours = np.full((n_rows, 0), -1, dtype=np.int64)
        n_voxels = 0
        for soft, first in robots:
            mesh = soft.mesh
            rows = soft.dyn_index + first                 # a robot has no pinned point
            edges = surface_edges(mesh.voxels)
            voxels = np.flatnonzero(edges.any(1))
            points = np.unique(mesh.voxels[voxels])
            pairs = np.array([(p, v) for v in voxels for p in points if p not in mesh.voxels[v]],
                             dtype=np.int64).reshape(-1, 2)
            pair_point.append(rows[pairs[:, 0]])
            pair_voxel.append(pairs[:, 1] + n_voxels)
            corners.append(rows[mesh.voxels])             # clockwise
            surface.append(edges)
            n_voxels += len(mesh.voxels)
            # each point's neighbours along its voxels' edges (-1: none), for the edges a point came in by
            around = [set() for _ in range(len(mesh.points))]
            for quad in mesh.voxels.tolist():
                for k, c in enumerate(quad):
                    around[c].update((quad[k - 1], quad[(k + 1) % 4]))
            width = max(map(len, around), default=0)
            if width > self.neighbours.shape[1]:
                grown = np.full((n_rows, width), -1, dtype=np.int64)
                grown[:, :self.neighbours.shape[1]] = self.neighbours
                self.neighbours = grown
            for c, others in enumerate(around):
                self.neighbours[rows[c], :len(others)] = rows[sorted(others)]
        self.corners = np.concatenate(corners) if corners else np.zeros((0, 4), dtype=np.int64)
        self.surface = np.concatenate(surface) if surface else np.zeros((0, 4), dtype=bool)
        self.pair_point = np.concatenate(pair_point) if pair_point else np.zeros(0, dtype=np.int64)
        self.pair_voxel = np.concatenate(pair_voxel) if pair_voxel else np.zeros(0, dtype=np.int64)
        self._found = np.zeros(len(self.pair_point), dtype=np.int64)
        self.candidates = self._found[:0]          # this env step's pairs (indices into pair_point)

    def prepare(self, state: np.ndarray) -> None:
        """This env step's candidate pairs, from the point positions of ``state``."""
        n = kernels.self_contact_candidates(state, self.pair_point, self.pair_voxel, self.corners, SELF_CONTACT_REACH,
                                            self._found)
        self.candidates = self._found[:n]

    def apply(self, state: np.ndarray, row_world: np.ndarray, changed: np.ndarray) -> bool:
        """Push out the points of ``state`` (changed in place) that are inside a voxel, setting ``changed`` of
        their worlds; True if any was."""
        return len(self.candidates) > 0 and kernels.self_contact(
            state, self.candidates, self.pair_point, self.pair_voxel, self.corners, self.surface, self.neighbours,
            self.restitution, row_world, changed)


class TerrainCorners:
    """EvoGym's point-in-voxel test runs both ways between two objects, so the terrain's points are tested
    against the robot's voxels too.  Only a convex corner of the terrain (a ledge's end, a step's edge, a
    bump's top) can get inside a robot voxel whose points are all outside the terrain; when one does, the
    voxel's nearest surface edge that one of the corner's two terrain edges crosses (the edge it came in by,
    as EvoGym picks it and as :class:`SelfContact` does) meets EvoGym's penalty force, which drives it off
    the corner (``CORNER_STIFFNESS``: velocities only, after every substep; the terrain does not move).

    Without it a corner cuts into a robot voxel unopposed: a body hanging over a ledge folds round the
    edge and tips off, where EvoGym's corner holds the voxel's edge up.  (The corners along flat terrain
    are left out: tested too, they ranked worse on the calibration part; and so are those on the ground
    plane: :func:`convex_corners`, docs/simulator.md.)  The candidate (voxel, corner) pairs are found once
    per env step (:meth:`prepare`), world by world, as SelfContact's.  ``robots`` as SelfContact's; the
    worlds of a batch share one terrain, and so ``corners``.
    """

    def __init__(self, robots, corners: tuple, substep_dt: float):
        self.substep_dt = substep_dt
        voxel_corners, surfaces, self.robot_rows, self.voxel_range = [], [], [], []
        n_voxels = 0
        for soft, first in robots:
            surface = surface_edges(soft.mesh.voxels)
            voxels = np.flatnonzero(surface.any(1))
            voxel_corners.append(soft.dyn_index[soft.mesh.voxels[voxels]] + first)      # clockwise
            surfaces.append(surface[voxels])
            self.robot_rows.append((first + soft.sl.start, first + soft.sl.stop))
            self.voxel_range.append((n_voxels, n_voxels + len(voxels)))
            n_voxels += len(voxels)
        self.voxel_corners = np.concatenate(voxel_corners).reshape(-1, 4)
        self.surface = np.concatenate(surfaces).reshape(-1, 4)
        self.robot_rows = np.array(self.robot_rows, dtype=np.int64).reshape(-1, 2)
        self.voxel_range = np.array(self.voxel_range, dtype=np.int64).reshape(-1, 2)
        at, ends = corners
        order = np.argsort(at[:, 0], kind='stable')
        self.corners, self.corner_ends = at[order], ends[order]                        # sorted by x
        most = n_voxels * len(at)
        self._found_voxel, self._found_corner = np.zeros(most, dtype=np.int64), np.zeros(most, dtype=np.int64)
        self.voxel = self.corner = self._found_voxel[:0]      # this env step's pairs: voxel and corner indices

    def prepare(self, state: np.ndarray) -> None:
        """This env step's candidate pairs: the corners within ``STEP_TRAVEL`` of the box round a voxel's
        corners (a corner inside a voxel is inside that box, and nothing travels farther within a step)."""
        n = kernels.terrain_candidates(state, self.robot_rows, self.voxel_range, self.voxel_corners, self.corners,
                                       STEP_TRAVEL, self._found_voxel, self._found_corner)
        self.voxel, self.corner = self._found_voxel[:n], self._found_corner[:n]

    def apply(self, state: np.ndarray, row_world: np.ndarray, changed: np.ndarray) -> bool:
        """Push the robots' voxels (``state``'s velocities changed in place) off the corners inside them, setting
        ``changed`` of their worlds; True if any was."""
        return len(self.voxel) > 0 and kernels.terrain_corners(
            state, self.voxel, self.corner, self.corners, self.corner_ends, self.voxel_corners, self.surface,
            CORNER_STIFFNESS, CORNER_OFFSET, CORNER_DAMPING, self.substep_dt, row_world, changed)


def convex_corners(boxes) -> tuple:
    """The terrain's convex corners: the voxel corners of the fixed terrain ``boxes`` (world units, on the
    voxel grid) that touch exactly one of its voxels and are not on the ground plane (the terrain's foot at
    each end of the world is flush with the plane, and nothing comes at it from below; left in, it made
    candidate pairs of every robot lying on the ground beside the terrain, and it moved calibrate's score by
    0.002), (M, 2); and for each the far ends of its two terrain edges, along the sides of that voxel,
    (M, 2, 2).  BridgeWalker's pillar tops are among them: flush with the deck at rest, they stand above it
    where it sags beside them, as EvoGym's fixed points of the bridge do."""
    def corners_of(cells):
        return [((cx + dx, cy + dy), (1 - 2 * dx, 1 - 2 * dy)) for cx, cy in cells for dx in (0, 1) for dy in (0, 1)]
    cells = {(cx, cy) for x0, y0, x1, y1 in boxes
             for cx in range(round(x0 / VOXEL), round(x1 / VOXEL))
             for cy in range(round(y0 / VOXEL), round(y1 / VOXEL))}
    touching = {}                         # grid corner -> directions towards the terrain voxels it touches
    for corner, towards in corners_of(cells):
        touching.setdefault(corner, []).append(towards)
    corners = sorted((c, towards[0]) for c, towards in touching.items() if len(towards) == 1 and c[1] > 0)
    at = np.array([c for c, _ in corners], dtype=float).reshape(-1, 2)
    sign = np.array([s for _, s in corners], dtype=float).reshape(-1, 2)
    ends = np.stack([at + sign * (1, 0), at + sign * (0, 1)], axis=1)
    return at * VOXEL, ends * VOXEL


class ObjectSurface:
    """Where the robot touches a soft object (EvoGym: a robot point inside one of the object's voxels): two
    rounded Chipmunk segments along each of the object's outer edges (but those held at both ends by fixed
    terrain, which covers them), one per half of the edge, set back into the object by the point radius
    plus their own, so that a point touches the edge itself.  Each half is carried by the point at its end
    (Chipmunk gives a contact's whole reaction to the segment's body), or by the fixed terrain where that
    point is pinned (``anchor``, a kinematic body at the origin): EvoGym shares a contact's reaction between
    the edge's two ends, and a pinned end passes its share into the terrain.  (Whole edges carried by one
    end loaded BridgeWalker's deck beside its pillars with what the pillars hold in EvoGym: the deck gave
    twice as much under a robot standing still, and two reference bodies standing half on a pillar slid off
    it; docs/simulator.md.)
    :meth:`follow` moves both ends of every segment with the edge's points, once per env step.  The
    segments' radius (``SURFACE_RADIUS``) gives the surface a thickness, so that a point pressed into a
    sagging deck stays on top of it, and rounds the joints between segments.
    """

    def __init__(self, soft: SoftBody, bodies, point_radius: float, anchor: pymunk.Body):
        mesh, pinned = soft.mesh, soft.pinned
        voxel, k = np.nonzero(surface_edges(mesh.voxels))
        a, b = mesh.voxels[voxel, k], mesh.voxels[voxel, (k + 1) % 4]     # corners clockwise: inside on the right
        keep = ~(pinned[a] & pinned[b])
        a, b = a[keep], b[keep]
        # every edge twice: the half from a to the middle, carried by a, then the half from the middle to b
        self.a, self.b = np.concatenate([a, a]), np.concatenate([b, b])
        self.carrier = np.concatenate([a, b])
        self.from_a = np.repeat([0.0, 0.5], len(a))[:, None]    # where each half starts and ends along a -> b
        self.to_a = self.from_a + 0.5
        self.on_anchor = pinned[self.carrier]
        self.setback = point_radius + SURFACE_RADIUS
        self.shapes = []
        ends = self._ends(mesh.points)
        for carrier, on_anchor, (start, end) in zip(self.carrier.tolist(), self.on_anchor.tolist(), ends):
            seg = pymunk.Segment(anchor if on_anchor else bodies[carrier], start, end, SURFACE_RADIUS)
            seg.friction = 1.0                                  # as terrain: the robot point's friction decides
            seg.filter = pymunk.ShapeFilter(categories=CAT_OBJECT_SURFACE, mask=CAT_POINTS)
            self.shapes.append(seg)
        self._shape_ptrs = [seg._shape for seg in self.shapes]

    def _ends(self, points: np.ndarray) -> list:
        """[(start, end)] of every half relative to its carrier's position (the anchor's: the origin), from
        all of the object's points."""
        d = points[self.b] - points[self.a]
        inward = np.stack([d[:, 1], -d[:, 0]], 1) * (self.setback / np.sqrt(np.einsum('ij,ij->i', d, d)))[:, None]
        base = points[self.a] + inward - np.where(self.on_anchor[:, None], 0.0, points[self.carrier])
        start, end = base + self.from_a * d, base + self.to_a * d
        return list(zip(map(tuple, start.tolist()), map(tuple, end.tolist())))

    def follow(self, points: np.ndarray) -> None:
        for shape, (start, end) in zip(self._shape_ptrs, self._ends(points)):
            chipmunk_io.set_endpoints(shape, start, end)


class World:
    """One simulated scene: static terrain boxes, a robot and the task's objects, in a Chipmunk space of its own.

    ``terrain_boxes``: (x0, y0, x1, y1) world-unit boxes of fixed terrain.
    ``soft_objects``: list of (grid, origin, pinned_mask or None) for simulated soft/rigid-voxel meshes.
    ``rigid_objects``: list of (x0, y0, x1, y1) boxes simulated as rigid bodies.
    A world is stepped by the :class:`WorldBatch` it belongs to (:meth:`step` makes it a batch of one).  After
    each step, ``state`` (N, 4) holds x, y, vx, vy of every dynamic point / rigid body (robot rows at
    ``robot.sl``); ``pos`` and ``vel`` are its two halves.
    """

    def __init__(self, robot: np.ndarray, start_voxel: tuple, terrain_boxes=(), soft_objects=(),
                 rigid_objects=(), physics: Physics = PHYSICS):
        self.physics = physics
        self.space = space = pymunk.Space()
        space.gravity = (0.0, -GRAVITY)
        space.damping = math.exp(-DRAG)
        space.iterations = physics.iterations
        space.collision_slop = physics.contact_slop
        self._substep_dt = ENV_DT / physics.substeps
        space.collision_bias = _bias(self._substep_dt)
        self._n_dyn = 0
        self._bodies = []                 # dynamic bodies, in state-array order
        self._friction_rows, self._friction_shapes = [], []    # moving mesh points: state row, Chipmunk shape

        r = physics.point_radius
        floor = (-FLOOR_HALF_WIDTH, -1.0, FLOOR_HALF_WIDTH, 0.0)
        for box in (floor, *terrain_boxes):
            shape = self._add_box(space.static_body, box, -r, CAT_TERRAIN, CAT_POINTS | CAT_RIGID_T | CAT_OBJECT_POINTS)
            if box is floor:
                shape.collision_type = COLLIDE_FLOOR
        space.on_collision(COLLIDE_FLOOR, COLLIDE_POINT, pre_solve=_floor_friction)

        # carries the halves of object surface at pinned points; kinematic, not static: Chipmunk indexes a
        # static body's shapes once and would not see them move with the object's free points
        self._anchor = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.objects = [self._add_mesh(build_mesh(g, o), pins) for g, o, pins in soft_objects]
        self.rigid = [self._add_rigid(box) for box in rigid_objects]

        mesh = build_mesh(robot, (start_voxel[0] * VOXEL, start_voxel[1] * VOXEL))
        self.robot = self._add_mesh(mesh, None, robot=True)
        self.act_springs = [self.robot.springs[i]._constraint for i in mesh.act_springs]
        self.terrain_corners = convex_corners(terrain_boxes)
        self._friction_rows = np.array(self._friction_rows, dtype=np.int64)
        if self.objects:   # added last: a kinematic body is iterated with the dynamic ones, whose state rows come first
            space.add(self._anchor, *[shape for soft in self.objects for shape in soft.surface.shapes])

        space.step(0.0)                   # once through pymunk: it checks every body's mass/moment
        self.n_rows = chipmunk_io.count_bodies(space)
        self.start_rows = np.zeros((self.n_rows, 4))      # every body's x, y, vx, vy before the first step
        chipmunk_io.StateRows(self.start_rows).read([space._space])
        self.batch = None                 # the WorldBatch that steps it (made at the first step if none)
        self.time = 0.0
        self.view(self.start_rows[:self._n_dyn].copy())
        self.pos0 = self.pos.copy()

    # ---- construction ------------------------------------------------------------------------------
    def _add_box(self, body, box, grow, category, mask):
        """A box shape on ``body``: inset by r (grow < 0) where points touch it, rounded out by r
        (grow > 0) where inset terrain touches it, so contacts happen at the true voxel surfaces."""
        x0, y0, x1, y1 = box
        cx, cy = body.position
        inset = min(grow, 0.0)
        verts = [(x0 - inset - cx, y0 - inset - cy), (x1 + inset - cx, y0 - inset - cy),
                 (x1 + inset - cx, y1 + inset - cy), (x0 - inset - cx, y1 + inset - cy)]
        shape = pymunk.Poly(body, verts, radius=max(grow, 0.0))
        shape.friction = 1.0
        shape.filter = pymunk.ShapeFilter(categories=category, mask=mask)
        self.space.add(shape)
        return shape

    def _add_mesh(self, mesh: Mesh, pinned, robot: bool = False) -> SoftBody:
        """The mesh's points and springs.  Points do not collide with points: the robot's contact with
        itself is :class:`SelfContact` (EvoGym's point-in-voxel test), travel limits are
        :class:`EdgeLimits`; a soft object gets surface segments for the robot to touch."""
        space, physics = self.space, self.physics
        category, mask = ((CAT_POINTS, CAT_TERRAIN | CAT_RIGID_P | CAT_OBJECT_SURFACE) if robot
                          else (CAT_OBJECT_POINTS, CAT_TERRAIN))
        pinned = np.zeros(len(mesh.points), bool) if pinned is None else np.asarray(pinned, bool)
        start = self._n_dyn
        dyn_index = np.full(len(mesh.points), -1)
        bodies = []
        for i, (x, y) in enumerate(mesh.points):
            if pinned[i]:
                b = pymunk.Body(body_type=pymunk.Body.STATIC)
            else:
                b = pymunk.Body(POINT_MASS, math.inf)
                dyn_index[i] = self._n_dyn
                self._n_dyn += 1
                self._bodies.append(b)
            b.position = (float(x), float(y))
            shape = pymunk.Circle(b, physics.point_radius)
            shape.friction = physics.friction
            shape.collision_type = COLLIDE_POINT
            if not pinned[i]:
                self._friction_rows.append(dyn_index[i])
                self._friction_shapes.append(shape._shape)
            shape.filter = pymunk.ShapeFilter(categories=category, mask=mask)
            space.add(b, shape)
            bodies.append(b)
        soft = SoftBody(mesh=mesh, sl=slice(start, self._n_dyn), pinned=pinned, dyn_index=dyn_index)
        k = physics.k_soft * mesh.stiffness
        c = spring_damping(k, self._substep_dt, physics.relax_time)
        for (i, j), rest, k_ij, c_ij in zip(mesh.springs, mesh.rest, k, c):
            a, b = bodies[i], bodies[j]
            if pinned[i] and pinned[j]:
                soft.springs.append(None)     # both ends held by fixed terrain: nothing to simulate
                continue
            spring = pymunk.DampedSpring(a, b, (0, 0), (0, 0), float(rest), float(k_ij), float(c_ij))
            spring.collide_bodies = False
            space.add(spring)
            soft.springs.append(spring)
        if not robot:
            soft.surface = ObjectSurface(soft, bodies, physics.point_radius, self._anchor)
        return soft

    def _add_rigid(self, box) -> RigidObject:
        x0, y0, x1, y1 = box
        w, h = x1 - x0, y1 - y0
        n_points = (round(w / VOXEL) + 1) * (round(h / VOXEL) + 1)
        mass = POINT_MASS * n_points      # same mass as EvoGym's rigid voxel block
        body = pymunk.Body(mass, pymunk.moment_for_box(mass, (w, h)))
        body.position = ((x0 + x1) / 2, (y0 + y1) / 2)
        self.space.add(body)
        self._bodies.append(body)
        r = self.physics.point_radius
        self._add_box(body, box, r, CAT_RIGID_T, CAT_TERRAIN)      # touches terrain at its surface
        self._add_box(body, box, -r, CAT_RIGID_P, CAT_POINTS)      # points touch its surface
        obj = RigidObject(body=body, size=(w, h), index=self._n_dyn)
        self._n_dyn += 1
        return obj

    # ---- stepping ----------------------------------------------------------------------------------
    @property
    def n_actuators(self) -> int:
        return self.robot.mesh.n_actuators

    @property
    def dynamic_bodies(self) -> list:
        """The pymunk bodies of the state's rows, in order."""
        return self._bodies

    @property
    def friction_shapes(self) -> list:
        """The Chipmunk shapes of the moving mesh points (their rows: ``friction_rows``)."""
        return self._friction_shapes

    @property
    def friction_rows(self) -> np.ndarray:
        return self._friction_rows

    @property
    def n_dynamic(self) -> int:
        return self._n_dyn

    def step(self, action: np.ndarray) -> None:
        """Advance one env step with ``action`` (already clipped to [0.6, 1.6], one per actuator), as a batch of one."""
        if self.batch is None:
            WorldBatch([self])
        if len(self.batch.worlds) != 1:
            raise RuntimeError('this world is stepped by its batch of several worlds: call WorldBatch.step')
        self.batch.step([action])

    def view(self, state: np.ndarray) -> None:
        """Take ``state`` (this world's rows of its batch's state after a step) as the world's state."""
        self.state = state
        self.pos, self.vel = state[:, :2], state[:, 2:]
        for obj in self.rigid:            # rigid bodies: the state has their centre; the angle is read directly
            obj.angle = obj.body.angle

    # ---- views -------------------------------------------------------------------------------------
    def robot_pos(self) -> np.ndarray:
        return self.pos[self.robot.sl]

    def robot_vel(self) -> np.ndarray:
        return self.vel[self.robot.sl]

    def mesh_points(self, soft: SoftBody) -> np.ndarray:
        """All points of a soft body, pinned ones included (for rendering)."""
        out = soft.mesh.points.copy()
        moving = soft.dyn_index >= 0
        out[moving] = self.pos[soft.dyn_index[moving]]
        return out

    def push_robot(self, velocity) -> None:
        """Set every robot point's velocity (tests and demos: an external shove)."""
        v = (float(velocity[0]), float(velocity[1]))
        for b in self._bodies[self.robot.sl]:
            b.velocity = v
        if self.batch is None:
            WorldBatch([self])
        self.batch.reload(self)

    def max_strain(self) -> float:
        """Largest |length / initial length - 1| over the robot's edges: EvoGym holds them within 0.25;
        a mesh torn apart by an unstable step shows far more."""
        mesh, pos = self.robot.mesh, self.robot_pos()
        d = pos[mesh.springs[:, 0]] - pos[mesh.springs[:, 1]]
        return float(np.abs(np.sqrt(np.einsum('ij,ij->i', d, d)) / mesh.rest - 1.0).max())

    def finite(self) -> bool:
        return bool(np.isfinite(self.pos).all() and np.isfinite(self.vel).all())


class _WorldGroup:
    """Worlds of one terrain stepped together, a group of a :class:`WorldBatch`: every world's bodies are rows of one
    state array (each space read and written in one C call), and the model's rules (:class:`EdgeLimits`,
    :class:`LimitFriction`, :class:`SelfContact`, :class:`TerrainCorners`, the friction and the actuation) run
    once over all the group's rows.  ``state``: the rows of the group's worlds after the last step (world k's from
    ``first[k]``), a view of the batch's state."""

    def __init__(self, worlds: list, state: np.ndarray):
        self.worlds, self.physics = worlds, worlds[0].physics
        self._substep_dt = ENV_DT / self.physics.substeps
        self.first = np.cumsum([0] + [w.n_rows for w in worlds])[:-1]
        self._first_rows = self.first.tolist()
        n_rows = sum(w.n_rows for w in worlds)
        self._rows = np.zeros((n_rows, 4))              # what every substep reads and writes
        self.row_world = np.repeat(np.arange(len(worlds)), [w.n_rows for w in worlds])
        self._changed = np.zeros(len(worlds), dtype=bool)
        self._limits = EdgeLimits([(soft, f) for w, f in zip(worlds, self.first) for soft in (w.robot, *w.objects)],
                                  n_rows)
        self._limit_friction = LimitFriction(self.physics.friction_per_speed, self._substep_dt, n_rows, len(worlds))
        robots = [(w.robot, f) for w, f in zip(worlds, self.first)]
        self._self_contact = SelfContact(robots, self.physics.contact_restitution, n_rows)
        self._terrain_corners = TerrainCorners(robots, worlds[0].terrain_corners, self._substep_dt)
        self._friction_rows = np.concatenate([w.friction_rows + f for w, f in zip(worlds, self.first)])
        self._friction_mu = np.zeros(len(self._friction_rows))
        self._actuation(worlds)
        self._first_shape = np.cumsum([0] + [len(w.friction_shapes) for w in worlds])
        self._spaces = [None] * len(worlds)
        self._io, self._contacts = chipmunk_io.StateRows(self._rows), chipmunk_io.ContactRows()
        self._act_springs = [spring for w in worlds for spring in w.act_springs]
        self._friction_shapes = [shape for w in worlds for shape in w.friction_shapes]
        for k, world in enumerate(worlds):
            self._attach(k, world)
        self._limit_friction.sort()
        self._io.check(self._spaces)
        self._rows[:] = state[:] = np.concatenate([w.start_rows for w in worlds])
        self.state = state
        self._view()

    def _actuation(self, worlds) -> None:
        """Each actuated edge's rest length = initial length x the mean of the actions of the one or two actuators
        that drive it (an edge is shared by two voxels at most): its drivers as indices into all the worlds' actions
        put end to end, with weights 1 and 0, or 1/2 and 1/2."""
        driver, weight, rest = [], [], []
        first_action = 0
        for world in worlds:
            mesh = world.robot.mesh
            for row in mesh.act_matrix:
                (on,) = np.nonzero(row)
                driver.append([first_action + on[0], first_action + on[-1]])
                weight.append([row[on[0]], row[on[-1]]] if len(on) == 2 else [row[on[0]], 0.0])
            rest.append(mesh.rest[mesh.act_springs])
            first_action += world.n_actuators
        (self._driver_a, self._driver_b) = np.array(driver, dtype=np.int64).reshape(-1, 2).T.copy()
        (self._weight_a, self._weight_b) = np.array(weight, dtype=float).reshape(-1, 2).T.copy()
        self._act_rest = np.concatenate(rest)
        self._first_spring = np.cumsum([0] + [len(w.act_springs) for w in worlds])

    def _attach(self, k: int, world: 'World') -> None:
        """World ``k``'s space, readers, springs and shapes in the batch's tables, its start state in the batch's."""
        self._spaces[k] = world.space._space
        self._limit_friction.index(k, world, self.first[k])
        self._act_springs[self._first_spring[k]:self._first_spring[k + 1]] = world.act_springs
        self._friction_shapes[self._first_shape[k]:self._first_shape[k + 1]] = world.friction_shapes

    def replace(self, k: int, world: 'World') -> None:
        """World ``k`` of the group is ``world`` from now on (checked by the batch)."""
        self.worlds[k] = world
        self._attach(k, world)
        self._limit_friction.sort()
        first = self.first[k]
        self.state[first:first + world.n_rows] = world.start_rows
        world.view(self.state[first:first + world.n_dynamic])

    def reload(self, world: 'World') -> None:
        """Read ``world``'s space again (after its bodies were changed from outside a step)."""
        k = self.worlds.index(world)
        first = self.first[k]
        self._io.read(self._spaces)
        self.state[first:first + world.n_rows] = self._rows[first:first + world.n_rows]
        world.view(self.state[first:first + world.n_dynamic])

    def step(self, actions, out: np.ndarray) -> None:
        """Advance every world one env step (``actions`` as :meth:`WorldBatch.step`'s, the group's); the new state
        into ``out``, the group's rows of the batch's new state."""
        physics, rows, changed, row_world = self.physics, self._rows, self._changed, self.row_world
        # Each mesh point's friction coefficient for this step: ``friction + friction_per_speed x speed``.  EvoGym's
        # contact pushes a point out of a voxel in short kicks and drags it by 1200 v_t while it is inside, so that
        # over time the tangential force is about 0.1 x load x sliding speed (viscous, and proportional to the load
        # like Coulomb friction); Chipmunk's friction with this coefficient is that force, as long as it does not
        # stop the point within a substep.
        mu = kernels.friction_coefficients(self.state, self._friction_rows, physics.friction,
                                           physics.friction_per_speed, self._friction_mu)
        set_friction = chipmunk_io.set_friction
        for shape, mu_i in zip(self._friction_shapes, mu.tolist()):
            set_friction(shape, mu_i)
        action = actions[0] if len(actions) == 1 else np.concatenate(actions)
        drive = self._weight_a * action[self._driver_a] + self._weight_b * action[self._driver_b]
        set_rest_length = chipmunk_io.set_rest_length
        for spring, rest in zip(self._act_springs, (self._act_rest * drive).tolist()):
            set_rest_length(spring, rest)
        self._self_contact.prepare(self.state)
        self._terrain_corners.prepare(self.state)
        for world in self.worlds:
            for soft in world.objects:
                soft.surface.follow(world.mesh_points(soft))
        spaces, io, dt, space_step = self._spaces, self._io, self._substep_dt, chipmunk_io.space_step
        limits, contacts, limit_friction = self._limits, self._contacts, self._limit_friction
        alone = len(spaces) == 1         # then the rules' own answers say which worlds they changed
        for _ in range(physics.substeps):
            for space in spaces:
                space_step(space, dt)
            io.read(spaces)
            changed.fill(False)
            moved = limits.apply(rows, row_world, changed)
            if moved:
                limit_friction.apply(rows, limits.moves,
                                     *contacts.read(spaces if alone else [spaces[k] for k in _flagged(changed)]))
            moved |= self._self_contact.apply(rows, row_world, changed)
            moved |= self._terrain_corners.apply(rows, row_world, changed)
            if moved:
                for k in ((0,) if alone else _flagged(changed)):
                    io.write(spaces[k], self._first_rows[k])
        out[:] = rows                     # a copy: the next step's reads overwrite ``rows``
        self.state = out
        for world in self.worlds:
            world.time += ENV_DT
        self._view()

    def _view(self) -> None:
        for world, first in zip(self.worlds, self._first_rows):
            world.view(self.state[first:first + world.n_dynamic])


class WorldBatch:
    """K worlds of one terrain (one task) advanced together: the same body or different bodies, each with its own
    actions.  Each world keeps its own Chipmunk space, so that nothing of one can touch another and a world's
    trajectory is, bit for bit, what it is alone (Chipmunk's solver visits a space's contacts in an order that
    depends on everything in the space); the per-world Python around Chipmunk's step runs once per group of worlds
    instead (:class:`_WorldGroup`).  A group holds consecutive worlds of at most ``group_rows`` bodies in all (one
    world at least): its substeps visit only its own spaces, whose memory stays in the CPU's caches, where
    interleaving the substeps of many large worlds made Chipmunk's own step up to 3x slower
    (``bench_sim --batch``, docs/simulator.md).

    ``state`` (the rows of every body of every world; world k's from ``first[k]``) is a fresh array after each
    step, and each world's ``state`` a view of its dynamic rows of it.
    """

    def __init__(self, worlds, group_rows: int = GROUP_ROWS):
        worlds = list(worlds)
        if not worlds:
            raise ValueError('a WorldBatch needs at least one world')
        for world in worlds:
            if world.batch is not None:
                raise ValueError('a world belongs to one batch at most')
            if world.physics != worlds[0].physics:
                raise ValueError('the worlds of a batch must share one Physics')
            if not _same_terrain(world, worlds[0]):
                raise ValueError('the worlds of a batch must share one terrain (one task)')
        self.worlds, self.physics = worlds, worlds[0].physics
        self.first = np.cumsum([0] + [w.n_rows for w in worlds])[:-1]
        self._n_rows = sum(w.n_rows for w in worlds)
        self._spans, start, rows = [], 0, 0          # each group's worlds [start, stop)
        for k, world in enumerate(worlds):
            if k > start and rows + world.n_rows > group_rows:
                self._spans.append((start, k))
                start, rows = k, 0
            rows += world.n_rows
        self._spans.append((start, len(worlds)))
        self._row_spans = [(int(self.first[lo]), int(self.first[hi]) if hi < len(worlds) else self._n_rows)
                           for lo, hi in self._spans]
        self.state = np.zeros((self._n_rows, 4))
        self._groups = [_WorldGroup(worlds[lo:hi], self.state[a:b]) for (lo, hi), (a, b) in
                        zip(self._spans, self._row_spans)]
        for world in worlds:
            world.batch = self

    def _group_of(self, k: int) -> tuple:
        """(group, index in it) of world ``k``."""
        for group, (lo, hi) in zip(self._groups, self._spans):
            if lo <= k < hi:
                return group, k - lo
        raise IndexError(k)

    def step(self, actions) -> None:
        """Advance every world one env step; ``actions[k]`` is world k's (float64, already clipped to [0.6, 1.6],
        one per actuator)."""
        if len(actions) != len(self.worlds):
            raise ValueError(f'{len(actions)} actions for {len(self.worlds)} worlds')
        state = np.empty((self._n_rows, 4))
        for group, (lo, hi), (a, b) in zip(self._groups, self._spans, self._row_spans):
            group.step(actions[lo:hi], state[a:b])
        self.state = state

    def replace(self, k: int, world: World) -> None:
        """World ``k`` is ``world`` from now on (its episode starts again: a new world of the same body and task)."""
        old = self.worlds[k]
        if world.batch is not None:
            raise ValueError('a world belongs to one batch at most')
        if (world.n_rows != old.n_rows or world.physics != self.physics or not _same_terrain(world, old)
                or not np.array_equal(world.robot.mesh.points, old.robot.mesh.points)
                or not np.array_equal(world.robot.mesh.voxel_types, old.robot.mesh.voxel_types)):
            raise ValueError('a world of a batch is replaced only by a world of the same body, task and physics')
        group, i = self._group_of(k)
        group.replace(i, world)
        old.batch, world.batch = None, self
        self.worlds[k] = world

    def reload(self, world: World) -> None:
        """Read ``world``'s space again (after its bodies were changed from outside a step)."""
        group, _ = self._group_of(self.worlds.index(world))
        group.reload(world)


def _flagged(flags: np.ndarray) -> list:
    """The indices where ``flags`` is True (np.flatnonzero's Python wrapper costs more, at these sizes)."""
    return [k for k, flag in enumerate(flags.tolist()) if flag]


def _same_terrain(a: World, b: World) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a.terrain_corners, b.terrain_corners))


def _floor_friction(arbiter, space, data) -> None:
    arbiter.friction = FLOOR_FRICTION


def libm(fn, x) -> np.ndarray:
    """``fn`` (a function of the ``math`` module) of each element of ``x``.  Used where a fitness depends on a
    transcendental function: numpy's vector loops for sin, log1p, arccos and others round otherwise on CPUs with
    AVX-512 (numpy issue 23523), the C library's scalar functions alike on every x86-64 CPU with FMA, so the
    same seed gives the same fitness on either (docs/evaluator.md, "Determinism")."""
    x = np.asarray(x, dtype=float)
    return np.array([fn(v) for v in x.ravel().tolist()]).reshape(x.shape)


def spring_damping(k, substep_dt: float, relax_time: float):
    """Damping of a spring of stiffness ``k`` between two unit masses such that, in Chipmunk's step
    (spring impulse k x h, then the relative velocity kept with factor d = exp(-c h / m)), the gap x
    closes at the rate x / relax_time: the creep velocity v = k x h d / (m (1 - d)) gives
    d = 1 / (1 + k h relax_time / m), whatever k.  EvoGym's springs behave so (each substep resets
    the rest length to 0.6 % of the way to the goal; the full stiffness within the substep acts as
    damping), with nearly the same time for every stiffness."""
    m = POINT_MASS / 2.0                  # reduced mass of two unit masses
    return m / substep_dt * libm(math.log1p, np.asarray(k) * substep_dt * relax_time / m)
