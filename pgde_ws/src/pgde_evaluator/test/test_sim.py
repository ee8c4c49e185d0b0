"""Physics of the voxel simulator (pgde_evaluator.sim): contact, rigidity, actuation, stability."""

import shutil

import gymnasium
import numpy as np
import pymunk
import pytest

import pgde_evaluator.tasks  # noqa: F401  (registers the envs)
from pgde_core import H_ACT, RIGID, SOFT, V_ACT, sample_random_body
from pgde_bench import fidelity
from pgde_evaluator import sim
from pgde_evaluator.terrain import load_world

GROUND = load_world('Walker-v0').terrain_boxes()     # flat ground, top at y = 0.1


def settle(world, steps=300, action=1.0):
    a = np.full(world.n_actuators, action)
    for _ in range(steps):
        world.step(a)
    return world


def spring_ratios(world):
    m = world.robot.mesh
    p = world.robot_pos()
    return np.linalg.norm(p[m.springs[:, 1]] - p[m.springs[:, 0]], axis=1) / m.rest


def test_mesh_shares_corner_points_and_edges():
    m = sim.build_mesh(np.full((5, 5), SOFT), (0.0, 0.0))
    assert len(m.points) == 36
    assert len(m.springs) == 6 * 5 * 2 + 2 * 25          # unique edges + two diagonals per voxel
    speed = sim.build_mesh(sim.crop(np.array([[0, 0, 0, 0, 0], [2, 3, 3, 3, 1], [1, 3, 3, 3, 1],
                                              [3, 1, 0, 1, 3], [3, 0, 0, 0, 3]])), (0.0, 0.0))
    assert len(speed.points) == 28 and speed.n_actuators == 10


def test_body_dropped_on_ground_comes_to_rest_on_it():
    body = np.array([[2, 2, 2], [2, 3, 2], [1, 1, 1]])
    world = settle(sim.World(body, (3, 4), terrain_boxes=GROUND))     # dropped from 3 voxels up
    p, v = world.robot_pos(), world.robot_vel()
    assert p[:, 1].min() == pytest.approx(0.1, abs=0.01)             # on the ground, not through it
    assert np.abs(v).max() < 0.05                                     # and at rest
    assert world.finite()


def test_rigid_body_keeps_its_shape():
    world = settle(sim.World(np.full((3, 4), RIGID), (3, 3), terrain_boxes=GROUND))
    assert np.abs(spring_ratios(world) - 1).max() < 0.04             # EvoGym's rigid limit is 3 %
    assert world.robot_pos()[:, 1].min() == pytest.approx(0.1, abs=0.01)


@pytest.mark.parametrize('kind,axis', [(H_ACT, 0), (V_ACT, 1)])
def test_actuator_lengthens_with_1_6_and_shortens_with_0_6(kind, axis):
    def extent(action):
        world = settle(sim.World(np.array([[kind]]), (3, 1), terrain_boxes=GROUND), 200, action)
        p = world.robot_pos()
        return p[:, axis].max() - p[:, axis].min()
    rest, long, short = extent(1.0), extent(1.6), extent(0.6)
    assert long > rest * 1.15 and short < rest * 0.85


def test_stable_for_random_bodies_and_bang_bang_actions():
    rng = np.random.default_rng(1)
    for _ in range(12):
        world = sim.World(sample_random_body(rng), (1, 1), terrain_boxes=GROUND)
        lo_hi = np.array([sim.ACTION_LOW, sim.ACTION_HIGH])
        for t in range(300):
            world.step(lo_hi[(rng.random(world.n_actuators) < 0.5).astype(int)] if t % 2 else
                       rng.uniform(sim.ACTION_LOW, sim.ACTION_HIGH, world.n_actuators))
        assert world.finite()
        rel_v = world.robot_vel() - world.robot_vel().mean(0)
        assert np.abs(rel_v).max() < 30.0            # points move with the body, no blow-up
        assert spring_ratios(world).min() > 0.4      # no collapsed voxel


def test_no_jitter_at_rest():
    world = settle(sim.World(np.array([[1, 2, 3, 4, 3], [4, 3, 2, 1, 4], [3, 4, 4, 3, 2]]), (1, 1),
                             terrain_boxes=GROUND), 400)
    assert np.abs(world.robot_vel()).max() < 0.01


