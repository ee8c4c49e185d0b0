"""Physics of the voxel simulator (pgde_evaluator.sim): contact, rigidity, actuation, stability."""

import numpy as np
import pytest

from pgde_core import H_ACT, RIGID, SOFT, V_ACT, sample_random_body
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
