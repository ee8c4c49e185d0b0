"""Parameter files with wrong types or out-of-range values are refused at start, naming the parameter."""

import pytest

from ros_testing import record_reliability, ros2_run

CASES = [
    ('pgde_evolver', 'evolver', 'budget: "many"', 'budget'),
    ('pgde_evolver', 'evolver', 'budget: -5', 'budget'),
    ('pgde_evolver', 'evolver', 'p_min: 0.9', 'p_min'),
    ('pgde_evolver', 'evolver', 'method: evolution-strategy', 'method'),
    ('pgde_evolver', 'evolver', 'budgett: 100', 'budgett'),
    ('pgde_evaluator', 'evaluator', 'train_steps: "lots"', 'train_steps'),
    ('pgde_evaluator', 'evaluator', 'mode: magic', 'mode'),
    ('pgde_generator', 'generator', 'lambda: "strong"', 'lambda'),
    ('pgde_generator', 'generator', 'rho: 7.0', 'rho'),
]


@pytest.mark.parametrize('package, executable, line, named', CASES)
def test_bad_params_file_is_refused(processes, tmp_path, package, executable, line, named):
    params = tmp_path / 'bad.yaml'
    params.write_text(f'/**:\n  ros__parameters:\n    {line}\n')
    proc = processes.start(ros2_run(package, executable, '--ros-args', '--params-file', str(params)), executable)
    proc.proc.wait(60)
    out = proc.output()
    assert proc.proc.returncode not in (0, None), out
    assert named in out, out
    record_reliability('bad input', f'{executable} started with a params file holding `{line}`',
                       f'refused at start (exit {proc.proc.returncode}), message names `{named}`')
