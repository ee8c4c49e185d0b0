"""Voxel soft-body simulator with EvoGym's semantics, on pymunk (Chipmunk2D).

Model (EvoGym's, see shared/TASKS.md "EvoGym's physics"):

* a point mass at every voxel corner, shared by neighbouring voxels;
* a damped spring on each voxel's 4 edges and 2 diagonals (an edge shared by two
  voxels is one spring: stiffness the mean of the two voxels', travel limit the
  tighter of the two);
* rigid voxels are stiffer than soft ones and their edges are held within +-3 % of
  their initial length (+-25 % for the others);
* a horizontal actuator drives its top and bottom edges, a vertical one its left
  and right edges: rest length = initial length x action (mean over the actuators
  sharing that edge), action in [0.6, 1.6].

Route: every point mass is a pymunk ``Body`` (infinite moment: points do not spin)
carrying a ``Circle`` for contacts; edges are ``DampedSpring`` (Hookean force plus
Chipmunk's exponential, unconditionally stable damping) and ``SlideJoint`` (the
EvoGym travel limit, a hard constraint).  Chipmunk's C solver does the per-substep
work, Python only sets the actuated rest lengths once per env step and reads all
positions/velocities with one ``pymunk.batch`` call, so an env step costs a few
tens of microseconds.

Contacts: a point's circle has radius ``POINT_RADIUS``; fixed terrain (and the
robot-facing shape of a rigid object) is inset by that radius, so a point touches
terrain exactly at the true voxel surface.  Two simulated bodies touch at a
distance of 2 x ``POINT_RADIUS``.  Points of one body do not collide with each
other (one Chipmunk group per body; EvoGym does have self-collision).

Units are EvoGym's: one voxel is 0.1 long, point mass 1.0, gravity 110, one env
step is 0.003 s of simulated time, so rewards, thresholds and velocities come out
on EvoGym's scale.  This module imports no gymnasium and no ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymunk
import pymunk.batch
from pymunk._chipmunk_cffi import lib as _cp

from pgde_core import H_ACT, RIGID, SOFT, V_ACT

# ---- constants (each in one place; EvoGym's value where it has one) -----------------------------------
VOXEL = 0.1                 # EvoGym: one voxel is 0.1 long
POINT_MASS = 1.0            # EvoGym: 1.0 at every voxel corner
GRAVITY = 110.0             # EvoGym: -110 per unit mass
DRAG = 0.1                  # EvoGym: drag -0.1 v  -> pymunk keeps exp(-0.1) of velocity per second
ENV_DT = 0.003              # EvoGym: one env step = 0.003 s (30 x 1e-4 s there)
SUBSTEPS = 2                # ours: 2 x 1.5e-3 s; stable for K_SOFT below (h * omega_max ~ 1.6, damped)
SOLVER_ITERATIONS = 4       # Chipmunk iterations: contacts and rigid travel limits hold (more: no change)
K_SOFT = 1.0e5              # soft edge stiffness: a 5-voxel tower sags ~5 % under gravity 110
# EvoGym's ratios: edges rigid : actuator : soft = 1.7 : 1.2 : 1; diagonals are rigid 1/2, soft 1/4,
# actuator 1/2 of the voxel's edge stiffness.
EDGE_STIFFNESS = {RIGID: 1.7 * K_SOFT, SOFT: 1.0 * K_SOFT, H_ACT: 1.2 * K_SOFT, V_ACT: 1.2 * K_SOFT}
DIAGONAL_RATIO = {RIGID: 0.5, SOFT: 0.25, H_ACT: 0.5, V_ACT: 0.5}
# Spring damping as a fraction of critical damping of one spring between two unit masses.  EvoGym's
# springs are undamped at 1e-4 s substeps; at our 15x larger substep some damping keeps nodes quiet.
DAMPING_RATIO = 0.5
TRAVEL_LIMIT = {RIGID: 0.03, SOFT: 0.25, H_ACT: 0.25, V_ACT: 0.25}   # EvoGym: +-3 % rigid, +-25 % others
# Travel limits up to this one are hard (a SlideJoint: rigid voxels); wider ones (soft, actuator) are
# held by the spring alone and actuated targets are clipped to them -- a SlideJoint per edge would
# cost ~40 % more solver time for limits the springs rarely reach.
HARD_LIMIT_MAX = 0.05
ACTION_LOW, ACTION_HIGH = 0.6, 1.6   # EvoGym's actuation range (target length ratio)
POINT_RADIUS = 0.035        # contact radius of a point: 2r < 0.1 so a point cannot slip between two
#                             neighbouring points of another body, 2r > 0.06 (edge at 0.6 x) irrelevant
#                             since a body's own points never collide.
FRICTION = 0.8              # Coulomb friction, point on terrain (Chipmunk multiplies both shapes')
CONTACT_CORRECTION = 0.2    # fraction of a penetration / joint error removed per substep
COLLISION_SLOP = 0.002      # allowed overlap (0.02 voxel) before position correction kicks in

# Collision categories: points (robot and soft objects) hit terrain, each other and rigid objects;
# a rigid object has one shape for terrain (expanded by r) and one for points (inset by r).
CAT_TERRAIN, CAT_POINTS, CAT_RIGID_T, CAT_RIGID_P = 1, 2, 4, 8

_SUBSTEP_DT = ENV_DT / SUBSTEPS
_BIAS = (1.0 - CONTACT_CORRECTION) ** (1.0 / _SUBSTEP_DT)   # Chipmunk: error left after 1 s


@dataclass
class Mesh:
    """The point masses and springs of a voxel grid (row 0 on top), before it enters a Space.

    ``points`` (P, 2) are world positions, ordered row-major from the top-left corner.
    ``springs`` (S, 2) point indices; ``rest`` initial lengths; ``stiffness``; ``limit`` travel limits.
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
    index = {}

    def point(r, c):                      # corner (r, c): r = 0 is the top edge of row 0
        if (r, c) not in index:
            index[(r, c)] = len(index)
        return index[(r, c)]

    cells = [(r, c) for r in range(rows) for c in range(cols) if grid[r, c]]
    # corners first, in row-major corner order, so point order does not depend on the voxel scan
    for r, c in sorted({(r + dr, c + dc) for r, c in cells for dr in (0, 1) for dc in (0, 1)}):
        point(r, c)
    actuator_id = {cell: i for i, cell in enumerate(cl for cl in cells if grid[cl] in (H_ACT, V_ACT))}

    edges = {}                            # (i, j) -> list of (voxel type, is_diagonal, driving actuator)
    voxels = []
    for r, c in cells:
        t = int(grid[r, c])
        tl, tr, br, bl = point(r, c), point(r, c + 1), point(r + 1, c + 1), point(r + 1, c)
        voxels.append((tl, tr, br, bl))
        act = actuator_id.get((r, c))
        for i, j, kind in ((tl, tr, 'h'), (bl, br, 'h'), (tl, bl, 'v'), (tr, br, 'v'), (tl, br, 'd'),
                           (tr, bl, 'd')):
            drives = act if (t == H_ACT and kind == 'h') or (t == V_ACT and kind == 'v') else None
            edges.setdefault((min(i, j), max(i, j)), []).append((t, kind == 'd', drives))

    inv = {v: k for k, v in index.items()}
    points = np.array([(x0 + c * VOXEL, y0 + (rows - r) * VOXEL) for r, c in (inv[i] for i in range(len(inv)))])
    springs, stiffness, limit, act_rows = [], [], [], []
    for n, ((i, j), users) in enumerate(edges.items()):
        springs.append((i, j))
        stiffness.append(np.mean([EDGE_STIFFNESS[t] * (DIAGONAL_RATIO[t] if diag else 1.0)
                                  for t, diag, _ in users]))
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


