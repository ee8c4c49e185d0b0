"""replay --summary, report, params files (no ROS graph)."""

from pathlib import Path

import pytest
import yaml

from pgde_evolver import replay, report
from pgde_evolver.config import EvolutionConfig
from pgde_evolver.loop import run_evolution
from pgde_evolver.recording import BagRecorder

PARAMS_DIR = Path(__file__).resolve().parents[1] / 'params'
# A random-search run recorded before methods without a ratio recorded p_m as NaN (it has 0.0).
OLD_RANDOM_BAG = Path(__file__).resolve().parents[4] / 'lab/results/bench-standard/bags/Pusher-v0/random/seed0.mcap'


@pytest.fixture(scope='module')
def bag(tmp_path_factory, fakes):
    path = tmp_path_factory.mktemp('rr') / 'run.mcap'
    with BagRecorder(path) as rec:
        run_evolution(EvolutionConfig(budget=40, seed=1, run_id='rr'), fakes.Evaluator().evaluate,
                      fakes.FakeGenerator(), observers=[rec], progress=None)
    return path


def test_replay_summary_prints_the_table(bag, capsys):
    assert replay.main([str(bag), '--summary']) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith('run rr: pgde on pgde/Walker-v0') and len(out) == 2 + 4
    assert out[-1].split()[:2] == ['3', '40']


def test_replay_of_damaged_and_missing_bags(bag, tmp_path, capsys):
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(bag.read_bytes()[:int(bag.stat().st_size * 0.6)])
    assert replay.main([str(cut), '--summary']) == replay.EXIT_DAMAGED
    captured = capsys.readouterr()
    assert 'truncated or corrupt' in captured.err and 'complete generation(s)' in captured.err
    assert 'WARNING' in captured.out
    assert replay.main([str(tmp_path / 'nope.mcap'), '--summary']) == replay.EXIT_UNUSABLE
    assert 'no such bag' in capsys.readouterr().err


def test_report_writes_pictures(bag, tmp_path, capsys):
    out = tmp_path / 'report'
    assert report.main([str(bag), '--out', str(out), '--gif-mode', 'none']) == 0
    for name in ('fitness.png', 'ratio.png', 'population.png', 'summary.txt'):
        data = (out / name).read_bytes()
        assert data and (name.endswith('.txt') or data[:8] == b'\x89PNG\r\n\x1a\n')
    assert 'no GIF' in capsys.readouterr().out


def test_a_method_without_a_ratio_reads_as_none_and_old_bags_as_before(tmp_path, fakes, capsys):
    path = tmp_path / 'random.mcap'
    with BagRecorder(path) as rec:
        run_evolution(EvolutionConfig(method='random', budget=30, seed=1, run_id='rnd'), fakes.Evaluator().evaluate,
                      None, observers=[rec], progress=None)
    assert replay.main([str(path), '--summary']) == 0
    rows = capsys.readouterr().out.splitlines()[2:]
    assert len(rows) == 3 and all(row.split()[5:8] == ['none', '0', '0'] for row in rows)  # p_m N_m N_d
    assert report.main([str(path), '--out', str(tmp_path / 'report'), '--gif-mode', 'none']) == 0
    assert (tmp_path / 'report' / 'ratio.png').read_bytes()[:4] == b'\x89PNG'
    capsys.readouterr()
    assert replay.main([str(OLD_RANDOM_BAG), '--summary']) == 0
    old = capsys.readouterr().out.splitlines()[2:]
    assert old and all(row.split()[5] == '0.00' for row in old)


def test_body_image_uses_evogym_colours():
    import numpy as np
    from pgde_evolver.pictures import body_image
    img = body_image(np.array([[3, 4], [1, 2]], np.uint8), cell=4)
    assert img.shape == (8, 8, 3)
    assert tuple(img[1, 1]) == (253, 142, 62) and tuple(img[1, 5]) == (109, 175, 214)


@pytest.mark.parametrize('name', ['quick', 'paper'])
def test_params_files_are_valid_run_configs(name):
    from pgde_evolver.node import NODE_PARAMETERS
    params = yaml.safe_load((PARAMS_DIR / f'{name}.yaml').read_text())['/**/evolver']['ros__parameters']
    run = {k: v for k, v in params.items() if k not in NODE_PARAMETERS}
    assert params['evaluator_mode'] in ('ppo', 'open_loop')
    cfg = EvolutionConfig.from_dict(run)  # refuses unknown keys, checks every value
    assert cfg.budget == {'quick': 60, 'paper': 100}[name]
    assert (cfg.eta, cfg.epsilon) == (0.1, 1e-3)
