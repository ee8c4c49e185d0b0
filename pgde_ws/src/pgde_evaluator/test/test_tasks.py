"""The ten tasks as gymnasium envs: registration, spaces, rewards, terrain, validation, determinism."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pgde_evaluator.tasks as tasks
from pgde_core import SPEED_BOT, InvalidBodyError, sample_random_body
from pgde_evaluator.bench_sim import TORN_STRAIN
from pgde_evaluator.terrain import load_world

SPEED = np.array(SPEED_BOT)
P = 28          # speed_bot's corner points


def make(task, body=SPEED, **kw):
    return gymnasium.make(f'pgde/{task}', body=body, **kw)


def test_ten_tasks_registered():
    assert len(tasks.TASK_IDS) == 10 and all(t in gymnasium.registry for t in tasks.TASK_IDS)
    assert 'pgde/Walker-v0' in tasks.TASK_IDS and 'pgde/GapJumper-v0' in tasks.TASK_IDS


@pytest.mark.parametrize('task,size,steps', [
    ('Walker-v0', 2 + 2 * P, 500), ('BridgeWalker-v0', 3 + 2 * P, 500), ('Pusher-v0', 6 + 2 * P, 500),
    ('DownStepper-v0', 3 + 2 * P + 11, 500), ('BidirectionalWalker-v0', 5 + 2 * P, 1000),
    ('UpStepper-v0', 3 + 2 * P + 11, 600), ('ObstacleTraverser-v0', 3 + 2 * P + 11, 1000),
    ('BeamSlider-v0', 7 + 2 * P, 1000), ('PlatformJumper-v0', 3 + 2 * P + 11, 1000),
    ('GapJumper-v0', 3 + 2 * P + 11, 1000)])
def test_spaces_episode_length_and_check_env(task, size, steps):
    env = make(task)
    assert env.observation_space.shape == (size,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (10,)
    assert env.action_space.low.min() == pytest.approx(0.6) and env.action_space.high.max() == pytest.approx(1.6)
    assert env.spec.max_episode_steps == steps
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize('task', tasks.TASKS)
def test_random_bodies_stay_finite(task):
    # CI-sized; the full sweep is `python -m pgde_evaluator.bench_sim --stability 1000`
    rng = np.random.default_rng(7)
    for i in range(3):
        env = make(task, body=sample_random_body(rng))
        env.reset(seed=i)
        env.action_space.seed(i)
        for _ in range(200):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            assert np.isfinite(obs).all() and np.isfinite(r)
            assert env.unwrapped.sim.max_strain() < TORN_STRAIN
            if term or trunc:
                break


def test_walker_reward_follows_x_motion():
    for vx, sign in ((1.0, 1), (-1.0, -1)):
        env = make('Walker-v0')
        env.reset(seed=0)
        env.unwrapped.sim.push_robot((vx, 0.0))
        _, r, *_ = env.step(np.ones(10))
        assert np.sign(r) == sign and abs(r) > 0.001


def test_pusher_box_moves_when_pushed():
    env = make('Pusher-v0')
    env.reset(seed=0)
    u = env.unwrapped
    box0 = u.tasks.box_com()[0, 0]
    for _ in range(150):                                     # shove the robot into the box
        u.sim.push_robot((1.0, 0.0))
        env.step(np.ones(10))
    assert u.tasks.box_com()[0, 0] - box0 > 0.05


def test_terrain_heights_from_json():
    def tops(spans):
        return np.concatenate([np.full(b - a + 1, h) for a, b, h in spans])
    down = [(0, 20, 10), (21, 28, 9), (29, 35, 8), (36, 41, 7), (42, 47, 6), (48, 52, 5), (53, 57, 4),
            (58, 61, 3), (62, 65, 2), (66, 74, 1)]
    up = [(0, 19, 1), (20, 28, 2), (29, 35, 3), (36, 41, 4), (42, 46, 5), (47, 50, 6), (51, 54, 7),
          (55, 60, 8), (61, 69, 9)]
    np.testing.assert_array_equal(load_world('DownStepper-v0').top_heights(), tops(down))
    np.testing.assert_array_equal(load_world('UpStepper-v0').top_heights(), tops(up))
    np.testing.assert_array_equal(load_world('Walker-v0').top_heights(), np.ones(100))
    gap = load_world('GapJumper-v0').top_heights()
    assert (gap[[0, 19, 25, 34, 40, 79]] == 6).all() and (gap[20:25] == 0).all()
    beam = load_world('BeamSlider-v0')
    assert beam.rigid_boxes() == [pytest.approx((2.2, 0.5, 3.2, 0.7))]
    assert len(load_world('Pusher-v0').soft_objects()) == 1
    deck = load_world('BridgeWalker-v0').soft_objects()
    assert sum(p.sum() for _, _, p in deck) > 0                 # the deck hangs on its pillars


@pytest.mark.parametrize('body,reason', [
    (np.array([[3, 0, 3]]), 'disconnected'), (np.array([[1, 2], [2, 1]]), 'no_actuator'),
    (np.zeros((5, 5)), 'empty'), (np.array([[3, 7]]), 'unknown_type')])
def test_invalid_body_raises_the_reason(body, reason):
    with pytest.raises(InvalidBodyError) as err:
        make('Walker-v0', body=body)
    assert err.value.reason == reason


@pytest.mark.parametrize('task', ['Walker-v0', 'BidirectionalWalker-v0', 'Pusher-v0'])
def test_same_seed_same_trajectory(task):
    def run(seed):
        env = make(task)
        obs, _ = env.reset(seed=seed)
        actions = np.random.default_rng(seed).uniform(0.6, 1.6, (100, 10))
        out = [obs]
        for a in actions:
            out.append(env.step(a)[0])
        return np.array(out)
    np.testing.assert_array_equal(run(3), run(3))


def test_bidirectional_goals_come_from_the_seed():
    env = make('BidirectionalWalker-v0')
    env.reset(seed=1)
    g1 = env.unwrapped.tasks.goals[0].copy()
    env.reset(seed=1)
    np.testing.assert_array_equal(g1, env.unwrapped.tasks.goals[0])
    dist = np.abs(np.diff(np.concatenate([[3.5], g1]))).sum()
    assert dist >= 10.0 - 1e-9 and ((g1 >= 2.0) & (g1 < 5.0)).all()
    env.reset(seed=2)
    assert not np.array_equal(g1, env.unwrapped.tasks.goals[0])


def test_actions_are_clipped():
    env = make('Walker-v0')
    env.reset(seed=0)
    a = env.step(np.full(10, 5.0))[0]
    env.reset(seed=0)
    b = env.step(np.full(10, 1.6))[0]
    np.testing.assert_array_equal(a, b)


def test_floor_observation_sees_the_steps_below():
    env = make('DownStepper-v0')
    env.reset(seed=0)
    u = env.unwrapped.tasks
    x, y = u.com()[0]
    floor = u.floor()[0]
    # start: columns -2..8 around x_com = 0.35; off-world columns see nothing (clipped 0.5); the top
    # step (top 1.0) lies y - 1.0 below
    assert floor.shape == (11,)
    np.testing.assert_allclose(floor[:2], 0.5)
    np.testing.assert_allclose(floor[2:], y - 1.0)
    u._c = np.array([[2.05, 0.95, 0.0, 0.0]])        # above column 20 (top 1.0, right of it 0.9)
    f = u.floor()[0]
    assert f[5] == pytest.approx(0.5) and f[6] == pytest.approx(0.05) and f[0] == pytest.approx(0.5)


def test_off_the_edge_of_the_world_lands_on_evogyms_floor():
    # EvoGym has a ground plane at y = 0 under every world: a robot thrown over Walker's left edge lands
    # on it (one voxel below the terrain) and goes on, as 133 of EvoGym's 390 reference Walker runs do.
    env = make('Walker-v0')
    env.reset(seed=0)
    env.unwrapped.sim.push_robot((-6.0, 6.0))
    for _ in range(300):
        _, _, term, trunc, _ = env.step(np.ones(env.action_space.shape))
        assert not (term or trunc)
    p = env.unwrapped.sim.robot_pos()
    assert p[:, 0].max() < 0                              # left of the terrain
    assert p[:, 1].min() == pytest.approx(0.0, abs=0.01)   # resting on the floor, not falling
