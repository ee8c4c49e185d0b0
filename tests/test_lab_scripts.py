"""The measurement scripts in lab/scripts/ that feed the docs, checked on data they can make without EvoGym."""

import argparse
import dataclasses
import importlib.util
import json
from pathlib import Path

import pytest

from pgde_bench import fidelity

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / 'lab' / 'scripts'


def load_script(name):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f'{name}.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def perturbed_file(tmp_path, task, indices, amplitude, results=None):
    """A file as `evogym_measure.py perturbed` writes it; by default EvoGym's own reference episodes."""
    ref = fidelity.load_reference()
    path = tmp_path / f'{task}.json'
    path.write_text(json.dumps({
        'task': task, 'gaits': fidelity.gait_names(), 'reference_indices': indices, 'amplitude': amplitude,
        'period_scale': 1.0, 'results': results or [ref['tasks'][task]['results'][i] for i in indices]}))
    return path


def test_fidelity_ceiling_scores_each_pair_on_its_own_bodies(tmp_path):
    # EvoGym "perturbed" by nothing (amplitude 0.5, the reference's own episodes) agrees with itself
    # perfectly, and so does ours; ours against EvoGym is bench_fidelity's figure on the same bodies
    ceiling = load_script('fidelity_ceiling')
    result = ceiling.compare(perturbed_file(tmp_path, 'Walker-v0', [3, 7, 11, 2], 0.5), pool=None)
    assert set(result['parts']) == {'validation', 'calibration'}
    rows = result['parts']['validation']
    for pair in ('evogym~evogym', 'ours~ours'):
        assert rows[pair]['rho_dx'] == pytest.approx(1.0) and rows[pair]['end_agreement'] == 1.0
    ours, evo = fidelity.replay_pairs(['Walker-v0'], lambda n: [3, 7, 11])
    assert rows['ours~evogym']['rho_dx'] == pytest.approx(fidelity.score(ours, evo)['rho_dx'])
    for figure in ('rho_dx', 'scale', 'end_agreement', 'scale_by_gait'):
        assert rows['ours~evogym (perturbed)'][figure] == rows['ours~evogym'][figure]
    # per moving gait, and on the pairs it moves farthest: 1 where a simulator meets itself
    assert set(rows['ours~ours']['scale_by_gait']) == {g['name'] for g in fidelity.load_reference()['gaits']
                                                       if g['period'] is not None}
    assert all(v == pytest.approx(1.0) for v in rows['ours~ours']['scale_by_gait'].values())
    assert rows['ours~ours']['scale_top_decile'] == pytest.approx(1.0)
    # on the tenth of the pairs that the first moves farthest: of 2 bodies x 5 moving gaits, the one pair
    from types import SimpleNamespace as Ep
    gaits = fidelity.load_reference()['gaits']
    moving = [j for j, g in enumerate(gaits) if g['period'] is not None]
    first = {0: [Ep(dx=float(j)) for j in range(len(gaits))], 1: [Ep(dx=-0.5 * j) for j in range(len(gaits))]}
    second = {k: [Ep(dx=2.0) for _ in gaits] for k in first}
    assert ceiling.scale_where_first_is_generous(first, second, gaits) == pytest.approx(max(moving) / 2.0)
    assert result['parts']['calibration']['evogym~evogym']['n_bodies'] == 1


def test_fidelity_ceiling_perturbs_our_gaits_as_the_file_says_and_refuses_other_files(tmp_path):
    ceiling = load_script('fidelity_ceiling')
    gaits = ceiling.perturbed_gaits({'task': 'Walker-v0', 'gaits': fidelity.gait_names(),
                                     'amplitude': 0.48, 'period_scale': 1.04})
    ref = fidelity.load_reference()['gaits']
    for changed, original in zip(gaits, ref):
        if original['period'] is None:
            assert changed == original
        else:
            assert changed['amplitude'] == 0.48 and changed['period'] == pytest.approx(original['period'] * 1.04)
    not_perturbed = tmp_path / 'episodes.json'
    not_perturbed.write_text(json.dumps({'task': 'Walker-v0', 'gaits': fidelity.gait_names(), 'results': []}))
    with pytest.raises(ValueError, match='perturbed'):
        ceiling.compare(not_perturbed, pool=None)
    with pytest.raises(ValueError, match='gaits'):
        ceiling.perturbed_gaits({'task': 'Walker-v0', 'gaits': ['colwave12'], 'amplitude': 0.48, 'period_scale': 1.0})


