"""The loops that run after every Chipmunk substep (sim.EdgeLimits, LimitFriction, SelfContact,
TerrainCorners), and the points' friction once per env step (sim.WorldBatch), compiled with numba.

Each substep touches a few hundred numbers; in numpy that is a dozen or more calls of ~1 us each per rule,
most of an env step's time, so the rules are written here as plain loops over edges and (point, voxel)
pairs.  The classes in sim.py hold the data and say what each rule means; these functions only compute it.
Sums run in a fixed order (edge by edge, pair by pair), so a result does not depend on the BLAS build.
``cache=True``: compiled once per install (a few seconds), then loaded.

Each runs once over all the worlds of a batch (sim.WorldBatch): ``block`` (or ``state``) is the batch's state
array, x, y, vx, vy of every body of every world, changed in place, and every index is a row of it; worlds
share no row, and each world's items are taken in the order they would be alone, so that a world's result does
not depend on the batch it is in. ``row_world`` maps a row to its world, and ``changed`` (one flag per world)
is set where a rule changed a world's state (the batch writes back only those). A voxel's corners are
clockwise, edge k runs from corner k to corner k + 1, and "inwards" of a point and an edge is (point - start)
x edge, > 0 when the point is on the voxel's side.
"""

import numba
import numpy as np

_jit = numba.njit(cache=True)


@_jit
def limits(state, ends, fixed, low, high, half_share, move, count, row_world, changed):
    """EdgeLimits: every edge (point rows ``ends`` (E, 2), -1 for a pinned end at ``fixed`` (E, 2, 2))
    longer than ``high`` or shorter than ``low`` has its ends moved towards or away from each other by
    ``half_share`` of the excess each; a point at several such edges takes the mean of their moves.
    ``move`` (N, 2) is left holding the move of every point (zero where none); ``count`` (N,) is zeroed
    scratch, left zeroed.  True if any point moved; ``changed[row_world[row]]`` is set for every row moved."""
    move[:] = 0.0
    moved = False
    for e in range(len(ends)):
        i, j = ends[e, 0], ends[e, 1]
        ax, ay = (state[i, 0], state[i, 1]) if i >= 0 else (fixed[e, 0, 0], fixed[e, 0, 1])
        bx, by = (state[j, 0], state[j, 1]) if j >= 0 else (fixed[e, 1, 0], fixed[e, 1, 1])
        dx, dy = ax - bx, ay - by
        length = np.sqrt(dx * dx + dy * dy)
        excess = length - min(max(length, low[e]), high[e])
        if excess != 0.0:
            f = half_share[e] * excess / length
            if i >= 0:
                move[i, 0] += dx * f
                move[i, 1] += dy * f
                count[i] += 1.0
            if j >= 0:
                move[j, 0] -= dx * f
                move[j, 1] -= dy * f
                count[j] += 1.0
            moved = True
    if moved:
        for p in range(len(count)):
            if count[p] > 0.0:
                move[p, 0] /= -count[p]
                move[p, 1] /= -count[p]
                state[p, 0] += move[p, 0]
                state[p, 1] += move[p, 1]
                count[p] = 0.0
                changed[row_world[p]] = True
    return moved


@_jit
def friction_coefficients(state, rows, at_rest, per_speed, out):
    """WorldBatch.step's friction coefficient of each moving mesh point (state rows ``rows``), once per env step:
    ``at_rest`` + ``per_speed`` x the point's speed, into ``out``."""
    for k in range(len(rows)):
        vx, vy = state[rows[k], 2], state[rows[k], 3]
        out[k] = at_rest + per_speed * np.sqrt(vx * vx + vy * vy)
    return out


