"""Agreement with EvoGym's measured behaviour (pgde_bench.fidelity, bench_fidelity, calibrate)."""

import json
import math
import multiprocessing

import gymnasium
import numpy as np
import pytest

import pgde_evaluator.tasks  # noqa: F401  (registers the envs)
from pgde_bench import bench_fidelity, calibrate, fidelity
from pgde_evaluator import sim

REF = fidelity.load_reference()

# The CI-sized check: Walker-v0, the first 24 bodies x 5 moving gaits (about 15 s on 2 cores).  At the shipped
# constants these pairs measure rho_dx 0.84, rho_best_gait 0.87, scale 0.99 (before the friction of the travel
# limits' moves, LimitFriction: 0.85 / 0.88 / 0.99; with friction 0.05: 0.83 /
# 0.88 / 1.00; at 3 substeps 0.85 / 0.84 / 0.99; with contact circles of radius 0.035: 0.81 / 0.79 / 1.06;
# with circles between the robot's points for its self-contact: 0.70 / 0.75 / 1.10; with Chipmunk joints
# for the travel limits and Coulomb friction 0.4: 0.57 / 0.76 / 0.97; the simulator before any
# calibration: rho_dx 0.41 on Walker's calibration part, scale 0.59); the floors sit a little below, so
# that a change that breaks the physics fails.
CI_TASK, CI_BODIES = 'Walker-v0', range(24)
RHO_DX_FLOOR, RHO_BEST_GAIT_FLOOR = 0.8, 0.8
SCALE_RANGE = (0.75, 1.3)


def test_reference_is_shipped_whole():
    assert set(REF['tasks']) == {'Walker-v0', 'UpStepper-v0', 'Pusher-v0', 'ObstacleTraverser-v0',
                                 'BridgeWalker-v0', 'DownStepper-v0'}
    assert len(REF['bodies']) == 65 and REF['tasks']['DownStepper-v0']['n_bodies'] == 41
    for task in REF['tasks'].values():
        assert len(task['results']) == task['n_bodies']
        assert all(len(gaits) == len(REF['gaits']) for gaits in task['results'])


def test_gait_actions_follow_the_reference_formula():
    body = np.array(REF['bodies'][0])                  # speed_bot: actuators row-major
    gait = next(g for g in REF['gaits'] if g['name'] == 'colwave12')
    actions = fidelity.gait_actions(body, gait, 20)
    rows, cols = np.nonzero(np.isin(body, (3, 4)))
    i, t = 4, 7
    assert actions.shape == (20, len(rows))
    assert actions[t, i] == pytest.approx(1.1 + 0.5 * math.sin(2 * math.pi * t / 12 + 2 * math.pi * cols[i] / 5))
    rest = next(g for g in REF['gaits'] if g['period'] is None)
    assert (fidelity.gait_actions(body, rest, 3) == 1.0).all()
    # a perturbed gait (lab/scripts/fidelity_ceiling.py) carries its own amplitude and period
    changed = fidelity.gait_actions(body, dict(gait, amplitude=0.48, period=12.5), 20)
    assert changed[t, i] == pytest.approx(1.1 + 0.48 * math.sin(2 * math.pi * t / 12.5 + 2 * math.pi * cols[i] / 5))


def test_validation_part_is_every_body_3_mod_4():
    parts = fidelity.split(65)
    assert parts['validation'].tolist() == list(range(3, 65, 4))
    assert not set(parts['validation']) & set(parts['calibration'])
    assert len(parts['calibration']) + len(parts['validation']) == 65


# BridgeWalker-v0 takes over 10 s (its bridge of many voxels), the others a second or two
@pytest.mark.parametrize('task', [pytest.param(t, marks=pytest.mark.slow) if t == 'BridgeWalker-v0' else t
                                  for t in sorted(REF['tasks'])])