def gait_search_file(evogym_measure, task, bodies, gaits):
    """A file as `evogym_measure.py gait-search` writes it, with made-up EvoGym results."""
    return {'task': task, 'gaits': gaits.tolist(), 'bodies': [b.tolist() for b in bodies],
            'first_actions': [[evogym_measure.periodic_gait_action(bodies[0], z, t).tolist() for t in range(3)]
                              for z in gaits],
            'results': [[{'return': 1.0 + g, 'x_max': 10.0 + g, 'dx': 2.0 * g - 1.0, 'steps': 500}
                         for g in range(len(gaits))] for _ in bodies]}


def test_open_loop_ceiling_replays_the_evogym_sides_gaits_and_refuses_other_ones():
    # the EvoGym side (its own interpreter, so its own copy of the formula) must draw exactly our
    # PeriodicGait, or the comparison of the two simulators' ceilings compares two controllers
    import numpy as np
    from pgde_evaluator.open_loop import PeriodicGait
    evogym_measure, ceiling = load_script('evogym_measure'), load_script('open_loop_ceiling')
    from pgde_core import SPEED_BOT
    speed_bot = np.array(evogym_measure.SPEED_BOT)
    assert np.array_equal(speed_bot, SPEED_BOT)  # its own copy, as it runs where pgde_core is not installed
    gaits = np.random.default_rng(0).random((2, 4))
    for z in gaits:
        ours = PeriodicGait(speed_bot, z)
        for t in range(40):
            assert np.allclose(ours(None), evogym_measure.periodic_gait_action(speed_bot, z, t), atol=1e-6)
    rows = ceiling.compare(gait_search_file(evogym_measure, 'Walker-v0', [speed_bot], gaits), extra_gaits=1)
    assert rows[0]['body'] == 'speed_bot' and rows[0]['ours_extra_x_max_any'] > 0
    assert rows[0]['evogym'] == {'best_return': 2.0, 'x_max_of_best': 11.0, 'x_max_any': 11.0}
    ours = rows[0]['ours']
    assert np.isfinite(ours['best_return']) and ours['x_max_any'] >= ours['x_max_of_best'] > 0
    other = gait_search_file(evogym_measure, 'Walker-v0', [speed_bot], gaits)
    other['first_actions'][1][0][0] += 0.1
    with pytest.raises(ValueError, match='PeriodicGait'):
        ceiling.compare(other)


def test_gait_search_draws_periods_in_the_range_asked_and_the_pairs_are_compared_per_period():
    import numpy as np
    from pgde_evaluator.open_loop import PeriodicGait
    evogym_measure, ceiling = load_script('evogym_measure'), load_script('open_loop_ceiling')
    body = np.array(evogym_measure.SPEED_BOT)
    # the default is the whole family: the same numbers as a plain draw in the unit cube
    assert np.array_equal(evogym_measure.random_gaits(np.random.default_rng(4), 5),
                          np.random.default_rng(4).random((5, 4)))
    short = evogym_measure.random_gaits(np.random.default_rng(4), 200, (6.0, 12.0))
    periods = [PeriodicGait(body, z).period for z in short]
    assert 6.0 <= min(periods) and max(periods) <= 12.0 and max(periods) - min(periods) > 5.0
    gaits = np.vstack([evogym_measure.random_gaits(np.random.default_rng(5), 3, (6.0, 8.0)),
                       evogym_measure.random_gaits(np.random.default_rng(6), 3, (20.0, 30.0))])
    measured = gait_search_file(evogym_measure, 'Walker-v0', [body], gaits)
    measured['results'][0][5]['steps'] = 321          # EvoGym's solver went unstable: not a pair to compare
    rows = ceiling.compare(measured)
    table = {(c['period_from'], c['period_to']): c for c in ceiling.by_period(rows)}
    assert table[(6.0, 120.0)]['n'] == 5 and table[(6.0, 120.0)]['ended_apart'] == 1
    assert table[(6.0, 8.0)]['n'] == 3 and table[(14.0, 120.0)]['n'] == 2
    assert table[(8.0, 10.0)] == {'n': 0, 'ended_apart': 0, 'period_from': 8.0, 'period_to': 10.0}
    short_pairs = rows[0]['pairs'][:3]
    figures = table[(6.0, 8.0)]
    assert figures['return_evogym'] == np.mean([1.0, 2.0, 3.0])
    assert np.isclose(figures['scale'], np.mean([abs(p['ours']['dx']) for p in short_pairs]) / np.mean([1.0, 1.0, 3.0]))
    assert -1.0 <= figures['rho_dx'] <= 1.0 and figures['scale_top'] > 0