def free_body_turn(body, mid, amplitude, steps=100):
    """Degrees a body floating in empty space has turned, step by step, under the column wave
    mid + amplitude sin(2 pi t / 12 + 2 pi col / 5)."""
    world = sim.World(np.array(body), (10, 500))
    cols = np.nonzero(np.isin(np.array(body), (H_ACT, V_ACT)))[1]
    p0 = world.robot_pos() - world.robot_pos().mean(0)
    turned = []
    for t in range(steps):
        world.step(mid + amplitude * np.sin(2 * np.pi * t / 12 + 2 * np.pi * cols / 5))
        p = world.robot_pos() - world.robot_pos().mean(0)
        turned.append(np.degrees(np.arctan2((p0[:, 0] * p[:, 1] - p0[:, 1] * p[:, 0]).sum(), (p0 * p).sum())))
    return turned


def test_travel_limits_turn_a_free_body_as_evogyms_do():
    # A rigid voxel on the right of two horizontal actuators, floating free: where the actuators pull an
    # edge past its limit, EvoGym moves the points back without touching their velocities, which is not
    # angular-momentum conserving, and the body spins up: EvoGym 2.0 turns it 1.7 / 6.0 / 21.3 degrees
    # after 25 / 50 / 100 steps (measured with pip's evogym 2.0.0, docs/simulator.md).  Ours must too.
    turned = free_body_turn([[0, RIGID], [H_ACT, H_ACT]], 1.1, 0.5)
    assert -30 < turned[99] < -12 and abs(turned[99]) > 2.5 * abs(turned[49])     # accelerating
    # with a soft voxel and actions that never reach a limit, nothing but the springs acts: EvoGym turns
    # it 0.08 / 0.17 / 0.36 degrees, at a steady rate, and so do we
    turned = free_body_turn([[0, SOFT], [H_ACT, H_ACT]], 1.0, 0.2)
    assert -0.6 < turned[99] < -0.2 and abs(turned[99]) < 2.5 * abs(turned[49])


def _edges(points, springs, limit, pinned=()):
    """EdgeLimits over a hand-made mesh of free points joined by edges of rest length 0.1, with its state."""
    points = np.asarray(points, float)
    springs = np.asarray(springs, dtype=np.int64)
    mesh = sim.Mesh(points=points, springs=springs, rest=np.full(len(springs), 0.1), stiffness=np.ones(len(springs)),
                    limit=np.full(len(springs), limit), act_springs=np.zeros(0, dtype=np.int64),
                    act_matrix=np.zeros((0, 0)), voxels=np.zeros((0, 4), dtype=np.int64), voxel_types=np.zeros(0))
    is_pinned = np.isin(np.arange(len(points)), pinned)
    dyn_index = np.where(is_pinned, -1, np.cumsum(~is_pinned) - 1)
    soft = sim.SoftBody(mesh=mesh, sl=slice(0, int((~is_pinned).sum())), pinned=is_pinned, dyn_index=dyn_index)
    state = np.zeros(((~is_pinned).sum(), 4))
    state[:, :2] = points[~is_pinned]
    return sim.EdgeLimits([(soft, 0)], len(state)), state


def _apply(rule, state) -> bool:
    """A rule's pass over ``state``, the rows of one world (as a batch of one runs it); True if it changed any."""
    changed = np.zeros(1, dtype=bool)
    done = rule.apply(state, np.zeros(len(state), dtype=np.int64), changed)
    assert changed[0] == done                            # the world's flag says what the rule says
    return done