def test_start_positions_are_evogyms(task):
    # same placement and the same points: EvoGym gives two voxels that touch only at a corner a point
    # each there, so the centre of mass at step 0 agrees for every reference body
    for i in range(REF['tasks'][task]['n_bodies']):
        env = gymnasium.make(f'pgde/{task}', body=np.array(REF['bodies'][i])).unwrapped
        env.reset(seed=0)
        np.testing.assert_allclose(env.com() * 10, REF['tasks'][task]['results'][i][0]['com'][0], atol=1e-3)


def test_voxels_touching_only_at_a_corner_get_a_point_each():
    assert len(sim.build_mesh(np.array([[3, 0], [3, 3]]), (0.0, 0.0)).points) == 8     # an L shares corners
    # (0,1) and (1,0) meet only at corner (1,1), which the other voxels do not touch: 15 corners, 16 points
    mesh = sim.build_mesh(np.array([[0, 3, 3], [3, 0, 3], [3, 3, 3]]), (0.0, 0.0))
    assert len(mesh.points) == 16
    same = np.argwhere((np.abs(mesh.points[:, None] - mesh.points[None]).sum(-1) < 1e-12)
                       & ~np.eye(len(mesh.points), dtype=bool))
    assert len(same) == 2                               # one pair of points at the same place ...
    i, j = same[0]
    assert not any({i, j} == set(s) for s in mesh.springs.tolist())   # ... not joined by a spring


@pytest.mark.slow
def test_ci_sized_fidelity_check():
    # on both of CI's cores; spawned, not forked: the test process may hold ROS threads
    with multiprocessing.get_context('spawn').Pool(2) as pool:
        ours, evo = fidelity.replay_pairs([CI_TASK], lambda n: CI_BODIES, pool=pool)
    figures = fidelity.score(ours, evo)
    assert figures['rho_dx'] >= RHO_DX_FLOOR, figures
    assert figures['rho_best_gait'] >= RHO_BEST_GAIT_FLOOR, figures
    assert SCALE_RANGE[0] <= figures['scale'] <= SCALE_RANGE[1], figures
    assert figures['end_agreement'] >= 0.95, figures


def test_symmetric_bodies_under_symmetric_gaits_stay_nearly_put():
    # solid_h_act, solid_v_act and checker_h_v under rowwave25 and sync25 (left-right symmetric):
    # EvoGym moves them 1.4 voxels on average, ours 0.72 at the shipped constants (0.84 before LimitFriction; 2.3 at
    # 3 substeps; 3.5 with contact circles of radius 0.035, which pushed solid_h_act under sync25 15.9 voxels to
    # the left, off the terrain's
    # rounded end).  Chipmunk's sequential solver breaks the symmetry a little, and EvoGym's
    # position-only travel limits, which we now share, amplify any turn (docs/simulator.md); with joints
    # for the limits it was 1.9, and with 4 solver iterations 6.3.
    gaits = [g for g in REF['gaits'] if g['name'] in ('rowwave25', 'sync25')]
    dx = [fidelity.replay('Walker-v0', REF['bodies'][REF['body_names'].index(name)], g)[0].dx
          for name in ('solid_h_act', 'solid_v_act', 'checker_h_v') for g in gaits]
    assert np.mean(np.abs(dx)) < 3.5, dx


def test_score_orders_better_figures_higher():
    good = {'rho_dx': 0.9, 'rho_best_gait': 0.9, 'scale': 1.0, 'end_agreement': 1.0}
    worse = {**good, 'scale': 0.5}
    worst = {**worse, 'rho_dx': 0.2}
    assert calibrate.score({'t': good}) > calibrate.score({'t': worse}) > calibrate.score({'t': worst})