@pytest.mark.slow
def test_evolved_in_evogym_recovers_the_fitted_gait_and_refits_the_bags_fitness(tmp_path, monkeypatch):
    # export repeats each run's evaluation with the run's own seed and refuses when the fitness differs
    # from the bag's; the gait it hands to EvoGym must redraw the fitted one exactly
    import shutil
    import numpy as np
    from pgde_evaluator.open_loop import PeriodicGait
    evolved = load_script('evolved_in_evogym')
    body = np.array([[3, 3, 4, 0, 1], [1, 4, 3, 2, 2], [0, 3, 4, 4, 1], [1, 1, 3, 0, 0], [2, 4, 0, 3, 3]])
    fitted = PeriodicGait(body, np.array([0.4, 0.9, 0.2, 0.7]))
    again = PeriodicGait(body, evolved.gait_numbers(body, fitted))
    assert np.allclose([again(None) for _ in range(30)], [fitted(None) for _ in range(30)])
    bag = ROOT / 'lab/results/tuning-screened-elite/bags/Pusher-v0/pgde/seed100.mcap'
    (tmp_path / 'Pusher-v0' / 'pgde').mkdir(parents=True)
    shutil.copy(bag, tmp_path / 'Pusher-v0' / 'pgde' / 'seed100.mcap')
    args = argparse.Namespace(bench_out=str(tmp_path), task='Pusher-v0', random_gaits=1, seed=3,
                              out=str(tmp_path / 'ours.json'))
    data = evolved.export(args)
    assert [r['method'] for r in data['runs']] == ['pgde'] and len(data['gaits'][0]) == 2
    # the fitted gait replayed from reset(seed=0) scores the bag's fitness: the tasks do not draw from the seed
    assert data['ours'][0][0]['return'] == pytest.approx(data['runs'][0]['fitness'], rel=evolved.REFIT_TOLERANCE)
    assert np.isfinite(data['repeat_fitness'][0]) and data['repeat_fitness'][0] != data['runs'][0]['fitness']
    # a bag of the evaluator before it was made CPU-independent, refitted on another kind of CPU, differs a little
    true_evaluate = evolved.evaluate_body

    def evaluate_off_by(delta):
        def evaluate(*a, **kw):
            outcome = true_evaluate(*a, **kw)
            return dataclasses.replace(outcome, fitness=outcome.fitness + delta)
        return evaluate
    monkeypatch.setattr(evolved, 'evaluate_body', evaluate_off_by(0.005))
    evolved.export(args)
    monkeypatch.setattr(evolved, 'evaluate_body', evaluate_off_by(0.1))
    with pytest.raises(ValueError, match='the bag says'):
        evolved.export(args)