def test_travel_limits_move_the_ends_of_an_edge_back_by_a_share_of_the_excess():
    # soft: 0.15 long, 0.025 past +25 %; each end moves back by half of 80 % of that
    limits, state = _edges([(0.0, 0.0), (0.15, 0.0)], [(0, 1)], sim.SOFT_LIMIT)
    assert _apply(limits, state)
    np.testing.assert_allclose(state[:, 0], [0.01, 0.14])
    np.testing.assert_allclose(limits.moves, [(0.01, 0.0), (-0.01, 0.0)])    # what LimitFriction reads
    # a pinned end stays where it is; only the other end moves
    limits, state = _edges([(0.0, 0.0), (0.15, 0.0)], [(0, 1)], sim.SOFT_LIMIT, pinned=[0])
    assert _apply(limits, state)
    np.testing.assert_allclose(state[:, 0], [0.14])
    # rigid: all of the excess past +3 %, half at each end
    limits, state = _edges([(0.0, 0.0), (0.15, 0.0)], [(0, 1)], sim.TRAVEL_LIMIT[RIGID])
    assert _apply(limits, state)
    np.testing.assert_allclose(state[:, 0], [0.0235, 0.1265])
    # a point at two edges past their limits takes the mean of their moves (0.01 left, 0.01 up), not their
    # sum (that blew rigid clusters apart); the other ends move their full share
    limits, state = _edges([(0.0, 0.0), (0.15, 0.0), (0.15, 0.15)], [(0, 1), (1, 2)], sim.SOFT_LIMIT)
    assert _apply(limits, state)
    np.testing.assert_allclose(state[:, :2], [(0.01, 0.0), (0.145, 0.005), (0.15, 0.14)])
    # within the limits nothing moves, and apply says so
    limits, state = _edges([(0.0, 0.0), (0.11, 0.0)], [(0, 1)], sim.SOFT_LIMIT)
    before = state.copy()
    assert not _apply(limits, state)
    np.testing.assert_array_equal(state, before)
    assert not limits.moves.any()


def _contact(a_row, b_row, normal, normal_impulse, moves, inv_mass=(1.0, 1.0)):
    """kernels.limit_friction over one contact between bodies of state rows ``a_row`` and ``b_row`` (-1: terrain)."""
    state = np.zeros((2, 4))
    ids, rows = np.array([10, 20], dtype=np.int64), np.array([0, 1], dtype=np.int64)
    body_id = {-1: 99, 0: 10, 1: 20}
    impulse = np.array([[normal[0] * normal_impulse, normal[1] * normal_impulse, normal[0], normal[1]]])
    kicked = sim.kernels.limit_friction(state, np.asarray(moves, float), np.asarray(inv_mass, float), ids, rows,
                                        np.array([body_id[a_row]]), np.array([body_id[b_row]]), impulse,
                                        np.array([0, 1]), 0.1, 5e-4)
    return kicked, state[:, 2:]


def test_a_move_of_the_travel_limits_along_a_contact_meets_the_friction_of_that_speed():
    # a point on the ground (normal up, normal impulse 0.055: its weight over a 0.5-ms substep) moved 0.001
    # to the right by a limit slides at 2 units/s for the substep: friction 0.1 x 2 x 110 against it
    kicked, vel = _contact(0, -1, (0.0, 1.0), 0.055, [(0.001, 0.0), (0.0, 0.0)])
    assert kicked
    np.testing.assert_allclose(vel[0], (-0.1 * 2.0 * 110.0 * 5e-4, 0.0))
    np.testing.assert_array_equal(vel[1], (0.0, 0.0))
    # the normal's sign does not matter, nor which body is a
    np.testing.assert_allclose(_contact(-1, 0, (0.0, -1.0), 0.055, [(0.001, 0.0), (0.0, 0.0)])[1], vel)
    # between two moving bodies the relative move counts, and the two impulses are opposite
    kicked, vel = _contact(0, 1, (0.0, 1.0), 0.055, [(0.001, 0.0), (-0.001, 0.0)], inv_mass=(1.0, 0.25))
    np.testing.assert_allclose(vel[0], (-0.1 * 4.0 * 110.0 * 5e-4, 0.0))
    np.testing.assert_allclose(vel[0] * 1.0 + vel[1] / 0.25, 0.0, atol=1e-15)
    # a move along the normal, or a contact that carried nothing, meets no friction
    assert not _contact(0, -1, (0.0, 1.0), 0.055, [(0.0, 0.001), (0.0, 0.0)])[0]
    assert not _contact(0, -1, (0.0, 1.0), 0.0, [(0.001, 0.0), (0.0, 0.0)])[0]


def test_feet_moved_by_the_travel_limits_on_the_ground_meet_friction_and_in_the_air_none():
    # a bar of horizontal actuators stretched to 1.6 hits the +25 % limit every substep; standing on the
    # ground its bottom points are moved along it, in the air nothing touches
    def kicks(start_voxel, terrain):
        world = sim.World(np.full((1, 3), H_ACT), start_voxel, terrain_boxes=terrain)
        rules = sim.WorldBatch([world])._groups[0]._limit_friction
        calls = []
        apply = rules.apply
        rules.apply = lambda *args: calls.append(apply(*args)) or calls[-1]
        for _ in range(40):
            world.step(np.full(world.n_actuators, 1.6))
        return calls
    on_ground = kicks((3, 1), GROUND)
    assert on_ground and any(on_ground)
    in_the_air = kicks((3, 30), ())
    assert in_the_air and not any(in_the_air)


