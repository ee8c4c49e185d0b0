"""PPO evaluation: it learns, it is deterministic by seed, it reports progress and it cancels promptly."""

import numpy as np
import pytest

from pgde_core import SPEED_BOT
from pgde_evaluator import ppo
from pgde_evaluator.episodes import Cancelled
from pgde_evaluator.evaluation import evaluate_body, random_policy_return, warm_up

WALKER = 'pgde/Walker-v0'
ROLLOUT = ppo.N_ENVS * ppo.PPO_KWARGS['n_steps']  # env steps per PPO update
# 40% of the default budget: seeds 0-3 reached 1.13, 1.16, 0.25, 1.39 here (random actions: -0.12..0.01;
# 50k steps: ~2).  0.5 is 5 voxels further than random in one episode.
LEARNING_STEPS, LEARNING_MARGIN = 40 * ROLLOUT, 0.5


@pytest.mark.slow
def test_speed_bot_learns_to_walk_well_above_random():
    trained = evaluate_body(SPEED_BOT, WALKER, 'ppo', LEARNING_STEPS, seed=0)
    random = random_policy_return(SPEED_BOT, WALKER, seed=0)
    assert trained.fitness > random + LEARNING_MARGIN, (trained.fitness, random)


def test_same_seed_same_fitness_and_policy():
    a = evaluate_body(SPEED_BOT, WALKER, 'ppo', 2 * ROLLOUT, seed=5)
    b = evaluate_body(SPEED_BOT, WALKER, 'ppo', 2 * ROLLOUT, seed=5)
    c = evaluate_body(SPEED_BOT, WALKER, 'ppo', 2 * ROLLOUT, seed=6)
    assert a.fitness == b.fitness and a.env_steps == b.env_steps
    obs = np.random.default_rng(0).normal(size=(8, a.controller.model.observation_space.shape[0]))
    act = [np.array([ctl(o) for o in obs]) for ctl in (a.controller, b.controller, c.controller)]
    assert np.array_equal(act[0], act[1]) and not np.array_equal(act[0], act[2])


def test_progress_per_update_and_budget_rounded_up_to_whole_updates():
    seen = []
    out = evaluate_body(SPEED_BOT, WALKER, 'ppo', 2 * ROLLOUT + 1, seed=0, progress=lambda *a: seen.append(a))
    assert [s for s, _, _ in seen] == [ROLLOUT, 2 * ROLLOUT, 2 * ROLLOUT + 1]
    assert all(t == 2 * ROLLOUT + 1 for _, t, _ in seen)
    assert out.env_steps == 3 * ROLLOUT + ppo.N_EVAL_EPISODES * 500
    assert out.sim_time_s > 0 and out.learn_time_s > 0


def test_cancel_stops_training_at_the_next_env_step():
    calls = []

    def cancel_after_100_vector_steps():
        calls.append(1)
        return len(calls) > 100
    with pytest.raises(Cancelled):
        evaluate_body(SPEED_BOT, WALKER, 'ppo', 10**7, seed=0, should_cancel=cancel_after_100_vector_steps)
    assert len(calls) == 101


def test_warm_up_leaves_later_evaluations_unchanged():
    before = evaluate_body(SPEED_BOT, WALKER, 'ppo', ROLLOUT, seed=3)
    assert warm_up(WALKER, 'ppo') > 0
    after = evaluate_body(SPEED_BOT, WALKER, 'ppo', ROLLOUT, seed=3)
    assert after.fitness == before.fitness and after.env_steps == before.env_steps


def test_an_evaluation_leaves_no_log_folder_behind(tmp_path, monkeypatch):
    import tempfile
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))  # where sb3 would make its SB3-<time> folder
    evaluate_body(SPEED_BOT, WALKER, 'ppo', ROLLOUT, seed=0)
    assert list(tmp_path.iterdir()) == []
