"""`bench --on-ros`: a tiny bench whose every evaluation goes to evaluator nodes on the graph gives
the runs of the in-process bench for the same seeds (same bodies, same fitness), and resumes as it does."""

import json

import pytest

from pgde_core.processes import wait_for
from pgde_bench import bench
from pgde_evolver.bag import read_run

from ros_testing import ros2_run

# Every kind of offspring (random, mutation, NEAT, diffusion); batches of 4 fill the evaluators' 3 slots.
METHODS = ('random', 'ga', 'cppn-neat', 'pgde')
TINY = f"""
seeds: [0, 1]
budget: {{default: 8}}
evaluator: {{mode: open_loop, steps: 500}}
evolution: {{population_size: 4, offspring_per_generation: 4}}
comparison: {{tasks: [Walker-v0], methods: [{', '.join(METHODS)}]}}
"""
RUNS = [(m, s) for m in METHODS for s in (0, 1)]


def run_main(capsys, *argv):
    code = bench.main([str(a) for a in argv])
    return code, capsys.readouterr().out.strip().splitlines()


def evaluations(out, method, seed):
    contents = read_run(out / 'Walker-v0' / method / f'seed{seed}.mcap')
    assert contents.summaries[-1].evaluations_used == 8
    return {r.candidate.id: (r.candidate.body.tobytes(), r.fitness, r.ok) for r in contents.evaluations}, \
        {r.evaluator for r in contents.evaluations}


@pytest.mark.slow
def test_bench_on_ros_evaluators_equals_the_in_process_bench(processes, tmp_path, capsys):
    preset = tmp_path / 'tiny.yaml'
    preset.write_text(TINY)
    # The preset's evaluator mode; one node takes two goals at once.
    nodes = [processes.start(ros2_run('pgde_evaluator', 'evaluator', '--ros-args', '-r', f'__node:={name}',
                                      '-p', 'mode:=open_loop', '-p', f'max_concurrent_goals:={capacity}'), name)
             for name, capacity in (('bench_ev_a', 1), ('bench_ev_b', 2))]
    # The bench sizes its runs at once by the evaluators up when it starts: let both finish warming up.
    assert wait_for(lambda: all('serving' in n.output() for n in nodes), 60), [n.output() for n in nodes]
    on_ros, in_process = tmp_path / 'on-ros', tmp_path / 'in-process'

    code, lines = run_main(capsys, '--preset', preset, '--out', on_ros, '--on-ros', '--discovery-wait', 60, '--json')
    assert code == 0, lines
    assert any('3 goal(s) at once' in line for line in lines), lines
    ros_summary = json.loads(lines[-1])
    code, lines = run_main(capsys, '--preset', preset, '--out', in_process, '--json')
    assert code == 0, lines
    assert json.loads(lines[-1]) == ros_summary

    for method, seed in RUNS:
        ros_runs, ros_evaluators = evaluations(on_ros, method, seed)
        local_runs, local_evaluators = evaluations(in_process, method, seed)
        assert ros_runs == local_runs, f'{method} seed {seed}: the same bodies with the same fitness'
        assert ros_evaluators <= {'/pgde/bench_ev_a', '/pgde/bench_ev_b'} and local_evaluators == {'bench/open_loop'}
    assert (on_ros / 'report' / 'tables.md').read_text().split('## Table I')[1].split('##')[0] == \
        (in_process / 'report' / 'tables.md').read_text().split('## Table I')[1].split('##')[0]

    # Resumable as the in-process bench: a finished bench starts nothing the second time.
    code, lines = run_main(capsys, '--preset', preset, '--out', on_ros, '--on-ros', '--discovery-wait', 60)
    assert code == 0 and any('8 finished already, 0 to run' in line for line in lines), lines


def test_bench_on_ros_without_evaluators_says_so(capsys, tmp_path):
    preset = tmp_path / 'tiny.yaml'
    preset.write_text(TINY)
    code = bench.main(['--preset', str(preset), '--out', str(tmp_path / 'out'), '--on-ros', '--discovery-wait', '2'])
    err = capsys.readouterr().err
    assert code == 2 and 'no evaluator on the graph after 2 s' in err, err
    assert not (tmp_path / 'out' / 'Walker-v0').exists()
