"""`ros2 run pgde_bench bench`: the paper's comparison (Table I) and ablation (Table II), one command.

    bench --preset quick|standard|ppo-small|paper|<path.yaml> [--out DIR] [--workers N] [--json]
          [--methods M ...] [--tasks T ...] [--seeds S ...] [--sweep-pm 0.3,0.5,0.7] [--sweep-eps-eta]
          [--generator KEY=VALUE ...] [--report-dir DIR] [--report-only] [--on-ros [--discovery-wait S]]

Runs methods x tasks x seeds at equal budgets (the preset says which: params/bench-*.yaml),
in a pool of ``--workers`` processes (spawn, one torch thread each), each run in-process (runs).
Resumable: a run whose bag holds its whole budget is not run again; a partial bag (killed
bench) is continued from its last complete generation.  Then the tables and plots (report) are written to
``<out>/report`` (or --report-dir), and --json prints {"task": {"method": [best per seed]}}
as the last line.

With ``--on-ros`` the same runs send every evaluation to the evaluator nodes on the ROS graph
instead (ros_pool: one shared pool in this process, as many runs at once as keep the evaluators
busy unless --workers says otherwise); everything else is the same, so are the bags and tables.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional, Sequence

from pgde_evolver.config import METHODS, EvolutionConfig
from pgde_evolver.stop_signals import StopSignals

from .presets import PRESETS, RunSpec, generator_settings, load_preset, run_config, run_specs
from .progress import eta_seconds, fmt_duration
from .runs import ROS_SIMULATOR, local_simulator, run_one, run_status


@dataclass
class BenchPlan:
    specs: List[RunSpec]
    jobs: List[dict] = field(default_factory=list)
    done: List[RunSpec] = field(default_factory=list)
    errors: List[str] = field(default_factory=list)


def plan(preset: dict, specs: Sequence[RunSpec], out: Path, weights: Optional[str], simulator: str) -> BenchPlan:
    """What is left to run; ``simulator``: the fingerprint the runs will record (see run_status)."""
    result = BenchPlan(list(specs))
    generator = generator_settings(preset)
    for spec in specs:
        config = run_config(preset, spec, out)
        try:
            status, path, contents = run_status(spec, config, out, generator, simulator)
        except ValueError as exc:
            result.errors.append(str(exc))
            continue
        if status == 'done':
            result.done.append(spec)
            continue
        used = contents.summaries[-1].evaluations_used if status == 'partial' and contents.summaries else 0
        result.jobs.append(dict(spec=spec, config=config.to_dict(), out=str(out), evaluator=preset.get('evaluator', {}),
                                weights=weights, generator=generator, preset=preset.get('source', ''),
                                simulator=simulator, resume_from=str(path) if status == 'partial' else None,
                                evaluations_left=config.budget - used))
    return result


def _leave_ctrl_c_to_the_bench():
    """A worker ignores SIGINT (a terminal's Ctrl-C reaches the whole process group): the bench process
    stops the pool and says so once; a stopped run's bag is continued the next time."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_bench(preset: dict, specs: Sequence[RunSpec], out: Path, workers: int, weights: Optional[str] = None,
              log=print, ros=None) -> List[dict]:
    """Run every spec not finished yet in ``workers`` processes; one line per finished run.

    ``ros``: a ros_pool.RosEvaluations; then every evaluation goes to the ROS evaluators it holds.
    """
    todo = plan(preset, specs, out, weights, ROS_SIMULATOR if ros is not None else local_simulator())
    if ros is not None:
        for job in todo.jobs:
            job['ros'] = ros.channel(str(job['spec'].bag_path(out)))
    for err in todo.errors:
        log(f'bench: skipped: {err}')
    total, jobs = len(todo.specs), todo.jobs
    resumed = sum(1 for j in jobs if j['resume_from'])
    log(f'bench: {total} runs, {len(todo.done)} finished already, {len(jobs)} to run'
        + (f' ({resumed} resumed from partial bags)' if resumed else '') + f', {workers} worker(s), bags in {out}')
    if not jobs:
        return []
    if any(METHODS[j['spec'].method].diffusion for j in jobs):
        # A prior that cannot be loaded would fail every diffusion run: say so once, before starting.
        from pgde_generator.prior import load_prior
        load_prior(weights)
    finished, infos = len(todo.done), []
    ctx = multiprocessing.get_context('spawn')
    with ctx.Pool(min(workers, len(jobs)), initializer=_leave_ctrl_c_to_the_bench) as pool:
        for info in pool.imap_unordered(run_one, jobs):
            infos.append(info)
            finished += 1
            left = [j for j in jobs if j['spec'] not in {i['spec'] for i in infos}]
            eta = eta_seconds(infos, [j['evaluations_left'] for j in left], workers)
            s = info['spec']
            what = f'FAILED ({info["error"]})' if info['error'] else f'best {info["best"]:9.4f}'
            log(f'{s.task:<24} {s.label:<18} seed {s.seed:<3} {what} | {fmt_duration(info["wall_s"])}'
                + (' (resumed)' if info['resumed'] else '') + f' | {finished}/{total} done | ETA {fmt_duration(eta)}')
    return infos


