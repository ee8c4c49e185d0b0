"""The bench tool: a tiny bench (3 methods x 1 task x 2 seeds, open-loop evaluator with a 500-step
budget, an untrained prior) gives the tables, valid PNGs and the JSON line; a second run starts
nothing; a truncated bag is resumed to the same result; presets expand to valid runs."""

import functools
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pgde_bench import bench, plots, presets, progress, provenance, records, report, runs, stats, tables
from pgde_evolver.bag import read_run
from pgde_evolver.config import EvolutionConfig

TINY = """
seeds: [0, 1]
budget: {default: 8}
evaluator: {mode: open_loop, steps: 500}
evolution: {population_size: 4, offspring_per_generation: 2}
workers: 2
comparison: {tasks: [Walker-v0], methods: [ga, cppn-neat, pgde]}
"""


@pytest.fixture(scope='module')
def tiny(tmp_path_factory):
    """A finished tiny bench: (preset path, out dir, weights path, stdout of the first run)."""
    import torch
    from pgde_generator.prior import PriorArch, build_prior, save_prior
    root = tmp_path_factory.mktemp('bench')
    torch.manual_seed(0)
    weights = root / 'prior.pt'
    save_prior(build_prior(PriorArch()), weights)  # untrained: the bench's plumbing, not the prior, is tested
    preset = root / 'tiny.yaml'
    preset.write_text(TINY)
    out = root / 'out'
    return preset, out, weights


def run_main(capsys, *argv):
    code = bench.main([str(a) for a in argv])
    return code, capsys.readouterr().out.strip().splitlines()


def is_png(path):
    with open(path, 'rb') as f:
        if f.read(8) != b'\x89PNG\r\n\x1a\n':
            return False
    with Image.open(path) as im:
        im.verify()
    return True


@pytest.mark.slow
def test_tiny_bench_writes_tables_plots_json_then_resumes_nothing(tiny, capsys):
    preset, out, weights = tiny
    code, lines = run_main(capsys, '--preset', preset, '--out', out, '--weights', weights, '--json')
    assert code == 0
    assert '6 to run' in lines[0]
    assert sum('/6 done | ETA' in line for line in lines) == 6  # one line per finished run

    summary = json.loads(lines[-1])
    assert set(summary) == {'Walker-v0'} and set(summary['Walker-v0']) == {'ga', 'cppn-neat', 'pgde'}
    for method, values in summary['Walker-v0'].items():
        assert len(values) == 2
        for seed, value in enumerate(values):
            contents = read_run(out / 'Walker-v0' / method / f'seed{seed}.mcap')
            assert contents.summaries[-1].evaluations_used == 8
            assert value == pytest.approx(contents.summaries[-1].best_fitness)
            if method == 'cppn-neat':  # NEAT's bodies, through the same loop and recorder
                assert {r.candidate.origin for g in contents.summaries[1:] for r in g.offspring} == {'cppn'}
    assert json.loads((out / 'report' / 'summary.json').read_text()) == summary

    tables = (out / 'report' / 'tables.md').read_text()
    assert '## Table I' in tables and '| Task | GA | CPPN-NEAT | PGDE |' in tables
    row = next(line for line in tables.splitlines() if line.startswith('| Walker-v0 |'))
    means = {m: np.mean(v) for m, v in summary['Walker-v0'].items()}
    best = [m for m in means if means[m] == max(means.values())]
    assert row.count('**') == 2 * len(best)  # the best mean in bold (every method that ties for it)
    mean = np.mean(summary['Walker-v0']['ga'])
    assert f'{mean:.2f}(' in row
    diag = next(line for line in tables.splitlines()
                if line.startswith('| Walker-v0 | PGDE |') and 'confidence' not in line and line.count('|') == 9)
    assert diag.split('|')[-2].strip() == '0'  # no generator failures
    n_d = [g.n_d for seed in range(2) for g in read_run(out / 'Walker-v0' / 'pgde' / f'seed{seed}.mcap').summaries[1:]]
    assert diag.split('|')[5].strip() == f'{np.mean(n_d):.1f}'  # N_d a generation, from the bags
    ga_diag = next(line for line in tables.splitlines()
                   if line.startswith('| Walker-v0 | GA |') and line.count('|') == 9)
    assert ga_diag.split('|')[5].strip() == '0.0'  # GA makes no diffusion offspring and has no generator figures:
    assert ga_diag.split('|')[6].strip() == '-'
    for name in ('curves_Walker-v0.png', 'pm_Walker-v0.png', 'bodies_Walker-v0.png'):
        assert is_png(out / 'report' / name)

    # The statistics: per seed, bootstrap interval, the area under the best-so-far curve computed here from the bag.
    assert '## Table I: comparison (mean(std) of the area under the best-so-far curve / budget)' in tables
    assert '| Task | Method | n | per seed (seeds ascending) | mean(std) | bootstrap 95% interval of the mean |' \
        in tables
    statistics = json.loads((out / 'report' / 'statistics.json').read_text())
    assert statistics['settings']['resamples'] == 10_000
    for method, values in summary['Walker-v0'].items():
        cell = statistics['tasks']['Walker-v0'][method]
        assert cell['best']['values'] == pytest.approx(values)
        assert cell['best']['low'] <= cell['best']['mean'] <= cell['best']['high']
        areas = []
        for seed in range(2):
            fitness = [r.fitness if r.ok else -math.inf for g in read_run(out / 'Walker-v0' / method /
                                                                         f'seed{seed}.mcap').summaries
                       for r in g.offspring]
            areas.append(np.mean(np.maximum.accumulate(fitness)[:8]))
        assert cell['auc']['values'] == pytest.approx(areas)
        start = f'| Walker-v0 | {records.title(method)} | 2 | ' + ', '.join(f'{a:.3f}' for a in areas)
        row = next(line for line in tables.splitlines() if line.startswith(start))
        assert row.endswith(f'| [{cell["auc"]["low"]:.2f}, {cell["auc"]["high"]:.2f}] |')
    assert statistics['ordering'] == {'best': {}, 'auc': {}}  # no random and no CDMEO: no ordering to check

    bags = {p: p.stat().st_mtime_ns for p in out.rglob('*.mcap')}
    code, lines = run_main(capsys, '--preset', preset, '--out', out, '--weights', weights, '--json')
    assert code == 0
    assert '6 finished already, 0 to run' in lines[0]
    assert {p: p.stat().st_mtime_ns for p in out.rglob('*.mcap')} == bags  # nothing was run again
    assert json.loads(lines[-1]) == summary


