"""Batched worlds (sim.WorldBatch, tasks.TaskBatch, vec_env.TaskVecEnv, the open-loop fit's batches): a world's
trajectory does not depend on the batch it is in, to the bit, on every task; bad batches are refused."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import VecNormalize

from pgde_core import SPEED_BOT, sample_random_body
from pgde_evaluator import open_loop, ppo, sim
from pgde_evaluator.bench_ppo import per_env_training_envs
from pgde_evaluator.episodes import SimClock, make_env, rollout
from pgde_evaluator.tasks import TASKS, task_class
from pgde_evaluator.tasks.base import _orientations, numpy_sum
from pgde_evaluator.terrain import load_world
from pgde_evaluator.vec_env import TaskVecEnv


def _world(task, body):
    spec = load_world(task)
    return sim.World(body, spec.start_voxel, terrain_boxes=spec.terrain_boxes(), soft_objects=spec.soft_objects(),
                     rigid_objects=spec.rigid_boxes())


@pytest.mark.parametrize('task', TASKS)
def test_worlds_of_different_bodies_in_one_batch_move_as_each_alone(task):
    """Four bodies in one batch: in one group of worlds, and (odd tasks) in groups of one or two worlds."""
    rng = np.random.default_rng(TASKS.index(task))
    bodies = [np.array(SPEED_BOT)] + [sample_random_body(rng) for _ in range(3)]
    worlds = [_world(task, b) for b in bodies]
    actions = [rng.uniform(0.6, 1.6, (60, w.n_actuators)) for w in worlds]
    batch = sim.WorldBatch(worlds, group_rows=10**6 if TASKS.index(task) % 2 == 0 else 2 * worlds[0].n_rows)
    for t in range(60):
        batch.step([a[t] for a in actions])
    for world, body, a in zip(worlds, bodies, actions):
        alone = _world(task, body)
        for t in range(60):
            alone.step(a[t])
        np.testing.assert_array_equal(alone.state, world.state)


@pytest.mark.parametrize('task', TASKS)
def test_a_batch_of_16_gives_each_world_the_returns_of_a_batch_of_1(task):
    """TaskBatch of 16 worlds of speed_bot, each with its own actions, against 16 gymnasium envs (batches of one)."""
    k, steps = 16, 40
    rng = np.random.default_rng(7)
    actions = rng.uniform(0.6, 1.6, (steps, k, 10)).astype(np.float32)
    tasks = task_class(task)(np.array(SPEED_BOT), k, np_random=[seeding.np_random(3)[0] for _ in range(k)])
    batched = [tasks.step(a) for a in actions]
    for w in range(k):
        env = gymnasium.make(f'pgde/{task}', body=np.array(SPEED_BOT))
        env.reset(seed=3)
        for t in range(steps):
            obs, reward, terminated, _, _ = env.step(actions[t, w])
            assert obs.tobytes() == batched[t][0][w].tobytes(), (task, w, t)
            assert reward == batched[t][1][w] and terminated == batched[t][2][w]


def test_a_reset_world_starts_again_as_a_new_env_and_leaves_the_others():
    tasks = task_class('Pusher-v0')(np.array(SPEED_BOT), 3)
    a = np.full((3, 10), 1.4)
    for _ in range(20):
        tasks.step(a)
    before = tasks.observe().copy()
    tasks.reset_world(1)
    fresh = gymnasium.make('pgde/Pusher-v0', body=np.array(SPEED_BOT))
    obs0, _ = fresh.reset(seed=0)
    after = tasks.observe()
    assert after[1].tobytes() == obs0.tobytes()
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    obs, _, _ = tasks.step(a)                      # world 1 goes on from its start as a new env does
    assert obs[1].tobytes() == fresh.step(a[1])[0].tobytes()


def test_a_batch_mixing_tasks_or_physics_is_refused_with_a_clear_error():
    walker, stepper = _world('Walker-v0', np.array(SPEED_BOT)), _world('UpStepper-v0', np.array(SPEED_BOT))
    with pytest.raises(ValueError, match='one terrain'):
        sim.WorldBatch([walker, stepper])
    other = sim.World(np.array(SPEED_BOT), (1, 1), physics=sim.Physics(substeps=5))
    with pytest.raises(ValueError, match='one Physics'):
        sim.WorldBatch([sim.World(np.array(SPEED_BOT), (1, 1)), other])
    with pytest.raises(ValueError, match='at least one world'):
        sim.WorldBatch([])
    with pytest.raises(ValueError, match='at least one world'):
        task_class('Walker-v0')(np.array(SPEED_BOT), 0)
    batch = sim.WorldBatch([walker])
    with pytest.raises(ValueError, match='one batch at most'):
        sim.WorldBatch([walker])
    with pytest.raises(ValueError, match='same body'):
        batch.replace(0, _world('Walker-v0', np.full((2, 2), 3)))
    with pytest.raises(ValueError, match='2 actions for 1 worlds'):
        batch.step([np.ones(10), np.ones(10)])


def test_a_non_finite_world_ends_its_episode_loudly_and_leaves_the_others_as_they_were():
    body = np.array(SPEED_BOT)
    tasks = task_class('Walker-v0')(body, 3)
    a = np.random.default_rng(0).uniform(0.6, 1.6, (12, 3, 10))
    a[5:, 1] = np.nan                                # world 1's controller breaks down at step 5
    stepped = 0
    with pytest.raises(FloatingPointError, match='world 1 became non-finite'):
        for t in range(12):
            stepped += 1
            tasks.step(a[t])
    assert stepped >= 6
    for w in (0, 2):
        alone = gymnasium.make('pgde/Walker-v0', body=body)
        alone.reset(seed=0)
        for t in range(stepped):
            obs = alone.step(a[t, w])[0]
        assert obs.tobytes() == tasks.observe()[w].tobytes()


def test_the_vec_env_gives_what_the_per_env_stack_gives():
    """TaskVecEnv against DummyVecEnv of Monitor(RescaleAction(TimedEnv(gymnasium.make))): observations, rewards,
    dones and infos (TimeLimit.truncated, terminal_observation, Monitor's return and length) over an episode's end,
    a success (terminated) and the time limit (truncated); seeds go to each world's reset as DummyVecEnv sends them."""
    body = np.array(SPEED_BOT)
    ends = {'terminated': 0, 'truncated': 0}
    for task, steps in (('pgde/Walker-v0', 520), ('pgde/GapJumper-v0', 300), ('pgde/BidirectionalWalker-v0', 60)):
        batched, per_env = TaskVecEnv(body, task, 4, SimClock()), per_env_training_envs(body, task, SimClock(), 4)
        for env in (batched, per_env):
            env.seed(11)
        np.testing.assert_array_equal(batched.reset(), per_env.reset()[:4])
        rng = np.random.default_rng(1)
        for t in range(steps):
            a = rng.uniform(-1, 1, (4, 10)).astype(np.float32)
            a[0] = 1.0 if t % 30 < 15 else -1.0          # one world that walks
            out_b, out_p = batched.step(a), per_env.step(a)
            for x, y in zip(out_b[:3], out_p[:3]):
                np.testing.assert_array_equal(x, y)
                assert x.dtype == y.dtype
            for info_b, info_p in zip(out_b[3], out_p[3]):
                assert info_b.keys() == info_p.keys()
                assert info_b['TimeLimit.truncated'] == info_p['TimeLimit.truncated']
                if 'episode' in info_p:
                    ends['truncated' if info_p['TimeLimit.truncated'] else 'terminated'] += 1
                    np.testing.assert_array_equal(info_b['terminal_observation'], info_p['terminal_observation'])
                    assert (info_b['episode']['r'], info_b['episode']['l']) == (info_p['episode']['r'],
                                                                                info_p['episode']['l'])
        assert batched.clock.steps == 4 * steps
    assert ends['terminated'] and ends['truncated'], ends
    normalized = VecNormalize(TaskVecEnv(body, 'pgde/Walker-v0', 2))
    assert normalized.reset().shape == (2, normalized.observation_space.shape[0])


def test_ppo_trains_on_the_batch_as_on_per_env_worlds():
    body = np.array(SPEED_BOT)
    f_batched, _ = ppo.train_and_evaluate(body, 'pgde/Walker-v0', 1024, 3, SimClock())
    f_per_env, _ = ppo.train_and_evaluate(body, 'pgde/Walker-v0', 1024, 3, SimClock(),
                                          make_envs=per_env_training_envs)
    assert f_batched == f_per_env


@pytest.mark.parametrize('task', ['Walker-v0', 'PlatformJumper-v0', 'BidirectionalWalker-v0'])
def test_open_loop_batches_give_each_gait_its_rollout_alone(task):
    body = np.array(SPEED_BOT)
    zs = np.random.default_rng(2).uniform(0, 1, (6, 4))
    clock = SimClock()
    returns = open_loop.batch_returns(body, f'pgde/{task}', zs, 5, clock, max_steps=300)
    env, alone = make_env(body, f'pgde/{task}', SimClock()), []
    for z in zs:
        alone.append(rollout(env, open_loop.PeriodicGait(body, z), 5, max_steps=300))
    assert returns == alone
    assert clock.steps == env.clock.steps                    # episodes that ended early count their own steps


def test_an_open_loop_fit_is_the_same_in_batches_and_one_rollout_at_a_time():
    body = np.array(SPEED_BOT)
    fits = [open_loop.fit_and_evaluate(body, 'pgde/Pusher-v0', 2_500, 4, clock, max_batch=cap)
            for clock, cap in ((SimClock(), None), (SimClock(), 1), (SimClock(), 3))]
    assert fits[0][0] == fits[1][0] == fits[2][0]
    np.testing.assert_array_equal(fits[0][1].phase, fits[1][1].phase)


def test_numpy_sum_is_numpys_to_the_bit():
    rng = np.random.default_rng(0)
    for n in list(range(0, 300)) + [1000, 4099]:
        a = rng.normal(size=n) * 10.0 ** rng.integers(-3, 3, size=n)
        assert numpy_sum(a, n) == a.sum(), n


def test_orientations_are_the_numpy_formula_to_the_bit():
    """TaskBatch.ort's kernel against EvoGym's estimate written in numpy (as the single env computed it before the
    batch), with one point at the centre of mass (left out by both) among random ones."""
    rng = np.random.default_rng(1)
    r0 = rng.normal(size=(12, 2))
    r0[3] = 0.0
    for _ in range(50):
        points, com = rng.normal(size=(3, 12, 2)), rng.normal(size=(3, 2))
        got = _orientations(points, com, r0)
        for k in range(3):
            r = points[k] - com[k]
            mag0, mag = np.sqrt((r0 * r0).sum(1)), np.sqrt((r * r).sum(1))
            ok = mag0 * mag > 1e-12
            u, u0 = r[ok] / mag[ok, None], r0[ok] / mag0[ok, None]
            angle = float((sim.libm(math.acos, np.clip((u * u0).sum(1), -1.0, 1.0)) * mag0[ok]).sum() / mag0.sum())
            cross = float((u[:, 0] * u0[:, 1] - u[:, 1] * u0[:, 0]).sum())
            assert got[k] == (2 * math.pi - angle if cross > 0 else angle)