def test_a_cluster_of_rigid_voxels_under_hard_actuation_holds_together():
    # a body whose rigid edges, several at a point, all go past their limit at once: summing their
    # corrections (instead of taking their mean) tore it apart within 10 steps
    body = np.array([[1, 2, 4, 1, 0], [4, 4, 1, 4, 1], [0, 1, 4, 2, 0], [0, 4, 2, 2, 3], [4, 3, 1, 0, 0]])
    world = sim.World(sim.crop(body), (1, 1), terrain_boxes=GROUND)
    for t in range(300):
        world.step(np.full(world.n_actuators, 1.1 + 0.5 * np.sin(2 * np.pi * t / 25)))
        assert world.max_strain() < 0.5, t


def test_ground_plane_grips_harder_than_voxel_terrain():
    # EvoGym's ground plane has Coulomb friction 2; on its voxels the drag is viscous, ~0.1 x load x speed
    def slide(terrain):
        world = settle(sim.World(np.array([[RIGID, RIGID]]), (3, 1 if terrain else 0),
                                 terrain_boxes=GROUND if terrain else ()), 100)
        x0 = world.robot_pos()[:, 0].mean()
        world.push_robot((1.0, 0.0))
        settle(world, 100)
        return world.robot_pos()[:, 0].mean() - x0
    on_plane, on_voxels = slide(False), slide(True)
    assert 0 < on_plane < 0.5 * on_voxels, (on_plane, on_voxels)


def test_simulator_fingerprint_follows_the_terrain_files(tmp_path, monkeypatch):
    from pgde_evaluator import evaluation
    from pgde_evaluator.terrain import terrain_dir
    fingerprint = evaluation.simulator_fingerprint()
    assert fingerprint == evaluation.simulator_fingerprint()  # reproducible
    copy = tmp_path / 'terrain'
    shutil.copytree(terrain_dir(), copy)
    monkeypatch.setattr(evaluation, 'terrain_dir', lambda: copy)
    assert evaluation.simulator_fingerprint() == fingerprint  # the same files elsewhere: the same simulator
    walker = copy / 'Walker-v0.json'
    walker.write_text(walker.read_text() + ' ')
    assert evaluation.simulator_fingerprint() != fingerprint


def test_self_contact_pushes_a_point_out_through_the_nearest_surface_edge():
    """A point of the robot inside another of its voxels leaves by the nearest surface edge; the edge's
    ends take half the move each, momentum is kept and the normal velocity reverses by the restitution."""
    mesh = sim.build_mesh(np.array([[SOFT, 0, SOFT]]), (0.0, 0.0))    # two voxels: x 0-0.1 and 0.2-0.3
    soft = sim.SoftBody(mesh=mesh, sl=slice(0, len(mesh.points)), pinned=np.zeros(len(mesh.points), bool),
                        dyn_index=np.arange(len(mesh.points)))
    contact = sim.SelfContact([(soft, 0)], restitution=0.5, n_rows=len(mesh.points))
    state = np.zeros((len(mesh.points), 4))
    state[:, :2] = mesh.points
    contact.prepare(state[:, :2])
    assert not _apply(contact, state.copy())                  # nothing inside anything
    intruder = int(np.flatnonzero(np.isclose(mesh.points, (0.1, 0.1)).all(1))[0])  # left voxel, top right
    edge = np.flatnonzero(np.isclose(mesh.points[:, 0], 0.2))                       # right voxel's left edge
    state[intruder] = (0.21, 0.09, 1.0, 0.0)                # 0.01 deep, moving further in
    contact.prepare(state[:, :2])
    before = state.copy()
    assert _apply(contact, state)
    assert state[intruder, 0] == pytest.approx(0.21 - 0.01 * 2 / 3)
    np.testing.assert_allclose(state[edge, 0], 0.2 + 0.01 / 3)                        # on the edge now
    np.testing.assert_allclose(state[:, 2:].sum(0), before[:, 2:].sum(0), atol=1e-12)  # momentum kept
    relative = state[intruder, 2] - state[edge, 2].mean()
    assert relative == pytest.approx(-0.5 * 1.0)           # reversed, half kept
    others = np.setdiff1d(np.arange(len(mesh.points)), [intruder, *edge])
    np.testing.assert_array_equal(state[others], before[others])