@dataclass
class SoftBody:
    """A mesh living in a Space: ``sl`` is its slice of the dynamic-body state arrays."""
    mesh: Mesh
    sl: slice
    pinned: np.ndarray                    # bool per point: fixed in the world (static body)
    dyn_index: np.ndarray                 # per point: row in the state arrays, or -1 when pinned
    springs: list = field(default_factory=list)


@dataclass
class RigidObject:
    """A rigid voxel block simulated as one pymunk body (EvoGym: rigid voxels, +-3 %)."""
    body: pymunk.Body
    size: tuple                           # (width, height) in world units
    index: int                            # row in the state arrays
    angle: float = 0.0


class World:
    """One simulated scene: static terrain boxes, a robot and the task's objects.

    ``terrain_boxes``: (x0, y0, x1, y1) world-unit boxes of fixed terrain.
    ``soft_objects``: list of (grid, origin, pinned_mask or None) for simulated soft/rigid-voxel meshes.
    ``rigid_objects``: list of (x0, y0, x1, y1) boxes simulated as rigid bodies.
    After :meth:`step`, ``state`` (N, 4) holds x, y, vx, vy of every dynamic point / rigid body (robot
    rows at ``robot.sl``); ``pos`` and ``vel`` are its two halves.
    """

    def __init__(self, robot: np.ndarray, start_voxel: tuple, terrain_boxes=(), soft_objects=(),
                 rigid_objects=()):
        self.space = space = pymunk.Space()
        space.gravity = (0.0, -GRAVITY)
        space.damping = math.exp(-DRAG)
        space.iterations = SOLVER_ITERATIONS
        space.collision_slop = COLLISION_SLOP
        space.collision_bias = _BIAS
        self._n_dyn = 0
        self._bodies = []                 # dynamic bodies, in state-array order
        self._group = 0

        for x0, y0, x1, y1 in terrain_boxes:
            self._add_box(space.static_body, (x0, y0, x1, y1), -POINT_RADIUS, CAT_TERRAIN,
                          CAT_POINTS | CAT_RIGID_T)

        self.objects = [self._add_mesh(build_mesh(g, o), pins) for g, o, pins in soft_objects]
        self.rigid = [self._add_rigid(box) for box in rigid_objects]

        sx, sy = start_voxel[0] * VOXEL, start_voxel[1] * VOXEL
        mesh = build_mesh(robot, (sx, sy))
        if self.objects and _min_distance(mesh.points, np.concatenate([o.mesh.points for o in self.objects])) \
                < 2 * POINT_RADIUS:
            # starting on a simulated object (BridgeWalker's deck): rest on it instead of inside it
            mesh = build_mesh(robot, (sx, sy + 2 * POINT_RADIUS))
        self.robot = self._add_mesh(mesh, None)
        self._robot_bodies = self._bodies[self.robot.sl]
        self._act_springs = [self.robot.springs[i]._constraint for i in mesh.act_springs]
        self._act_rest = mesh.rest[mesh.act_springs]
        self._act_matrix = mesh.act_matrix
        # EvoGym holds an actuated edge within its travel limit: the target length is clipped to it
        self._act_low, self._act_high = 1.0 - mesh.limit[mesh.act_springs], 1.0 + mesh.limit[mesh.act_springs]

        self._buf = pymunk.batch.Buffer()
        self._fields = pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.VELOCITY
        self._view = self._view_ptr = None
        space.step(0.0)                   # once through pymunk: it checks every body's mass/moment
        self._cp_space = space._space
        self.time = 0.0
        self._read()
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

    def _add_mesh(self, mesh: Mesh, pinned) -> SoftBody:
        space = self.space
        self._group += 1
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
            shape = pymunk.Circle(b, POINT_RADIUS)
            shape.friction = FRICTION
            shape.filter = pymunk.ShapeFilter(group=self._group, categories=CAT_POINTS,
                                              mask=CAT_TERRAIN | CAT_POINTS | CAT_RIGID_P)
            space.add(b, shape)
            bodies.append(b)
        soft = SoftBody(mesh=mesh, sl=slice(start, self._n_dyn), pinned=pinned, dyn_index=dyn_index)
        c_crit = 2.0 * np.sqrt(mesh.stiffness * POINT_MASS / 2.0)   # reduced mass of two unit masses
        for (i, j), rest, k, c, lim in zip(mesh.springs, mesh.rest, mesh.stiffness, DAMPING_RATIO * c_crit,
                                           mesh.limit):
            a, b = bodies[i], bodies[j]
            if pinned[i] and pinned[j]:
                soft.springs.append(None)     # both ends held by fixed terrain: nothing to simulate
                continue
            spring = pymunk.DampedSpring(a, b, (0, 0), (0, 0), float(rest), float(k), float(c))
            space.add(spring)
            if lim <= HARD_LIMIT_MAX:
                slide = pymunk.SlideJoint(a, b, (0, 0), (0, 0), float(rest * (1 - lim)), float(rest * (1 + lim)))
                slide.error_bias = _BIAS
                space.add(slide)
            soft.springs.append(spring)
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
        self._add_box(body, box, POINT_RADIUS, CAT_RIGID_T, CAT_TERRAIN)     # touches terrain at its surface
        self._add_box(body, box, -POINT_RADIUS, CAT_RIGID_P, CAT_POINTS)     # points touch its surface
        obj = RigidObject(body=body, size=(w, h), index=self._n_dyn)
        self._n_dyn += 1
        return obj

    # ---- stepping ----------------------------------------------------------------------------------
    @property
    def n_actuators(self) -> int:
        return self.robot.mesh.n_actuators

    def step(self, action: np.ndarray) -> None:
        """Advance one env step with ``action`` (already clipped to [0.6, 1.6], one per actuator)."""
        ratio = np.minimum(np.maximum(self._act_matrix @ action, self._act_low), self._act_high)
        for spring, rest in zip(self._act_springs, (self._act_rest * ratio).tolist()):
            _set_rest_length(spring, rest)
        for _ in range(SUBSTEPS):
            _space_step(self._cp_space, _SUBSTEP_DT)
        self.time += ENV_DT
        self._read()

    def _read(self) -> None:
        self._buf.clear()
        pymunk.batch.get_space_bodies(self.space, self._fields, self._buf)
        # Dynamic bodies come first, in the order they were added (statics follow).  The batch array
        # keeps its memory across clear(), so the numpy view is made once (again only if it moved);
        # the state is copied because the next read overwrites that memory.
        if self._view is None or self._buf._float_arr.arr != self._view_ptr:
            self._view_ptr = self._buf._float_arr.arr
            self._view = np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(-1, 4)[:self._n_dyn]
        self.state = self._view.copy()
        self.pos, self.vel = self.state[:, :2], self.state[:, 2:]
        for obj in self.rigid:            # rigid bodies: batch gives their centre; angle read directly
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
        for b in self._robot_bodies:
            b.velocity = v
        self._read()

    def finite(self) -> bool:
        return bool(np.isfinite(self.pos).all() and np.isfinite(self.vel).all())


# pymunk's DampedSpring.rest_length property costs ~0.7 us (a Python frame around this C setter);
# an env step sets every actuated spring, so call Chipmunk directly (~0.15 us).
_set_rest_length = _cp.cpDampedSpringSetRestLength
# Likewise Space.step's Python wrapper (body checks, post-step callbacks: none used here) costs more
# than a small step itself; World calls pymunk's Space.step once, then Chipmunk's directly.
_space_step = _cp.cpSpaceStep


def _min_distance(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min())