@pytest.mark.slow
def test_truncated_bag_is_resumed_to_the_same_run(tiny, capsys, tmp_path):
    preset, out, weights = tiny
    if not (out / 'Walker-v0' / 'ga' / 'seed0.mcap').exists():
        run_main(capsys, '--preset', preset, '--out', out, '--weights', weights, '--methods', 'ga')
    work = tmp_path / 'out'
    shutil.copytree(out, work)
    bag = work / 'Walker-v0' / 'ga' / 'seed0.mcap'
    full = read_run(bag)
    data = bag.read_bytes()
    for tenths in range(9, 0, -1):  # a bench killed mid-run: cut until the last generation is lost
        bag.write_bytes(data[:len(data) * tenths // 10])
        if len(read_run(bag).summaries) < len(full.summaries):
            break
    assert 0 < len(read_run(bag).summaries) < len(full.summaries)
    loaded = presets.load_preset(preset)
    todo = bench.plan(loaded, presets.run_specs(loaded, methods=['ga']), work, weights, runs.local_simulator())
    assert [j['evaluations_left'] for j in todo.jobs] == [8 - read_run(bag).summaries[-1].evaluations_used]

    code, lines = run_main(capsys, '--preset', preset, '--out', work, '--weights', weights, '--methods', 'ga')
    assert code == 0
    assert '1 to run (1 resumed from partial bags)' in lines[0]
    assert any('(resumed)' in line for line in lines)
    assert sorted(p.name for p in bag.parent.glob('*.mcap')) == ['seed0.mcap', 'seed1.mcap']  # one bag per run
    resumed = read_run(bag)
    assert resumed.summaries[-1].evaluations_used == 8
    assert [s.best_fitness for s in resumed.summaries] == [s.best_fitness for s in full.summaries]
    assert [[r.candidate.id for r in s.offspring] for s in resumed.summaries] == \
        [[r.candidate.id for r in s.offspring] for s in full.summaries]


def test_eta_is_seconds_per_evaluation_times_evaluations_left():
    finished = [dict(error='', evaluations=50, wall_s=100.0),     # a resumed run: half its budget
                dict(error='', evaluations=100, wall_s=200.0),
                dict(error='FileNotFoundError: x', evaluations=0, wall_s=5.0)]   # says nothing of the rate
    assert progress.eta_seconds(finished, [150, 200], workers=2) == 2.0 * 350 / 2
    assert progress.eta_seconds(finished, [150], workers=2) == 2.0 * 150     # one run left: one worker busy
    assert progress.eta_seconds(finished, [], workers=2) == 0.0
    assert math.isnan(progress.eta_seconds(finished[2:], [10], workers=2))
    assert progress.fmt_duration(math.nan) == '?'


def test_bag_with_other_parameters_is_reported_not_overwritten(tiny, capsys, tmp_path):
    preset, out, weights = tiny
    other = tmp_path / 'other.yaml'
    other.write_text(TINY.replace('default: 8', 'default: 10'))
    if not (out / 'Walker-v0' / 'ga' / 'seed0.mcap').exists():
        run_main(capsys, '--preset', preset, '--out', out, '--weights', weights, '--methods', 'ga')
    work = tmp_path / 'out'
    shutil.copytree(out / 'Walker-v0' / 'ga', work / 'Walker-v0' / 'ga')
    before = (work / 'Walker-v0' / 'ga' / 'seed0.mcap').read_bytes()
    lines = []
    infos = bench.run_bench(presets.load_preset(str(other)),
                            presets.run_specs(presets.load_preset(str(other)), methods=['ga'], seeds=[0]),
                            work, workers=1, log=lines.append)
    assert infos == []
    assert any('budget: 8 in the bag, 10 now' in line for line in lines)
    assert (work / 'Walker-v0' / 'ga' / 'seed0.mcap').read_bytes() == before



def test_generator_settings_are_checked_recorded_and_guard_resume(tiny, capsys, tmp_path):
    preset, out, weights = tiny
    loaded = presets.load_preset(str(preset))
    assert presets.generator_settings(loaded) == {}
    assert presets.generator_settings(dict(loaded, generator={'lam': 60}), ['t_thresh=50']) == \
        {'lam': 60.0, 't_thresh': 50}
    for bad, message in ((['nope=1'], 'unknown generator setting(s) nope'), (['lam'], 'KEY=VALUE'),
                         (['lam=-1'], 'lam must be finite and >= 0'), (['t_thresh=x'], 'expected int')):
        with pytest.raises(ValueError, match=re.escape(message)):
            presets.generator_settings(loaded, bad)
    assert bench.main(['--preset', str(preset), '--out', str(tmp_path / 'x'), '--generator', 'nope=1']) == 2
    assert 'unknown generator setting(s) nope' in capsys.readouterr().err

    work = tmp_path / 'out'
    argv = ['--preset', preset, '--out', work, '--weights', weights, '--methods', 'pgde', '--seeds', '0']
    code, lines = run_main(capsys, *argv, '--generator', 'regressor_steps=5')
    assert code == 0
    bag = work / 'Walker-v0' / 'pgde' / 'seed0.mcap'
    assert json.loads(read_run(bag).versions[presets.GENERATOR_VERSION_KEY]) == {'regressor_steps': 5}
    assert 'generator settings: regressor_steps=5' in (work / 'report' / 'tables.md').read_text()
    before = bag.read_bytes()
    code, lines = run_main(capsys, *argv)  # the default settings: not the run in the bag
    assert 'recorded with other generator settings ({"regressor_steps": 5} in the bag, {} now)' in '\n'.join(lines)
    assert bag.read_bytes() == before
    # guidance_check rebuilds that run's regressor with the recorded settings (its loss check passes)
    from pgde_bench import guidance_check
    row = guidance_check.check_run(bag, functools.partial(runs.generator_for, str(weights)))
    assert (row['seed'], row['generator']) == (0, '{"regressor_steps": 5}')


def test_simulator_fingerprint_is_recorded_and_guards_resume(tiny, capsys, tmp_path, monkeypatch):
    from pgde_evaluator.evaluation import simulator_fingerprint
    preset, out, weights = tiny
    work = tmp_path / 'out'
    argv = ['--preset', preset, '--out', work, '--methods', 'ga', '--seeds', '0']
    assert run_main(capsys, *argv)[0] == 0
    bag = work / 'Walker-v0' / 'ga' / 'seed0.mcap'
    fingerprint = read_run(bag).versions[presets.SIMULATOR_VERSION_KEY]
    assert re.fullmatch(r'sha256:[0-9a-f]{16}', fingerprint) and fingerprint == simulator_fingerprint()
    assert f'simulator (pgde_evaluator fingerprint): {fingerprint}' in (work / 'report' / 'tables.md').read_text()

    before = bag.read_bytes()
    monkeypatch.setattr(bench, 'local_simulator', lambda: 'sha256:0000000000000000')
    code, lines = run_main(capsys, *argv)
    assert f'evaluated by another simulator ({fingerprint} in the bag, sha256:0000000000000000 now)' in \
        '\n'.join(lines)
    assert bag.read_bytes() == before
    monkeypatch.undo()

    # A simulator changed under a running bench (sources rebuilt between its runs): the run refuses.
    spec = presets.run_specs(presets.load_preset(str(preset)), methods=['ga'], seeds=[1])[0]
    job = bench.plan(presets.load_preset(str(preset)), [spec], tmp_path / 'other', None,
                     'sha256:0000000000000000').jobs[0]
    info = runs.run_one(job)
    assert 'the simulator changed since the bench started' in info['error']
    assert not spec.bag_path(tmp_path / 'other').exists()


def test_report_says_when_runs_of_two_simulators_are_mixed():
    def record(simulator):
        return records.RunRecord(best=1.0, curve=np.ones(2), generations=[0], p_m=[0.5], wall_s=1.0,
                                      evaluations=2, budget=2, failed=0, simulator=simulator)
    one = {('Walker-v0', 'ga', s): record('sha256:aaaa') for s in (0, 1)}
    assert provenance.simulator_text(one) == 'sha256:aaaa'
    mixed = {**one, ('Walker-v0', 'ga', 2): record('')}
    assert provenance.simulator_text(mixed) == \
        'MIXED within Walker-v0, these runs do not compare: Walker-v0: 1 runs by not recorded, 2 runs by sha256:aaaa'
    # methods are compared within a task: two tasks of two simulators are no mix, but named
    per_task = {**one, ('Pusher-v0', 'ga', 0): record('sha256:bbbb')}
    assert provenance.simulator_text(per_task) == ('one per task (each table compares runs of one simulator): '
                                                   'Pusher-v0: 1 runs by sha256:bbbb; Walker-v0: 2 runs by sha256:aaaa')


@pytest.mark.slow
def test_guidance_check_rebuilds_each_runs_regressor(tiny, capsys):
    from pgde_bench import guidance_check
    from pgde_generator.generator import OffspringGenerator
    preset, out, weights = tiny
    run_main(capsys, '--preset', preset, '--out', out, '--weights', weights)  # finished already if run in order
    generators = functools.partial(runs.generator_for, str(weights))
    ga = guidance_check.check_run(out / 'Walker-v0' / 'ga' / 'seed0.mcap', generators)  # a regressor trained on it
    assert ga['generator'] == '{}' and math.isnan(ga['diffusion_rank']) and ga['mutation_rank'] == 0.5
    assert ga['n_diffusion'] == 0 and ga['n_mutation'] > 0
    assert math.isnan(ga['diffusion_distance']) and ga['mutation_distance'] >= 1  # a child is a new body
    bag = out / 'Walker-v0' / 'pgde' / 'seed0.mcap'
    row = guidance_check.check_run(bag, generators)
    run = read_run(bag)
    later = [r for s in run.summaries[1:] for r in s.offspring if r.ok]
    assert row['n_diffusion'] == sum(r.candidate.origin == 'diffusion' for r in later) > 0
    assert row['n_diffusion'] + row['n_mutation'] == len(later)
    assert math.isnan(row['regressor_rho']) and math.isnan(row['regressor_rho_mutation'])  # batches of 2
    assert 0 <= row['diffusion_rank'] <= 1
    assert row['diffusion_distance'] >= 1 and row['mutation_distance'] >= 1
    assert row['best'] == pytest.approx(run.summaries[-1].best_fitness)
    from pgde_generator.generator import GuidanceConfig
    other = OffspringGenerator(GuidanceConfig(regressor_steps=3), weights=str(weights))  # not the run's regressor
    with pytest.raises(ValueError, match='not the run.s regressor'):
        guidance_check.check_run(bag, lambda settings: other)
    # Asked for another regressor, it rebuilds that one on the same batches, and does not check the loss.
    asked = []
    moved = guidance_check.check_run(bag, lambda settings: asked.append(settings) or other, ['regressor_steps=3'])
    assert asked == [{'regressor_steps': 3}] and moved['generator'] == '{"regressor_steps": 3}'
    assert moved['diffusion_rank'] == row['diffusion_rank']  # the offspring are the run's either way
    assert guidance_check.main([str(out), '--weights', str(weights), '--json']) == 0
    rows = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {(r['method'], r['seed']) for r in rows} == {(m, s) for m in ('ga', 'cppn-neat', 'pgde') for s in (0, 1)}
    assert guidance_check.main([str(out), '--weights', str(weights), '--generator', 'nope=1']) == 2
    assert 'unknown generator setting(s) nope' in capsys.readouterr().err


@pytest.mark.slow
def test_guidance_check_allows_float_drift_only_for_runs_of_another_cpu(tiny, capsys, monkeypatch):
    from pgde_bench import guidance_check
    preset, out, weights = tiny
    run_main(capsys, '--preset', preset, '--out', out, '--weights', weights)  # finished already if run in order
    bag = out / 'Walker-v0' / 'pgde' / 'seed0.mcap'
    generators = functools.partial(runs.generator_for, str(weights))

    def drifted_by(drift):  # the run's regressor, its loss off by a relative `drift`, as another CPU's rounding
        class Drifted:
            def __init__(self, settings):
                self.run_generator = generators(settings)

            def regressor_for(self, *args):
                reg, loss = self.run_generator.regressor_for(*args)
                return reg, loss * (1 + drift)
        return Drifted

    exact = guidance_check.check_run(bag, generators)
    assert exact['recorded_on'] == '' and exact['loss_error'] < guidance_check.SAME_CPU_LOSS_RTOL
    with pytest.raises(ValueError, match='recorded on this kind of CPU.*not the run.s regressor'):
        guidance_check.check_run(bag, drifted_by(1e-4))
    recorded_cpu = read_run(bag).versions['cpu']
    monkeypatch.setattr(guidance_check, 'cpu_kind', lambda: 'another CPU, no AVX-512')
    drifted = guidance_check.check_run(bag, drifted_by(1e-4))
    assert drifted['recorded_on'] == recorded_cpu and drifted['loss_error'] == pytest.approx(1e-4, rel=1e-2)
    with pytest.raises(ValueError, match=f'relative tolerance 0.02, recorded on {re.escape(recorded_cpu)}'):
        guidance_check.check_run(bag, drifted_by(0.1))  # other settings miss by more


@pytest.mark.slow
def test_guidance_pull_draws_guided_and_unguided_samples(tiny, capsys, monkeypatch):
    from pgde_bench import guidance_check
    preset, out, weights = tiny
    run_main(capsys, '--preset', preset, '--out', out, '--weights', weights)  # finished already if run in order
    generators = functools.partial(runs.generator_for, str(weights))
    assert guidance_check.guidance_pull(out / 'Walker-v0' / 'ga' / 'seed0.mcap', generators, [30.0]) == []
    bag = out / 'Walker-v0' / 'pgde' / 'seed0.mcap'
    assert guidance_check.guidance_pull(bag, generators, [30.0]) == []  # 3 generations: none drawn at
    monkeypatch.setattr(guidance_check, 'PULL_EVERY', 1)
    monkeypatch.setattr(guidance_check, 'PULL_COUNT', 4)
    zero, strong = guidance_check.guidance_pull(bag, generators, [0.0, 300.0])
    assert (zero['lam'], strong['lam'], zero['seed']) == (0.0, 300.0, 0)
    # guidance of scale 0 draws the unguided samples (same seed); the unguided ones do not depend on lambda
    assert (zero['guided_distance'], zero['guided_score']) == (zero['unguided_distance'], zero['unguided_score'])
    unguided = ('unguided_distance', 'unguided_score')
    assert [strong[k] for k in unguided] == [zero[k] for k in unguided]
    assert 0 <= strong['guided_score'] <= 1 and strong['guided_distance'] >= 1  # new bodies only


def test_guidance_checks_nearest_body_baseline():
    from pgde_bench.guidance_check import nearest_evaluated
    bodies = np.zeros((3, 2, 2), dtype=np.uint8)
    bodies[1, 0, 0] = 1                               # one voxel from body 0
    bodies[2] = 3                                     # four voxels from body 0
    fitness = np.array([1.0, 2.0, 5.0])
    queries = [bodies[2], np.array([[1, 0], [0, 3]]), np.array([[2, 0], [0, 0]])]
    # the body itself; body 1 (one voxel off) beats body 0 (two); bodies 0 and 1 tie at one voxel off
    guesses, apart = nearest_evaluated(bodies, fitness, queries)
    assert guesses.tolist() == [5.0, 2.0, 1.5] and apart.tolist() == [0, 1, 1]


def test_run_specs_dedupe_sweeps_and_filters():
    preset = presets.load_preset('quick')
    specs = presets.run_specs(preset)
    # 2 tasks x 5 methods + 3 ablations on one task (its pgde shared with the comparison), 3 seeds
    assert len(specs) == (2 * 5 + 3) * 3
    assert len({(s.task, s.label, s.seed) for s in specs}) == len(specs)
    assert [s.seed for s in specs] == sorted(s.seed for s in specs)  # seed-major
    sweep = [s for s in presets.run_specs(preset, sweep_pm=[0.3, 0.5, 0.7]) if 'sweep_pm' in s.groups]
    # p_m0 0.5 is pgde-fixed-ratio's own setting: that run (from Table II) is the sweep's 0.5 point
    assert sorted({(s.label, presets.run_config(preset, s, Path('x')).p_m0) for s in sweep}) == [
        ('pgde-fixed-ratio', 0.5), ('pgde-pm0.3', 0.3), ('pgde-pm0.7', 0.7)]
    grid = [s for s in presets.run_specs(preset, sweep_eps_eta=True) if 'sweep_eps_eta' in s.groups]
    assert len(grid) == 3 * 3 * 3
    assert {s.groups for s in grid if s.label == 'pgde'} == {('comparison', 'ablation', 'sweep_eps_eta')}
    # the (1e-3, 0.1) point is PGDE itself, run once for Table I, Table II and the grid
    assert {s.label for s in grid} >= {'pgde-eps0.0001-eta0.05', 'pgde-eps0.01-eta0.2'}
    only = presets.run_specs(preset, methods=['ga'], tasks=['pgde/Walker-v0'], seeds=[7])
    assert [(s.task, s.label, s.seed) for s in only] == [('Walker-v0', 'ga', 7)]


@pytest.mark.parametrize('name, runs', [('quick', 39), ('standard', (3 * 5 + 2 * 3) * 5), ('ppo-small', 3 * 3),
                                        ('paper', (9 * 5 + 4 * 3) * 5)])
def test_presets_give_valid_configs(name, runs, tmp_path):
    preset = presets.load_preset(name)
    specs = presets.run_specs(preset)
    assert len(specs) == runs
    for spec in specs:
        config = presets.run_config(preset, spec, tmp_path)
        assert config.method == spec.method and config.task == 'pgde/' + spec.task
    budgets = {s.task: presets.run_config(preset, s, tmp_path).budget for s in specs}
    if name == 'paper':
        assert sorted(set(budgets.values())) == [100, 150, 200]
        assert len(budgets) == 9 and sorted(preset['seeds']) == [0, 1, 2, 3, 4]
    if name == 'standard':  # the paper's protocol on one task per difficulty, open-loop fitness
        assert budgets == {'Pusher-v0': 100, 'UpStepper-v0': 150, 'PlatformJumper-v0': 200}
        assert preset['seeds'] == [0, 1, 2, 3, 4] and preset['evaluator']['mode'] == 'open_loop'
        config = presets.run_config(preset, specs[0], tmp_path)
        assert (config.population_size, config.offspring_per_generation) == (10, 10)
        assert {s.label for s in specs} == {'random', 'ga', 'cppn-neat', 'cdmeo', 'pgde', 'pgde-no-conf',
                                            'pgde-fixed-ratio', 'pgde-binary'}
    if name in ('standard', 'ppo-small'):  # the generator settings chosen on the tuning seeds (docs/bench.md)
        assert presets.generator_settings(preset) == {'lam': 150.0, 'regressor_batches': 3, 'start_from': 'elite',
                                                             'start_t': 5}
    if name == 'ppo-small':
        assert preset['evaluator']['mode'] == 'ppo' and {s.label for s in specs} == {'ga', 'cdmeo', 'pgde'}


def test_preset_base_gives_the_base_with_the_keys_given_replaced(tmp_path):
    child = tmp_path / 'child.yaml'
    child.write_text('base: standard\nseeds: [7]\ncomparison: {tasks: [Pusher-v0], methods: [ga]}\n')
    standard, preset = presets.load_preset('standard'), presets.load_preset(str(child))
    assert preset['seeds'] == [7] and preset['comparison'] == {'tasks': ['Pusher-v0'], 'methods': ['ga']}
    for key in ('budget', 'evaluator', 'evolution', 'workers', 'ablation', 'generator'):
        assert preset[key] == standard[key]
    assert preset['source'] == str(child) and 'base' not in preset
    grandchild = tmp_path / 'grandchild.yaml'       # a base named by a path relative to the file
    grandchild.write_text('base: child.yaml\nseeds: [8, 9]\n')
    assert [(s.task, s.label, s.seed) for s in presets.run_specs(presets.load_preset(str(grandchild)))
            if s.groups == ('comparison',)] == [('Pusher-v0', 'ga', 8), ('Pusher-v0', 'ga', 9)]
    loop = tmp_path / 'loop.yaml'
    loop.write_text('base: loop.yaml\n')
    with pytest.raises(ValueError, match='lead back to it'):
        presets.load_preset(str(loop))
    orphan = tmp_path / 'orphan.yaml'
    orphan.write_text('base: missing.yaml\n')
    with pytest.raises(ValueError, match='missing.yaml is not a file'):
        presets.load_preset(str(orphan))


def _tuning_and_standard_presets(relative_path):
    """A tuning preset committed under lab/results/ (``relative_path`` from the repository's root), and
    bench-standard, which its runs are compared with."""
    path = Path(__file__).resolve().parents[4] / relative_path
    return presets.load_preset(str(path)), presets.load_preset('standard')


def _standard_config_of(standard, spec, tmp_path):
    """The run config that bench-standard gives ``spec``'s method, task and seed."""
    twin = presets.run_specs(standard, methods=[spec.method], tasks=[spec.task], seeds=[spec.seed])[0]
    return presets.run_config(standard, twin, tmp_path)


def test_tuning_preset_is_bench_standard_on_its_task(tmp_path):
    # lab/results/tuning-platformjumper/: its pgde and cdmeo runs were made with --preset standard and resumed
    # with this preset, so both must ask for the same runs, settings for settings
    tuning, standard = _tuning_and_standard_presets(
        'lab/results/tuning-platformjumper/bench-tuning-platformjumper.yaml')
    specs = presets.run_specs(tuning)
    assert len(specs) == 8 * 5 and {s.task for s in specs} == {'PlatformJumper-v0'}
    for spec in specs:
        if spec.method in ('pgde', 'cdmeo'):
            assert presets.run_config(tuning, spec, tmp_path) == _standard_config_of(standard, spec, tmp_path)
    assert presets.generator_settings(tuning) == presets.generator_settings(standard)
    assert tuning['evaluator'] == standard['evaluator']


def test_tuning_steps_preset_is_bench_standard_but_for_the_fit_budget(tmp_path):
    # lab/results/tuning-steps/: its runs are bench-standard's Pusher-v0 runs of GA and PGDE on the tuning seeds,
    # with the open-loop fit given 24,000 env steps; the baseline is --preset standard itself, so nothing else
    # may differ
    tuning, standard = _tuning_and_standard_presets('lab/results/tuning-steps/bench-tuning-steps-24k.yaml')
    specs = presets.run_specs(tuning)
    assert sorted((s.method, s.seed) for s in specs) == sorted(
        (m, k) for m in ('ga', 'pgde') for k in (100, 101, 102, 103, 104))
    assert tuning['evaluator'] == {**standard['evaluator'], 'steps': 2 * standard['evaluator']['steps']}
    for spec in specs:
        ours, theirs = presets.run_config(tuning, spec, tmp_path), _standard_config_of(standard, spec, tmp_path)
        assert {k: v for k, v in vars(ours).items() if v != vars(theirs)[k]} == {'train_steps': 24000}


def test_bad_preset_is_named(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(TINY.replace('methods: [ga, cppn-neat, pgde]', 'methods: [ga, nope]'))
    assert bench.main(['--preset', str(bad), '--out', str(tmp_path)]) == 2
    assert "method 'nope' unknown" in capsys.readouterr().err
    assert bench.main(['--preset', str(tmp_path / 'missing.yaml')]) == 2
    good = tmp_path / 'tiny.yaml'
    good.write_text(TINY)
    assert bench.main(['--preset', str(good), '--out', str(tmp_path / 'out'),
                       '--weights', str(tmp_path / 'no.pt')]) == 2
    assert 'cannot start: no prior weights at' in capsys.readouterr().err
    assert not (tmp_path / 'out' / 'Walker-v0').exists()  # nothing ran


def _record(best, p_m=(0.5, 0.5, 0.6)):
    curve = np.maximum.accumulate(np.linspace(0, best, 8))
    return records.RunRecord(best=best, curve=curve, generations=list(range(len(p_m))), p_m=list(p_m),
                                  wall_s=1.0, evaluations=8, budget=8, failed=0)


def test_ordering_check_and_sweep_plots(tmp_path):
    records = {}
    for seed in range(5):
        for m, base in (('pgde', 3.0), ('cdmeo', 2.0), ('ga', 2.5), ('random', 1.0)):
            records[('T', m, seed)] = _record(base + 0.1 * seed)
        # U: every mean in order, but PGDE's and CDMEO's seeds interleave
        for m, base in (('pgde', 2.05), ('cdmeo', 2.0), ('ga', 1.0), ('random', 0.0)):
            records[('U', m, seed)] = _record(base + 0.1 * seed)
        for m, base in (('pgde', 3.0), ('cdmeo', 2.0), ('ga', 1.0)):  # V: no random search
            records[('V', m, seed)] = _record(base + 0.1 * seed)
    for m, value in (('pgde', 2.0), ('cdmeo', 2.0), ('ga', 3.0), ('random', 1.0)):  # W: one seed, a tie
        records[('W', m, 0)] = _record(value)
    lines = tables.ordering_check(records, ['T', 'U', 'V', 'W']).splitlines()
    # the last row: each link over the tasks where both methods ran with two or more seeds (not W's one seed)
    def seeds(task, m):
        return [records[(task, m, s)].best for s in range(5)]
    p_pgde_cdmeo = stats.stratified_greater_p_value([(seeds(t, 'pgde'), seeds(t, 'cdmeo')) for t in 'TUV'])
    p_cdmeo_ga = stats.stratified_greater_p_value([(seeds(t, 'cdmeo'), seeds(t, 'ga')) for t in 'TUV'])
    assert p_pgde_cdmeo < 0.001 and 0.05 < p_cdmeo_ga < 0.1    # U: 25 + 15 + 25 and 0 + 25 + 25 of 75
    assert lines.pop() == (f'| all tasks, stratified | holds (3 of 3 tasks ahead, p={p_pgde_cdmeo:.3f}) '
                           f'| holds, not significant (2 of 3 tasks ahead, p={p_cdmeo_ga:.3f}) '
                           f'| holds (2 of 2 tasks ahead, p={1 / 252 ** 2:.3f}) | holds, not significant |')
    assert lines[-1] == ('| W | holds, not significant (+0.00, no test: one seed) | does not hold (-1.00, no test: '
                         'one seed) | holds, not significant (+2.00, no test: one seed) | does not hold |')
    assert lines[-2] == '| V | holds (+1.00, p=0.004) | holds (+1.00, p=0.004) | - | - |'
    lines = lines[:-2]
    # 5 vs 5 fully separated: p = 1/252 = 0.004; CDMEO below GA on T
    assert lines[-2] == ('| T | holds (+1.00, p=0.004) | does not hold (-0.50, p=1.000) | holds (+1.50, p=0.004) '
                         '| does not hold |')
    assert lines[-1].startswith('| U | holds, not significant (+0.05, p=0.') and \
        lines[-1].endswith('| holds, not significant |')
    # more seeds than the exact stratified test enumerates (11 a side): the per-task rows, no pooled row
    many = {(task, m, seed): _record(base + 0.01 * seed) for task in 'XY'
            for m, base in (('pgde', 2.0), ('cdmeo', 1.0)) for seed in range(11)}
    big = tables.ordering_check(many, ['X', 'Y']).splitlines()
    assert [row.split(' | ')[0] for row in big[2:]] == ['| X', '| Y']
    table = tables.comparison_table(records, ['T'], ['random', 'ga', 'cdmeo', 'pgde'], 'cap')
    assert '**3.20(0.16)**' in table and '1.20(0.16)' in table
    # the area under each hand-made curve linspace(0, best, budget) is best / 2
    auc = tables.comparison_table(records, ['T'], ['random', 'pgde'], 'cap', metric='auc')
    assert '**1.60(0.08)**' in auc and '0.60(0.08)' in auc
    stats_rows = tables.statistics_table(records, ['T'], ['pgde'], 'best').splitlines()
    assert stats_rows[-1].startswith('| T | PGDE | 5 | 3.000, 3.100, 3.200, 3.300, 3.400 | 3.20(0.16) | [3.')
    plots.plot_curves(records, 'T', ['pgde', 'ga'], tmp_path / 'curves.png')
    assert is_png(tmp_path / 'curves.png')
    assert plots.plot_pm(records, 'T', ['pgde', 'ga'], tmp_path / 'pm.png') and is_png(tmp_path / 'pm.png')
    plots.plot_sweep_pm({'T': ([(0.3, 1.0, 0.1), (0.7, 2.0, 0.2)], (2.5, 0.1))}, tmp_path / 'fig3.png')
    grid = np.array([[1.0, 2.0], [math.nan, 3.0]])
    plots.plot_grid('T', [1e-4, 1e-3], [0.05, 0.1], grid, tmp_path / 'fig4.png')
    assert is_png(tmp_path / 'fig3.png') and is_png(tmp_path / 'fig4.png')


def test_sweep_label_names_only_changed_parameters():
    defaults = EvolutionConfig()
    assert presets.sweep_label('pgde', {'epsilon': 1e-3, 'eta': 0.1}, defaults) == 'pgde'
    assert presets.sweep_label('pgde', {'epsilon': 1e-3, 'eta': 0.2}, defaults) == 'pgde-eps0.001-eta0.2'


def test_table_columns_come_from_the_preset_even_for_runs_shared_by_two_tables():
    preset = presets.load_preset('quick')
    specs = presets.run_specs(preset)
    # PGDE on Pusher is run once, under the comparison, yet it is Table II's last column too
    assert [s.groups for s in specs if s.task == 'Pusher-v0' and s.label == 'pgde'] == [('comparison', 'ablation')] * 3
    assert report._group_cells(preset, 'ablation', specs) == (
        ['Pusher-v0'], ['pgde-no-conf', 'pgde-fixed-ratio', 'pgde-binary', 'pgde'])
    only_ga = presets.run_specs(preset, methods=['ga'])
    assert report._group_cells(preset, 'comparison', only_ga) == (['Walker-v0', 'Pusher-v0'], ['ga'])
    assert report._group_cells(preset, 'ablation', only_ga) == ([], [])


@pytest.mark.parametrize('signum, to_group', [(signal.SIGINT, True), (signal.SIGTERM, False)], ids=['ctrl-c', 'kill'])
@pytest.mark.slow
def test_a_stop_signal_stops_the_bench_and_the_same_command_continues(tmp_path, signum, to_group):
    """SIGINT to the bench's process group (Ctrl-C in a terminal), or SIGTERM to the bench alone (`kill PID`),
    mid-bench: exit 128 + the signal with a message, finished runs kept, and the same command finishes the
    rest to the bags of an uninterrupted bench."""
    preset = tmp_path / 'slow.yaml'
    # Long enough runs, one at a time, that the signal comes while the second of four runs is going
    preset.write_text(TINY.replace('default: 8', 'default: 14').replace('workers: 2', 'workers: 1'))
    argv = ['--preset', str(preset), '--methods', 'ga', 'cppn-neat', '--seeds', '0', '1']
    out = tmp_path / 'interrupted'
    # A shell's background job (CI's, for one) starts with SIGINT ignored, which a child inherits: the
    # bench is given the default, as a terminal's foreground job has it.
    proc = subprocess.Popen([sys.executable, '-u', '-m', 'pgde_bench.bench', *argv, '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line, deadline = '', time.monotonic() + 120
        while '1/4 done' not in line and time.monotonic() < deadline:  # bounded: a line per finished run
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                break
        assert '1/4 done' in line, line
        (os.killpg if to_group else os.kill)(proc.pid, signum)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    assert proc.returncode == 128 + signum, (stdout, stderr)
    assert f'bench: interrupted ({signum.name}); finished runs are kept' in stderr
    assert 'Traceback' not in stderr, stderr

    before = signal.getsignal(signal.SIGTERM)
    assert bench.main(argv + ['--out', str(out)]) == 0
    assert signal.getsignal(signal.SIGTERM) is before  # an in-process bench leaves its caller's handler
    assert bench.main(argv + ['--out', str(tmp_path / 'whole')]) == 0
    for method in ('ga', 'cppn-neat'):
        for seed in (0, 1):
            bags = [read_run(d / 'Walker-v0' / method / f'seed{seed}.mcap') for d in (out, tmp_path / 'whole')]
            assert [[(r.candidate.id, r.fitness) for r in s.offspring] for s in bags[0].summaries] == \
                [[(r.candidate.id, r.fitness) for r in s.offspring] for s in bags[1].summaries], (method, seed)


def test_a_method_without_a_ratio_records_no_p_m_and_old_bags_read_as_before(tmp_path):
    """A random-search run's record carries p_m NaN (no ratio; the report draws p_m of adaptive runs only), and a
    committed bag of before that change reads its 0.0 as it was."""
    from pgde_evolver.loop import EvalResult, run_evolution
    from pgde_evolver.recording import BagRecorder

    def evaluate(candidates, on_result=None):
        out = [EvalResult(c, float((np.asarray(c.body) == 3).sum()), True, evaluator='stub', wall_time_s=0.01,
                          env_steps=100) for c in candidates]
        for result in out if on_result is not None else ():
            on_result(result)
        return out
    path = tmp_path / 'random.mcap'
    with BagRecorder(path) as rec:
        run_evolution(EvolutionConfig(method='random', budget=30, seed=1, run_id='rnd'), evaluate, None,
                      observers=[rec], progress=None)
    assert records.record_of(path).p_m and all(math.isnan(p) for p in records.record_of(path).p_m)
    old = Path(__file__).resolve().parents[4] / 'lab/results/bench-standard/bags/Pusher-v0/random/seed0.mcap'
    assert records.record_of(old).p_m and all(p == 0.0 for p in records.record_of(old).p_m)
