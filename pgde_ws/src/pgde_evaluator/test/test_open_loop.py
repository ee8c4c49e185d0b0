"""The cheap evaluation mode: a real ranking of bodies, deterministic, within its budget, cancellable."""

import math

import numpy as np
import pytest

from pgde_core import SPEED_BOT, InvalidBodyError
from pgde_evaluator.episodes import Cancelled
from pgde_evaluator.evaluation import (DEFAULT_STEPS, EVALUATION_MODES, EvaluationOutcome, evaluate_body,
                                       random_policy_return)
from pgde_evaluator.open_loop import PeriodicGait

WALKER = 'pgde/Walker-v0'
STEPS = 6_000  # 12 fitting episodes on Walker: enough to rank these bodies, half the default


def test_better_body_ranks_above_worse_body():
    good = evaluate_body(SPEED_BOT, WALKER, 'open_loop', STEPS, seed=0).fitness
    # A flat rigid bar with a single actuator at one end can only rock and shuffle.
    bar = evaluate_body(np.array([[1, 1, 1, 1, 3]]), WALKER, 'open_loop', STEPS, seed=0).fitness
    assert good > 0.5 and good > 5 * max(bar, 0.01)


def test_fitted_gait_beats_random_actions_on_the_same_body():
    fitted = evaluate_body(SPEED_BOT, WALKER, 'open_loop', STEPS, seed=1).fitness
    assert fitted > random_policy_return(SPEED_BOT, WALKER, seed=1) + 0.5


def test_deterministic_in_seed_and_reports_its_costs():
    a = evaluate_body(SPEED_BOT, WALKER, 'open_loop', 2_000, seed=3)
    b = evaluate_body(SPEED_BOT, WALKER, 'open_loop', 2_000, seed=3)
    assert isinstance(a, EvaluationOutcome)
    assert a.fitness == b.fitness and a.env_steps == b.env_steps
    # fitting rollouts (<= 500 steps; they end early when the robot falls out of the world) until the
    # budget is spent, at least one whole episode among them, then one evaluation episode of <= 500 steps
    assert 2_000 <= a.env_steps <= 2_000 + 500 + 500
    assert math.isclose(a.sim_time_s + a.learn_time_s, a.wall_time_s, rel_tol=1e-6)


def test_a_budget_under_one_episode_still_fits_on_a_whole_episode():
    out = evaluate_body(SPEED_BOT, WALKER, 'open_loop', 100, seed=0)
    # one gait screened on a quarter episode (125 steps), the same gait whole (500), the evaluation (500)
    assert out.env_steps == 125 + 500 + 500


def test_progress_reaches_the_budget_and_cancel_stops_within_one_step():
    seen = []
    evaluate_body(SPEED_BOT, WALKER, 'open_loop', 5_000, seed=0, progress=lambda *a: seen.append(a))
    done = [s for s, _, _ in seen]  # one report per batch of rollouts (16 screenings of 125 steps, 4 episodes of 500)
    assert done == sorted(set(done)) and done[-1] == 5_000 and all(t == 5_000 for _, t, _ in seen)
    assert len(done) >= 3 and all(0 < b - a <= 2_000 for a, b in zip([0] + done, done))
    calls = []

    def cancel_after_100_steps():
        calls.append(1)
        return len(calls) > 100
    with pytest.raises(Cancelled):
        evaluate_body(SPEED_BOT, WALKER, 'open_loop', 10**6, seed=0, should_cancel=cancel_after_100_steps)
    assert len(calls) == 101


def test_gait_stays_in_the_action_box():
    gait = PeriodicGait(np.array(SPEED_BOT, dtype=np.uint8), np.array([0.3, 0.9, 0.1, 0.7]))
    actions = np.array([gait(None) for _ in range(200)])
    assert actions.shape == (200, 10) and actions.min() >= 0.6 - 1e-6 and actions.max() <= 1.6 + 1e-6


@pytest.mark.parametrize('mode', EVALUATION_MODES)
def test_bad_requests_raise_clear_errors(mode):
    with pytest.raises(InvalidBodyError, match='disconnected'):
        evaluate_body(np.array([[3, 0, 3]]), WALKER, mode, 100)
    with pytest.raises(ValueError, match='unknown task'):
        evaluate_body(SPEED_BOT, 'pgde/Nope-v0', mode, 100)
    for steps in (0, -5, True, 2.5):
        with pytest.raises(ValueError, match='steps'):
            evaluate_body(SPEED_BOT, WALKER, mode, steps)
    with pytest.raises(ValueError, match='unknown evaluation mode'):
        evaluate_body(SPEED_BOT, WALKER, 'magic', 100)
    assert DEFAULT_STEPS['ppo'] == 50_000 and mode in DEFAULT_STEPS


def test_cli_prints_fitness_and_time_and_writes_a_gif(tmp_path, capsys):
    from PIL import Image

    from pgde_core import save_body_json
    from pgde_evaluator.evaluate import main
    save_body_json(SPEED_BOT, tmp_path / 'body.json')
    gif = tmp_path / 'out.gif'
    assert main(['--task', WALKER, '--body', str(tmp_path / 'body.json'), '--mode', 'open_loop', '--steps', '1000',
                 '--gif', str(gif), '--quiet']) == 0
    out = capsys.readouterr().out
    fitness = float(out.split('fitness ')[1].split()[0])
    assert 'time ' in out and f'episode return {fitness:.4f}' in out  # the GIF replays the scored gait
    assert Image.open(gif).n_frames > 100
    assert main(['--body', str(tmp_path / 'missing.json')]) == 2


# One evaluation printed exactly, in a fresh interpreter (the numeric back-ends are chosen at import): a body
# that evolution found, whose fitness moved in the last bits with OpenBLAS's kernels before the evaluator
# stopped using BLAS.
EVALUATE_ONCE = ("from pgde_evaluator.evaluation import evaluate_body; "
                 "body = [[4, 3, 4, 3, 2], [0, 0, 3, 0, 0], [0, 0, 4, 3, 0], [3, 4, 4, 3, 3], [1, 3, 3, 0, 0]]; "
                 "print(evaluate_body(body, 'pgde/Pusher-v0', 'open_loop', 1_500, seed=1826343486).fitness.hex())")


@pytest.mark.slow
def test_the_fitness_does_not_depend_on_the_cpus_vector_kernels():
    # OpenBLAS and numpy pick their kernels by CPU (AVX-512 hosts take other rounding paths, numpy issue
    # 23523); the evaluator uses neither BLAS nor numpy's transcendental vector loops where a fitness
    # depends on them, so forcing other kernels here changes no bit (docs/evaluator.md, "Determinism")
    import os
    import subprocess
    import sys

    def fitness(**env):
        return subprocess.run([sys.executable, '-c', EVALUATE_ONCE], env=dict(os.environ, **env), check=True,
                              capture_output=True, text=True, timeout=300).stdout.strip().splitlines()[-1]
    default = fitness()
    assert fitness(OPENBLAS_CORETYPE='Prescott') == default
    assert fitness(NPY_DISABLE_CPU_FEATURES='X86_V3') == default