def test_self_contact_pushes_back_through_the_edge_a_point_came_in_by():
    """Deep in a voxel, near its far side, a point still leaves by the edge its own edges cross (EvoGym's
    choice), not through the far side: that pushed points right through voxels and tore edges."""
    mesh = sim.build_mesh(np.array([[SOFT, 0, SOFT]]), (0.0, 0.0))
    soft = sim.SoftBody(mesh=mesh, sl=slice(0, len(mesh.points)), pinned=np.zeros(len(mesh.points), bool),
                        dyn_index=np.arange(len(mesh.points)))
    contact = sim.SelfContact([(soft, 0)], restitution=0.5, n_rows=len(mesh.points))
    state = np.zeros((len(mesh.points), 4))
    state[:, :2] = mesh.points
    intruder = int(np.flatnonzero(np.isclose(mesh.points, (0.1, 0.1)).all(1))[0])
    state[intruder, :2] = (0.29, 0.09)                      # 0.01 from the far (right) side, 0.09 from the left
    contact.prepare(state[:, :2])
    assert _apply(contact, state)
    assert state[intruder, 0] == pytest.approx(0.29 - 0.09 * 2 / 3)                  # back to the left


def test_convex_corners_are_the_grid_corners_touching_one_terrain_voxel():
    """A two-step staircase (as UpStepper's: the upper step rests on the lower one's end, empty beneath);
    each corner comes with the far ends of its two terrain edges.  Those on the ground plane, (0, 0) and
    (3, 0), are flush with it and left out."""
    at, ends = sim.convex_corners([(0.0, 0.0, 0.3, 0.1), (0.2, 0.1, 0.5, 0.2)])
    corners = dict(zip(map(tuple, np.rint(at / sim.VOXEL).astype(int).tolist()),
                       np.rint(ends / sim.VOXEL).astype(int).tolist()))
    assert set(corners) == {(0, 1), (2, 2), (5, 1), (5, 2)}
    assert corners[(2, 2)] == [[3, 2], [2, 1]]              # the upper step's top-left: right and down
    at, ends = sim.convex_corners([])
    assert at.shape == (0, 2) and ends.shape == (0, 2, 2)


def test_bridgewalkers_pillar_tops_are_corners_and_tear_no_robot():
    """The pillars' tops are flush with the deck at rest and stand above it where it sags beside them, as
    EvoGym's fixed points of the bridge do: corners.  As corners pushed out at once (the contact before
    EvoGym's penalty force, before that push was limited), they kicked a voxel of random body 200 of the
    stability sweep apart on the deck sagging beside a pillar (strain 1.2); its episode, as bench_sim
    --stability runs it, stays within EvoGym's travel limits."""
    env = gymnasium.make('pgde/BridgeWalker-v0', body=np.full((2, 2), H_ACT)).unwrapped
    env.reset(seed=0)
    corners = np.rint(env.sim.batch._groups[0]._terrain_corners.corners / sim.VOXEL).astype(int).tolist()
    assert corners == [[0, 5], [1, 5], [5, 5], [6, 5], [10, 5], [11, 5], [18, 5], [19, 5], [29, 5], [30, 5],
                       [46, 5], [47, 5], [58, 5], [60, 5]]      # the world's ends and every pillar's top
    rng = np.random.default_rng(0)
    body = [sample_random_body(rng) for _ in range(201)][200]
    env = gymnasium.make('pgde/BridgeWalker-v0', body=body)
    env.reset(seed=200)
    env.action_space.seed(200)
    worst, done = 0.0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        worst, done = max(worst, env.unwrapped.sim.max_strain()), terminated or truncated
    assert worst < 0.3