@_jit
def limit_friction(state, move, inv_mass, body_ids, rows, a_ids, b_ids, impulses, starts, per_speed, substep_dt):
    """LimitFriction: for every contact (bodies ``a_ids``/``b_ids``, (C,) Chipmunk ids; ``impulses`` (C, 4):
    total impulse x, y and normal x, y of the substep just stepped) whose bodies moved apart along it by the
    travel limits (``move`` (N, 2), by state row), the friction impulse that a tangential speed of that move
    over the substep meets, ``per_speed`` x speed x normal impulse / ``substep_dt``, against the move: each
    body's velocity changes by it times its ``inv_mass`` (N,), in opposite directions.  ``body_ids`` (sorted)
    and ``rows`` map Chipmunk ids to state rows; a body not in it (terrain, the surface anchor) does not move.
    The contacts come in segments, one per world (``starts``: each segment's first contact, then the end).
    Chipmunk lists a world's contacts in the order of a hash of memory addresses, which differs from run to
    run, and a body in several contacts sums their impulses: so each segment is applied in an order of its
    contacts' own values (:func:`_contact_order`), which makes the sums, and the run, the same every time.  True
    if any velocity changed."""
    n = len(a_ids)
    row_a, row_b = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    for c in range(n):
        row_a[c], row_b[c] = _row(body_ids, rows, a_ids[c]), _row(body_ids, rows, b_ids[c])
    kicked = False
    for segment in range(len(starts) - 1):
        first = starts[segment]
        for c in _contact_order(row_a[first:starts[segment + 1]], row_b[first:starts[segment + 1]],
                                impulses[first:starts[segment + 1]]):
            kicked |= _kick(state, move, inv_mass, row_a[first + c], row_b[first + c], impulses[first + c],
                            per_speed, substep_dt)
    return kicked


@_jit
def _kick(state, move, inv_mass, ra, rb, impulse, per_speed, substep_dt):
    """One contact of :func:`limit_friction` (``impulse``: its row of impulses); True if it kicked."""
    if ra < 0 and rb < 0:
        return False
    nx, ny = impulse[2], impulse[3]
    tx, ty = -ny, nx
    d_t = 0.0
    if ra >= 0:
        d_t += move[ra, 0] * tx + move[ra, 1] * ty
    if rb >= 0:
        d_t -= move[rb, 0] * tx + move[rb, 1] * ty
    normal_impulse = abs(impulse[0] * nx + impulse[1] * ny)
    if d_t == 0.0 or normal_impulse == 0.0:
        return False
    kick = -per_speed * d_t * normal_impulse / substep_dt
    if ra >= 0:
        state[ra, 2] += kick * tx * inv_mass[ra]
        state[ra, 3] += kick * ty * inv_mass[ra]
    if rb >= 0:
        state[rb, 2] -= kick * tx * inv_mass[rb]
        state[rb, 3] -= kick * ty * inv_mass[rb]
    return True


@_jit
def _contact_order(row_a, row_b, impulses):
    """The contacts' indices sorted by (row a, row b, impulse x, y, normal x, y): an insertion sort, as there
    are tens of them; contacts equal in all of these add the same impulses, so their order does not matter."""
    order = np.arange(len(row_a))
    for i in range(1, len(order)):
        c = order[i]
        j = i - 1
        while j >= 0 and _before(c, order[j], row_a, row_b, impulses):
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = c
    return order


@_jit
def _before(c, d, row_a, row_b, impulses):
    if row_a[c] != row_a[d]:
        return row_a[c] < row_a[d]
    if row_b[c] != row_b[d]:
        return row_b[c] < row_b[d]
    for k in range(4):
        if impulses[c, k] != impulses[d, k]:
            return impulses[c, k] < impulses[d, k]
    return False


@_jit
def _row(body_ids, rows, body_id):
    """The state row of the body with Chipmunk id ``body_id``, or -1."""
    i = np.searchsorted(body_ids, body_id)
    return rows[i] if i < len(body_ids) and body_ids[i] == body_id else -1


@_jit
def _side(ux, uy, vx, vy):
    return ux * vy - uy * vx