def test_local_search_keeps_only_moves_that_gain(tmp_path, monkeypatch):
    # a made-up score that rises as k_soft falls and ignores every other constant: the search must
    # move k_soft down to the edge of its range, keep the rest, never try a constant set twice, and
    # stop after a pass that moves nothing; a search started from its output has nothing left to try
    def fake_evaluate(physics, tasks, every, pool):
        return {'t': {'rho_dx': 0.5 - 1e-6 * physics.k_soft, 'rho_best_gait': 0.5, 'scale': 1.0, 'end_agreement': 1.0}}
    monkeypatch.setattr(calibrate, 'evaluate', fake_evaluate)
    monkeypatch.setattr(calibrate.fidelity, 'steps_per_second', lambda physics: 1.0)
    out = tmp_path / 'local.json'
    calibrate.main(['--search', 'local', '--trials', '100', '--workers', '1', '--out', str(out)])
    result = json.loads(out.read_text())
    tried = [calibrate._key(t['physics']) for t in result['trials']]
    assert len(set(tried)) == len(tried) < 100
    best = result['best']['physics']
    assert best['k_soft'] == pytest.approx(sim.PHYSICS.k_soft / calibrate.LOCAL_FACTOR)   # once more leaves the range
    assert all(best[n] == getattr(sim.PHYSICS, n) for n in calibrate.SPACE if n != 'k_soft')
    last_pass = result['trials'][-2 * (len(calibrate.SPACE) - 1):]      # k_soft's two neighbours: out of range, tried
    assert all(t['physics']['k_soft'] == best['k_soft'] and t['score'] <= result['best']['score'] for t in last_pass)
    assert all(calibrate.SPACE[n][0] <= t['physics'][n] <= calibrate.SPACE[n][1]
               for t in result['trials'] for n in calibrate.SPACE)
    again = tmp_path / 'again.json'
    calibrate.main(['--search', 'local', '--start', str(out), '--workers', '1', '--out', str(again)])
    assert json.loads(again.read_text())['trials'] == result['trials']
    (tmp_path / 'bad.json').write_text('{"trials": [')
    # a constant no longer in the model
    older_model = dict(result, best=dict(result['best'], physics=dict(best, spring_damping=0.5)))
    (tmp_path / 'older.json').write_text(json.dumps(older_model))
    for bad in (['--start', str(tmp_path / 'bad.json')], ['--start', str(out), '--every', '2'],
                ['--start', str(tmp_path / 'older.json')]):
        with pytest.raises(SystemExit):
            calibrate.main(['--search', 'local', '--workers', '1', '--out', str(tmp_path / 'x.json'), *bad])


def test_bench_fidelity_prints_json_with_split_names(capsys, monkeypatch):
    # one task's calibration/validation figures, replayed on 8 bodies to keep the test short
    monkeypatch.setattr(fidelity, 'replay_pairs', _first_bodies(8, fidelity.replay_pairs))
    bench_fidelity.main(['--tasks', 'Walker-v0', '--split', '--json', '--workers', '1'])
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    row = result['Walker-v0']
    for name in bench_fidelity.FIGURES:
        assert f'{name}_calibration' in row and f'{name}_validation' in row
    assert result['steps_per_s'] > 0 and set(result['static']) == set(REF['body_names'][:5])


def _first_bodies(n, replay_pairs):
    def limited(tasks, select=range, physics=sim.PHYSICS, pool=None):
        return replay_pairs(tasks, lambda k: list(select(k))[:n], physics, pool)
    return limited


def measured_file(tmp_path, bodies, gaits=None):
    """A file as lab/scripts/evogym_measure.py writes it, here made of reference episodes (no EvoGym needed)."""
    path = tmp_path / 'measured.json'
    path.write_text(json.dumps({'task': 'Walker-v0', 'gaits': gaits or fidelity.gait_names(),
                                'bodies': [REF['bodies'][i] for i in bodies],
                                'results': [REF['tasks']['Walker-v0']['results'][i] for i in bodies]}))
    return path


def test_measured_bodies_replay_like_the_reference(tmp_path):
    task, ours, evo = fidelity.replay_measured(measured_file(tmp_path, [2, 5]))
    ref_ours, ref_evo = fidelity.replay_pairs([task], lambda n: [2, 5])
    assert [e.dx for e in ours[1]] == [e.dx for e in ref_ours[(task, 5)]]
    assert [e.dx for e in evo[0]] == [e.dx for e in ref_evo[(task, 2)]]


def test_measured_file_with_other_gaits_is_refused(tmp_path):
    with pytest.raises(ValueError, match='gaits'):
        fidelity.replay_measured(measured_file(tmp_path, [0], gaits=['colwave12']))