def _one_voxel_and_a_corner(corner):
    """TerrainCorners for one soft voxel (x and y 0-0.1) and a ledge's corner at ``corner`` whose terrain lies
    to its lower left, with the voxel's state (its bottom edge moving down at 1)."""
    mesh = sim.build_mesh(np.array([[SOFT]]), (0.0, 0.0))
    soft = sim.SoftBody(mesh=mesh, sl=slice(0, len(mesh.points)), pinned=np.zeros(len(mesh.points), bool),
                        dyn_index=np.arange(len(mesh.points)))
    at = np.array([corner])
    contact = sim.TerrainCorners([(soft, 0)], (at, at[:, None, :] + [[(-0.1, 0.0), (0.0, -0.1)]]), substep_dt=5e-4)
    state = np.zeros((len(mesh.points), 4))
    state[:, :2] = mesh.points
    bottom = np.flatnonzero(np.isclose(mesh.points[:, 1], 0.0))
    state[bottom, 3] = -1.0
    contact.prepare(state[:, :2])
    return contact, state, bottom


def test_a_terrain_corner_pushes_the_robot_voxel_off_through_the_edge_it_came_in_by():
    """The corner 0.005 from the voxel's right side and 0.008 above its bottom: the bottom edge, which the
    corner's downward terrain edge crosses, is pushed up (not the nearer right side: the corner did not come
    in there) by EvoGym's penalty force, its speed onto the corner (1) adding to it through the damping;
    half to each end, velocities only."""
    contact, state, bottom = _one_voxel_and_a_corner((0.095, 0.008))
    before = state.copy()
    assert _apply(contact, state)
    force = sim.CORNER_STIFFNESS * (sim.CORNER_OFFSET + 0.008) + sim.CORNER_DAMPING * 1.0
    np.testing.assert_allclose(state[bottom, 3], -1.0 + 0.5 * force * 5e-4)
    np.testing.assert_array_equal(state[bottom, :3], before[bottom, :3])
    top = np.setdiff1d(np.arange(len(state)), bottom)
    np.testing.assert_array_equal(state[top], before[top])


def test_a_terrain_corner_never_pulls_an_edge_that_leaves_it():
    """The damping takes off the force of an edge already leaving the corner fast, but never turns it into a
    pull back onto the corner."""
    contact, state, bottom = _one_voxel_and_a_corner((0.095, 0.008))
    state[bottom, 3] = 1000.0                  # upwards, away from the corner: damping 140,000 > the spring's
    before = state.copy()
    assert _apply(contact, state)
    np.testing.assert_array_equal(state, before)


def test_a_terrain_corner_is_a_candidate_within_a_steps_travel_of_a_voxel():
    """The box round the voxel's corners grown by STEP_TRAVEL: a corner inside it is tested each substep,
    one just beyond it is not (it cannot reach the voxel within the step)."""
    for x, candidate in ((0.1 + 0.9 * sim.STEP_TRAVEL, True), (0.1 + 1.1 * sim.STEP_TRAVEL, False)):
        contact, state, _ = _one_voxel_and_a_corner((x, 0.05))
        assert (len(contact.voxel) == 1) is candidate, x


def test_a_terrain_corner_holds_up_the_robot_voxel_over_it():
    """A soft bar half over a ledge's end.  EvoGym tests the terrain's points against the robot's voxels,
    so the corner pushes the voxel above it off; without that the corner cut 0.24 voxels into it."""
    corner = np.array([0.5, 0.1])
    world = sim.World(np.full((1, 3), SOFT), (4.5, 1), terrain_boxes=[(0.0, 0.0, 0.5, 0.1)])
    deepest = 0.0
    for _ in range(200):
        world.step(np.zeros(0))
        for quad in world.robot_pos()[world.robot.mesh.voxels]:
            e = np.roll(quad, -1, axis=0) - quad
            rel = corner - quad
            deepest = max(deepest, ((e[:, 1] * rel[:, 0] - e[:, 0] * rel[:, 1]) / np.linalg.norm(e, axis=1)).min())
    assert deepest < 0.02 * sim.VOXEL, deepest / sim.VOXEL
    assert world.finite()


@pytest.mark.parametrize('task', ['Walker-v0', 'DownStepper-v0'])
def test_a_block_pulsing_in_place_does_not_creep_off_the_end_of_the_terrain(task):
    """A solid block of horizontal actuators, all in phase, starts a voxel from the terrain's left end and
    overhangs it as it widens.  EvoGym's terrain voxels have sharp corners and it stays put (0.5 voxels in
    500 steps on Walker-v0, 0.0 on DownStepper-v0); with contact circles of radius 0.035 (a corner rounded
    by a third of a voxel) and Chipmunk's default slop it crept 16 voxels left, and off DownStepper's top."""
    gait = next(g for g in fidelity.load_reference()['gaits'] if g['name'] == 'sync25')
    episode, _ = fidelity.replay(task, np.full((5, 5), H_ACT), gait)
    assert not episode.terminated
    assert abs(episode.dx) < 5.0, episode.dx