@_jit
def _exit_edge(block, quad, px, py, qs, entered_by):
    """Where a point (px, py) inside the voxel of corner rows ``quad`` leaves it: among the voxel's edges
    allowed by ``entered_by`` (4,) that one of the segments from the point to the points ``qs`` (m, 2)
    crosses, with that q beyond the edge (the edge the point came in by), the least deep.  Returns
    (k, depth, normal x, normal y) with the outward unit normal, or k = -1 if the point is not inside
    all four edges or no edge qualifies."""
    best_k, best_depth, nx, ny = -1, np.inf, 0.0, 0.0
    for k in range(4):
        ax, ay = block[quad[k], 0], block[quad[k], 1]
        ex, ey = block[quad[(k + 1) % 4], 0] - ax, block[quad[(k + 1) % 4], 1] - ay
        inwards = ey * (px - ax) - ex * (py - ay)
        if inwards <= 0.0:
            return -1, 0.0, 0.0, 0.0
        if not entered_by[k]:
            continue
        crossed = False
        for m in range(len(qs)):
            qx, qy = qs[m, 0], qs[m, 1]
            beyond = _side(ex, ey, qx - ax, qy - ay) > 0.0
            pqx, pqy = qx - px, qy - py
            if beyond and _side(pqx, pqy, ax - px, ay - py) * _side(pqx, pqy, ax - px + ex, ay - py + ey) < 0.0:
                crossed = True
                break
        if crossed:
            length = np.sqrt(ex * ex + ey * ey)
            depth = inwards / length
            if depth < best_depth:
                best_k, best_depth, nx, ny = k, depth, -ey / length, ex / length
    return best_k, best_depth, nx, ny


@_jit
def self_contact_candidates(block, pair_point, pair_voxel, corners, reach, out):
    """SelfContact.prepare: the (point, voxel) pairs whose point is within ``reach`` of the voxel's centre
    (the mean of its corners), written to ``out``; returns how many."""
    n = 0
    for c in range(len(pair_point)):
        p, quad = pair_point[c], corners[pair_voxel[c]]
        dx = block[p, 0] - 0.25 * (block[quad[0], 0] + block[quad[1], 0] + block[quad[2], 0] + block[quad[3], 0])
        dy = block[p, 1] - 0.25 * (block[quad[0], 1] + block[quad[1], 1] + block[quad[2], 1] + block[quad[3], 1])
        if dx * dx + dy * dy < reach * reach:
            out[n] = c
            n += 1
    return n


@_jit
def self_contact(block, candidates, pair_point, pair_voxel, corners, surface, neighbours, restitution, row_world,
                 changed):
    """SelfContact.apply over the candidate pairs: each point inside a voxel goes out through the edge it came
    in by, by 2/3 of the depth, the edge's ends back by 1/3 each (unit masses), and the normal velocity
    between the point and the edge is reversed keeping ``restitution`` of it, shared the same way.  Every
    hit is found on the positions before any push.  ``changed[row_world[point]]`` is set for each point pushed;
    True if any was."""
    hits = np.empty((len(candidates), 7))        # see _push
    qs = np.empty((neighbours.shape[1], 2))      # the candidate point's neighbours' positions
    n = 0
    for c in candidates:
        p, v = pair_point[c], pair_voxel[c]
        quad = corners[v]
        m = 0
        for q in neighbours[p]:
            if q >= 0:
                qs[m, 0], qs[m, 1] = block[q, 0], block[q, 1]
                m += 1
        k, depth, nx, ny = _exit_edge(block, quad, block[p, 0], block[p, 1], qs[:m], surface[v])
        if k < 0:
            continue
        a, b = quad[k], quad[(k + 1) % 4]
        v_in = ((block[p, 2] - 0.5 * (block[a, 2] + block[b, 2])) * nx
                + (block[p, 3] - 0.5 * (block[a, 3] + block[b, 3])) * ny)
        _record(hits, n, p, a, b, depth, min(v_in, 0.0) * -(1.0 + restitution), nx, ny)
        changed[row_world[p]] = True
        n += 1
    _push(block, hits[:n], (2.0 / 3.0, -1.0 / 3.0, -1.0 / 3.0))
    return n > 0


@_jit
def terrain_candidates(block, robot_rows, voxel_range, voxel_corners, corners, travel, out_voxel, out_corner):
    """TerrainCorners.prepare, robot by robot (robot k: rows ``robot_rows[k]`` of ``block``, its voxels
    ``voxel_range[k]`` of ``voxel_corners``): the (voxel, corner) pairs, corners sorted by x, with the corner
    within ``travel`` of the box round the voxel's corners (strictly), voxel by voxel; returns how many.  A
    first test on the box round the whole robot ends most steps."""
    n = 0
    for k in range(len(robot_rows)):
        n = _robot_terrain_candidates(block, robot_rows[k, 0], robot_rows[k, 1], voxel_range[k, 0], voxel_range[k, 1],
                                      voxel_corners, corners, travel, out_voxel, out_corner, n)
    return n