def test_evolved_in_evogym_compares_per_body_and_method_and_checks_the_evogym_sides_gaits():
    import numpy as np
    evogym_measure, evolved = load_script('evogym_measure'), load_script('evolved_in_evogym')
    rng = np.random.default_rng(0)
    bodies = [np.array(evogym_measure.SPEED_BOT)] * 4
    gaits = [rng.random((2, 4)) for _ in bodies]
    ours = {'task': 'Walker-v0', 'bodies': [b.tolist() for b in bodies], 'gaits': [g.tolist() for g in gaits],
            'runs': [{'method': m, 'seed': s, 'fitness': f} for m, s, f in
                     [('ga', 0, 1.0), ('ga', 1, 2.0), ('pgde', 0, 3.0), ('pgde', 1, 4.0)]],
            'ours': [[{'return': f}, {'return': -f}] for f in (1.0, 2.0, 3.0, 4.0)],
            'repeat_fitness': [1.5, 1.0, 3.0, 4.5]}
    evogym = {'task': 'Walker-v0', 'first_actions': [evogym_measure.first_actions(b, g) for b, g in zip(bodies, gaits)],
              'results': [[{'return': f / 2}, {'return': f}] for f in (1.0, 2.0, 3.0, 4.0)]}
    fit = {'task': 'Walker-v0', 'runs': ours['runs'], 'results': [{'fitness': f} for f in (2.0, 1.0, 4.0, 3.0)]}
    result = evolved.compare(ours, evogym, fit, evogym_fits_ours=[2.5, 3.0, 2.0, 1.0])
    assert result['rho_fitted'] == pytest.approx(1.0) and result['rho_random_best'] == pytest.approx(-1.0)
    assert result['rho_fitness'] == pytest.approx(0.6) and result['rho_fitness_repeat'] == pytest.approx(0.8)
    assert result['rho_evogym_fit'] == pytest.approx(-0.8)
    assert result['per_method']['pgde'] == pytest.approx({'fitness': 3.5, 'fitness_repeat': 3.75, 'fitness_evogym': 3.5,
                                                          'evogym_fit_ours': 1.5, 'fitted_ours': 3.5,
                                                          'fitted_evogym': 1.75, 'random_ours': -3.5,
                                                          'random_evogym': 3.5, 'n': 2})
    # every body in one period bin of the gait fitted in ours; the fit file records no gait, so none in EvoGym's
    cells = [c for c in result['by_period'] if c['gait'] == 'fitted in ours' and c['n']]
    assert sum(c['n'] for c in cells) == 4
    assert sum(c['n'] * c['ours'] for c in cells) == pytest.approx(1.0 + 2.0 + 3.0 + 4.0)
    assert sum(c['n'] for c in result['by_period'] if c['gait'] == 'fitted in EvoGym') == 0
    assert set(evolved.compare(ours, evogym, fit, leave_out=['ga'])['per_method']) == {'pgde'}
    with pytest.raises(ValueError, match='fit file'):
        evolved.compare(ours, evogym, dict(fit, runs=ours['runs'][:3]))
    evogym['first_actions'][2][1][0][0] += 0.1
    with pytest.raises(ValueError, match='PeriodicGait'):
        evolved.compare(ours, evogym)
    with pytest.raises(ValueError, match='not of these bodies'):
        evolved.compare(ours, dict(evogym, results=evogym['results'][:3]))


def test_evogym_measure_fit_runs_our_open_loop_evaluator_unchanged(tmp_path, monkeypatch):
    # `fit` must give what our evaluator gives, only on EvoGym's env; here a stand-in evogym module and one
    # of our tasks take EvoGym's place, so the fitness must equal evaluate_body's for the same seed and steps
    import sys
    import types
    import numpy as np
    from pgde_evaluator import open_loop
    from pgde_evaluator.evaluation import evaluate_body
    evogym_measure = load_script('evogym_measure')
    monkeypatch.setattr(open_loop, 'make_env', open_loop.make_env)   # restored afterwards
    monkeypatch.setattr(sys, 'path', list(sys.path))
    monkeypatch.setitem(sys.modules, 'evogym', types.ModuleType('evogym'))
    monkeypatch.setitem(sys.modules, 'evogym.envs', types.ModuleType('evogym.envs'))
    body = np.array(evogym_measure.SPEED_BOT)
    request = tmp_path / 'evolved.json'
    request.write_text(json.dumps({'task': 'pgde/Walker-v0', 'bodies': [body.tolist()],
                                   'runs': [{'method': 'ga', 'seed': 0, 'fitness': 0.0, 'eval_seed': 5,
                                             'mode': 'open_loop', 'steps': 900}]}))
    evogym_measure.main(['fit', str(request), '--out', str(tmp_path / 'fit.json')])
    result = json.loads((tmp_path / 'fit.json').read_text())
    assert result['results'][0]['fitness'] == evaluate_body(body, 'pgde/Walker-v0', 'open_loop', steps=900,
                                                            seed=5).fitness
    # the gait it recorded is the fitted one: played in ours (here the same env) it scores that fitness again
    evolved = load_script('evolved_in_evogym')
    replayed = evolved.evogym_fits_in_ours({'task': 'Walker-v0', 'bodies': [body.tolist()]}, result)
    assert replayed == [pytest.approx(result['results'][0]['fitness'])]