@pytest.mark.parametrize('body', [26, 46])
def test_a_body_standing_on_a_pillar_and_the_deck_beside_it_stays_put(body):
    """Reference bodies 26 and 46 start on a single foot, half on BridgeWalker's pillar at x = 5 and half on
    the deck beside it.  EvoGym shares the foot's load between the deck edge's two ends, so the pillar holds
    half of it, and under ``rest`` they settle by 0.71 and 0.45 voxels; when the deck point beside the pillar
    carried the whole edge, the deck gave under the foot, the body tipped left and slid off the deck (4.7
    voxels down, onto the ground)."""
    ref = fidelity.load_reference()
    rest = next(i for i, g in enumerate(ref['gaits']) if g['period'] is None)
    ours, _ = fidelity.replay('BridgeWalker-v0', ref['bodies'][body], ref['gaits'][rest])
    evo = fidelity.reference_episodes('BridgeWalker-v0', [body])[body][rest]
    assert abs(fidelity._sink(ours) - fidelity._sink(evo)) < 0.1, (fidelity._sink(ours), fidelity._sink(evo))


def test_the_robot_stays_on_top_of_a_sagging_deck():
    """BridgeWalker's soft deck: the robot meets segments that follow both ends of each surface edge and
    have a thickness; zero-thickness segments carried by one end let points of a walking robot sink through
    the deck (to 3.1 voxels, the deck's bottom is 3, its top 5).  Each edge is two halves, each carried by
    the point at its end, or by the kinematic anchor (the terrain) where that point is pinned."""
    ref = fidelity.load_reference()
    env = gymnasium.make('pgde/BridgeWalker-v0', body=np.array(ref['bodies'][0])).unwrapped   # speed_bot
    env.reset(seed=0)
    world = env.sim
    lowest = np.inf
    for a in fidelity.gait_actions(env.body, ref['gaits'][0], 300).astype(np.float32):
        env.step(a)
        lowest = min(lowest, world.robot_pos()[:, 1].min())
    assert lowest > 0.45, lowest                         # voxels x 0.1: on the deck's top, give or take its sag
    deck = world.objects[0]
    points = world.mesh_points(deck)
    surface = deck.surface
    halves = zip(surface.shapes, surface.a, surface.b, surface.carrier, surface.from_a[:, 0])
    for shape, a, b, carrier, from_a in halves:
        assert carrier in (a, b) and from_a == (0.0 if carrier == a else 0.5)
        origin = np.array(shape.body.position)
        d = points[b] - points[a]
        inward = np.array([d[1], -d[0]]) / np.linalg.norm(d) * surface.setback
        start = points[a] + inward + from_a * d
        np.testing.assert_allclose(origin + np.array(shape.a), start, atol=1e-3)            # set at the
        np.testing.assert_allclose(origin + np.array(shape.b), start + 0.5 * d, atol=1e-3)  # step's start
        if deck.pinned[carrier]:
            assert shape.body.body_type == pymunk.Body.KINEMATIC and tuple(origin) == (0.0, 0.0)
        else:
            assert shape.body.body_type == pymunk.Body.DYNAMIC
    assert any(deck.pinned[surface.carrier]) and not all(deck.pinned[surface.carrier])


def test_an_episode_with_many_contacts_on_a_soft_deck_repeats_exactly():
    # Chipmunk lists its contacts in an order that changes with memory addresses; a robot point on
    # BridgeWalker's deck touches several surface segments at once, so LimitFriction's sums depended on that
    # order and the same episode came out differently (by 1e-11 at first) within one process
    body, gait = fidelity.load_reference()['bodies'][3], fidelity.load_reference()['gaits'][1]
    runs = [fidelity.replay('BridgeWalker-v0', body, gait)[0] for _ in range(3)]
    assert len({(e.dx, e.ret, e.ended_at) for e in runs}) == 1, [e.dx for e in runs]