@_jit
def _robot_terrain_candidates(block, row_start, row_stop, voxel_start, voxel_stop, voxel_corners, corners, travel,
                              out_voxel, out_corner, n):
    """One robot's pairs of :func:`terrain_candidates`, written from ``n`` on; returns the new count."""
    lo_x, lo_y, hi_x, hi_y = np.inf, np.inf, -np.inf, -np.inf
    for p in range(row_start, row_stop):
        lo_x, hi_x = min(lo_x, block[p, 0]), max(hi_x, block[p, 0])
        lo_y, hi_y = min(lo_y, block[p, 1]), max(hi_y, block[p, 1])
    first = np.searchsorted(corners[:, 0], lo_x - travel)
    last = np.searchsorted(corners[:, 0], hi_x + travel)
    near = False
    for c in range(first, last):
        near |= lo_y - travel < corners[c, 1] < hi_y + travel
    if not near:
        return n
    for v in range(voxel_start, voxel_stop):
        quad = voxel_corners[v]
        lx, ly, hx, hy = np.inf, np.inf, -np.inf, -np.inf
        for k in range(4):
            x, y = block[quad[k], 0], block[quad[k], 1]
            lx, hx, ly, hy = min(lx, x), max(hx, x), min(ly, y), max(hy, y)
        for c in range(first, last):
            if lx - travel < corners[c, 0] < hx + travel and ly - travel < corners[c, 1] < hy + travel:
                out_voxel[n], out_corner[n] = v, c
                n += 1
    return n


@_jit
def terrain_corners(block, cand_voxel, cand_corner, corners, corner_ends, voxel_corners, surface, stiffness, offset,
                    damping, substep_dt, row_world, changed):
    """TerrainCorners.apply over the candidate pairs: a corner inside a voxel pushes the edge it came in by (one
    of the corner's two terrain edges crosses it) with EvoGym's penalty force, ``stiffness`` x (``offset`` +
    depth) less ``damping`` x the edge's mean speed away from the corner, never pulling; each end's velocity
    changes by half of it x ``substep_dt`` (unit masses).  Positions are left to the next substep.
    ``changed[row_world[row]]`` is set for each edge pushed; True if any was."""
    pushed = False
    for h in range(len(cand_voxel)):
        v, c = cand_voxel[h], cand_corner[h]
        quad = voxel_corners[v]
        k, depth, nx, ny = _exit_edge(block, quad, corners[c, 0], corners[c, 1], corner_ends[c], surface[v])
        if k < 0:
            continue
        a, b = quad[k], quad[(k + 1) % 4]
        # the edge goes off the corner along -n (n: the voxel's outward normal there)
        away = -0.5 * ((block[a, 2] + block[b, 2]) * nx + (block[a, 3] + block[b, 3]) * ny)
        force = max(stiffness * (offset + depth) - damping * away, 0.0)
        kick = 0.5 * force * substep_dt
        for end in (a, b):
            block[end, 2] -= kick * nx
            block[end, 3] -= kick * ny
        changed[row_world[a]] = True
        pushed = True
    return pushed


@_jit
def _record(hits, n, point, start, end, move, kick, nx, ny):
    hits[n, 0], hits[n, 1], hits[n, 2], hits[n, 3], hits[n, 4], hits[n, 5], hits[n, 6] = \
        point, start, end, move, kick, nx, ny


@_jit
def _push(block, hits, shares):
    """Apply ``hits`` (rows: point, edge start, edge end, move, kick, normal x, y): the point's position goes
    by shares[0] x move along the normal and its velocity by shares[0] x kick, the edge's start by shares[1]
    of them, its end by shares[2]; all the points first, then the starts, then the ends (repeated rows
    adding up in that order)."""
    for group in range(3):
        share = shares[group]
        for h in range(len(hits)):
            row = int(hits[h, group])
            d, shove, nx, ny = share * hits[h, 3], share * hits[h, 4], hits[h, 5], hits[h, 6]
            block[row, 0] += d * nx
            block[row, 1] += d * ny
            block[row, 2] += shove * nx
            block[row, 3] += shove * ny