def test_physics_digest_is_the_same_for_the_same_physics_and_differs_for_other(monkeypatch):
    # the check that a speed-up simulates the same physics bit for bit: reproducible, and it sees a change
    # of one constant's last bit
    script = load_script('physics_digest')
    first = script.digest(['Walker-v0', 'Pusher-v0'], 5)
    assert script.digest(['Walker-v0', 'Pusher-v0'], 5) == first
    from pgde_evaluator import sim
    monkeypatch.setattr(sim, 'ENV_DT', sim.ENV_DT * (1 + 2 ** -52))
    assert script.digest(['Walker-v0', 'Pusher-v0'], 5) != first
    with pytest.raises(SystemExit):
        script.main(['--steps', '0'])


def test_reevaluate_bests_evaluates_each_final_best_again_at_another_seed(tmp_path, monkeypatch):
    import shutil
    script = load_script('reevaluate_bests')
    bag = ROOT / 'lab/results/tuning-screened-elite/bags/Pusher-v0/pgde/seed100.mcap'
    (tmp_path / 'Pusher-v0' / 'pgde').mkdir(parents=True)
    shutil.copy(bag, tmp_path / 'Pusher-v0' / 'pgde' / 'seed100.mcap')
    seen = []

    def evaluate(body, task, mode, steps, seed):
        seen.append((task, mode, steps, seed))
        return dataclasses.make_dataclass('Outcome', ['fitness'])(1.5)
    monkeypatch.setattr(script, 'evaluate_body', evaluate)
    result = script.reevaluate(tmp_path, 'Pusher-v0')
    [run] = result['runs']
    # the bench's own evaluator, at the run's evaluation seed of that body moved by the offset
    assert seen == [('pgde/Pusher-v0', 'open_loop', run['steps'], run['eval_seed'] + script.REPEAT_SEED_OFFSET)]
    assert run['again'] == 1.5 and result['methods']['pgde'] == {'n': 1, 'recorded': run['fitness'], 'again': 1.5}
    with pytest.raises(ValueError, match='no finished run'):
        script.reevaluate(tmp_path, 'Walker-v0')


def test_compare_runs_follows_two_benches_evaluation_by_evaluation(tmp_path, capsys):
    # the same bag on both sides: never parts, every fitness equal; another run under the same name parts at once
    import shutil
    compare_runs = load_script('compare_runs')
    bags = ROOT / 'lab/results/tuning-screened-elite/bags/Pusher-v0/pgde'
    for side, seeds in (('before', (100, 101)), ('after', (100, 102))):
        (tmp_path / side / 'Pusher-v0' / 'pgde').mkdir(parents=True)
        for name, seed in zip((100, 101), seeds):
            shutil.copy(bags / f'seed{seed}.mcap', tmp_path / side / 'Pusher-v0' / 'pgde' / f'seed{name}.mcap')
    result = compare_runs.compare(tmp_path / 'before', tmp_path / 'after', 'Pusher-v0')
    same, other = result['runs']
    assert (same['seed'], same['parted_at'], same['moved'], same['largest_move']) == (100, None, 0, 0.0)
    assert same['equal_to_the_bit'] == same['same_bodies'] == same['evaluations'] == 100
    assert other['seed'] == 101 and other['parted_at'] == other['same_bodies'] == 0  # another initial population
    assert result['never_parted'] == 1 and result['same_final_best'] == 1 and result['evaluations_moved'] == 0
    assert compare_runs.main([str(tmp_path / 'before'), str(tmp_path / 'after'), '--task', 'Pusher-v0', '--json']) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1]) == result
    # nothing finished under both: a clear error, exit 2
    assert compare_runs.main([str(tmp_path / 'before'), str(tmp_path / 'after'), '--task', 'Walker-v0']) == 2
    assert 'no run of Walker-v0 finished under both' in capsys.readouterr().err
    # a file that is not a bag: a clear error naming it, exit 2
    (tmp_path / 'after' / 'Pusher-v0' / 'pgde' / 'seed102.mcap').write_bytes(b'not an mcap file')
    assert compare_runs.main([str(tmp_path / 'before'), str(tmp_path / 'after'), '--task', 'Pusher-v0']) == 2
    assert 'seed102.mcap' in capsys.readouterr().err