def run_bench_on_ros(preset: dict, specs: Sequence[RunSpec], out: Path, workers: Optional[int],
                     weights: Optional[str], discovery_wait_s: float, log=print):
    """run_bench with every evaluation on the evaluator nodes of the ROS graph.

    Returns (infos, runs at once, {'evaluations': n, 'per_minute': rate from the first goal to the last result}).
    Without ``workers``, as many runs at once as keep the evaluators' advertised capacity busy.
    """
    from .ros_pool import RosEvaluations, runs_at_once
    with RosEvaluations(discovery_wait_s, log=log) as ros:
        offspring = EvolutionConfig.from_dict(dict(preset.get('evolution') or {})).offspring_per_generation
        workers = workers or runs_at_once(ros.capacity, offspring)
        infos = run_bench(preset, specs, out, workers, weights, log=log, ros=ros)
        log(f'bench: {ros.evaluations} evaluations on ROS evaluators, {ros.evaluations_per_minute:.1f} per minute '
            '(first goal to last result)')
    return infos, workers, dict(evaluations=ros.evaluations, per_minute=ros.evaluations_per_minute)


def _csv(kind):
    def parse(text):
        try:
            return [kind(x) for x in text.split(',') if x.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected comma-separated {kind.__name__} values, got {text!r}')
    return parse


def _parser():
    p = argparse.ArgumentParser(prog='bench', description=__doc__.split('\n\n')[0],
                                epilog='--on-ros sends every evaluation to the evaluator nodes on the ROS graph '
                                       '(see docs/bench.md).')
    p.add_argument('--preset', default='quick',
                   help=f'{", ".join(PRESETS)}, or a path to a preset YAML (default quick)')
    p.add_argument('--out', default='bench-runs', help='bags go to OUT/<task>/<method>/seed<k>.mcap')
    p.add_argument('--workers', type=int, default=None, help='processes, i.e. runs at once (default: the preset\'s, '
                   'else one per core; with --on-ros enough to keep the evaluators busy)')
    p.add_argument('--json', action='store_true', help='print {"task": {"method": [best per seed]}} as the last line')
    p.add_argument('--methods', nargs='+', help='only these methods (sweeps keep theirs)')
    p.add_argument('--tasks', nargs='+', help='only these tasks (e.g. Walker-v0)')
    p.add_argument('--seeds', nargs='+', type=int, help='these seeds instead of the preset\'s')
    p.add_argument('--sweep-pm', type=_csv(float), nargs='?', const=[], default=None, metavar='P,P,...',
                   help='also run PGDE at these fixed p_m (Fig. 3; no value: the preset\'s sweep_pm values)')
    p.add_argument('--sweep-eps-eta', action='store_true', help='also run the preset\'s epsilon x eta grid (Fig. 4)')
    p.add_argument('--weights', default=None, help='generator prior weights (default: the shipped prior.pt)')
    p.add_argument('--generator', nargs='+', default=[], metavar='KEY=VALUE',
                   help='generator settings (GuidanceConfig fields, e.g. lam=60 t_thresh=50) over the preset\'s '
                        '"generator:" section; runs with other settings need another --out')
    p.add_argument('--report-dir', default=None, help='tables and plots go here (default OUT/report)')
    p.add_argument('--report-only', action='store_true', help='run nothing; write the report from the bags in OUT')
    p.add_argument('--on-ros', action='store_true',
                   help='send every evaluation to the evaluator nodes on the ROS graph '
                        '(start them with the preset\'s evaluator mode)')
    p.add_argument('--discovery-wait', type=float, default=30.0, metavar='S',
                   help='with --on-ros: seconds to wait for the first evaluator (default 30)')
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        preset = load_preset(args.preset)
        preset['generator'] = generator_settings(preset, args.generator)
        if args.sweep_pm == []:
            args.sweep_pm = list((preset.get('sweep_pm') or {}).get('values', []))
        specs = run_specs(preset, args.methods, args.tasks, args.seeds, args.sweep_pm, args.sweep_eps_eta)
        for spec in specs:
            run_config(preset, spec, Path(args.out))  # every bad parameter is named before anything runs
    except ValueError as exc:
        print(f'bench: {exc}', file=sys.stderr)
        return 2
    if not specs:
        print('bench: no run matches the preset and the filters', file=sys.stderr)
        return 2
    workers = args.workers or preset.get('workers') or os.cpu_count() or 1
    out = Path(args.out)
    t0 = time.monotonic()
    stop = StopSignals()  # a bench in a script's background ignores SIGINT: `kill PID` stops it as Ctrl-C does
    try:
        with stop.installed():
            if args.report_only:
                infos = []
            elif args.on_ros:
                infos, workers, _rate = run_bench_on_ros(preset, specs, out, args.workers, args.weights,
                                                         args.discovery_wait)
            else:
                infos = run_bench(preset, specs, out, workers, args.weights)
    except (OSError, RuntimeError, ValueError) as exc:  # the generator prior is missing or does not load,
        # or (--on-ros) no evaluator is on the graph
        print(f'bench: cannot start: {" ".join(str(exc).split())}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the runs' bags are closed or truncated, never lost
        signum = stop.signum or signal.SIGINT
        print(f'bench: interrupted ({signal.Signals(signum).name}); finished runs are kept, and the same command '
              'continues the others from their bags', file=sys.stderr)
        return 128 + signum
    wall = math.nan if args.report_only else time.monotonic() - t0
    from . import report
    report_dir = Path(args.report_dir) if args.report_dir else out / 'report'
    summary = report.write_report(out, preset, specs, report_dir, command=' '.join(['bench'] + list(
        sys.argv[1:] if argv is None else argv)), wall_s=wall, workers=workers, weights=args.weights)
    print(f'bench: report in {report_dir} ({", ".join(summary["files"])})')
    failed = [i for i in infos if i['error']]
    if failed:
        print(f'bench: {len(failed)} run(s) failed; run the same command again to retry them', file=sys.stderr)
    if args.json:
        print(json.dumps(summary['best']))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
