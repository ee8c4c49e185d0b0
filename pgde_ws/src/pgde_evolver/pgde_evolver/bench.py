"""`ros2 run pgde_evolver bench`: the paper's comparison (Table I) and ablation (Table II), one command.

    bench --preset quick|standard|ppo-small|paper|<path.yaml> [--out DIR] [--workers N] [--json]
          [--methods M ...] [--tasks T ...] [--seeds S ...] [--sweep-pm 0.3,0.5,0.7] [--sweep-eps-eta]
          [--generator KEY=VALUE ...] [--report-dir DIR] [--report-only] [--on-ros [--discovery-wait S]]

Runs methods x tasks x seeds at equal budgets (the preset says which: params/bench-*.yaml),
in a pool of ``--workers`` processes (spawn, one torch thread each).  A run is one
in-process :func:`run_evolution`: evaluate_batch calls pgde_evaluator's evaluate_body
serially, generate is an in-process OffspringGenerator (one per worker), and a BagRecorder
writes ``<out>/<task>/<method>/seed<k>.mcap`` (the run's progress lines go to seed<k>.log).
Resumable: a run whose bag holds its whole budget is not run again; a partial bag (killed
bench) is continued from its last complete generation (BagContents.resume_state).  Then the tables and plots (bench_report) are written to
``<out>/report`` (or --report-dir), and --json prints {"task": {"method": [best per seed]}}
as the last line.

With ``--on-ros`` the same runs send every evaluation to the evaluator nodes on the ROS graph
instead (bench_ros: one shared pool in this process, as many runs at once as keep the evaluators
busy unless --workers says otherwise); everything else is the same, so are the bags and tables.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import re
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional, Sequence

from .bench_presets import (GENERATOR_VERSION_KEY, PRESETS, SIMULATOR_VERSION_KEY, RunSpec, generator_settings,
                            load_preset, run_config, run_specs)
from .config import METHODS, EvolutionConfig
from .stop_signals import StopSignals

# Parameters that name a run rather than define it: a bag differing only in these is the same run.
NAMING_PARAMETERS = ('run_id', 'record_dir')
# What a run on ROS evaluators records there: the bench cannot see the evaluators' code.
ROS_SIMULATOR = 'ROS evaluators (not fingerprinted)'
BAG_NAME = re.compile(r'^seed(\d+)\.mcap$')


# ---------------------------------------------------------------------------------------------
# Finished, partial and missing runs.

def _resume_number(path: Path) -> int:
    m = re.search(r'\.resume(\d+)\.mcap$', path.name)
    return int(m.group(1)) if m else 0


def run_files(bag: Path) -> List[Path]:
    """The run's bag and the files of interrupted resumes of it (seed<k>.resume<n>.mcap), oldest first."""
    stem = bag.name[:-len('.mcap')]
    files = [p for p in bag.parent.glob(f'{stem}.resume*.mcap') if re.fullmatch(rf'{stem}\.resume\d+\.mcap', p.name)]
    return ([bag] if bag.exists() else []) + sorted(files, key=_resume_number)


def _comparable(params: dict) -> dict:
    return {k: v for k, v in params.items() if k not in NAMING_PARAMETERS}


def local_simulator() -> str:
    from pgde_evaluator.evaluation import simulator_fingerprint
    return simulator_fingerprint()


def run_status(spec: RunSpec, config: EvolutionConfig, out: Path, generator: Optional[dict] = None,
               simulator: Optional[str] = None):
    """('done' | 'partial' | 'new', the most complete readable bag of the run or None, BagContents or None).

    Raises ValueError when a bag of this run was recorded with other parameters or generator settings,
    or (``simulator`` given) by another simulator than ``simulator``.
    """
    from .bag import BagError, read_run
    best = None
    for path in run_files(spec.bag_path(out)):
        try:
            contents = read_run(path)
        except BagError:
            continue  # no RunInfo: the run died before its first message; start it again
        if _comparable(contents.parameters) != _comparable(config.to_dict()):
            diff = {k: (contents.parameters.get(k), v) for k, v in _comparable(config.to_dict()).items()
                    if contents.parameters.get(k) != v}
            raise ValueError(f'{path} was recorded with other parameters ('
                             + ', '.join(f'{k}: {a!r} in the bag, {b!r} now' for k, (a, b) in diff.items())
                             + '); delete it or use another --out')
        recorded = contents.versions.get(GENERATOR_VERSION_KEY, '{}')
        if config.settings.diffusion and recorded != json.dumps(generator or {}):
            raise ValueError(f'{path} was recorded with other generator settings ({recorded} in the bag, '
                             f'{json.dumps(generator or {})} now); delete it or use another --out')
        recorded = contents.versions.get(SIMULATOR_VERSION_KEY, 'no fingerprint (recorded before they were)')
        if simulator is not None and recorded != simulator:
            raise ValueError(f'{path} was evaluated by another simulator ({recorded} in the bag, {simulator} now); '
                             'delete it or use another --out')
        used = contents.summaries[-1].evaluations_used if contents.summaries else 0
        if best is None or used >= best[2]:
            best = (path, contents, used)
    if best is None:
        return 'new', None, None
    path, contents, used = best
    return ('done' if used >= config.budget else 'partial'), path, contents


# ---------------------------------------------------------------------------------------------
# The worker: one run in-process.

_GENERATOR = {}   # one OffspringGenerator per worker process (built on first use)


def make_evaluate_batch(task: str, mode: str, steps: Optional[int]):
    """evaluate_batch for the loop: evaluate_body on each candidate in turn; a failure is a failed result."""
    from pgde_evaluator.evaluation import evaluate_body

    from .loop import EvalResult

    def evaluate_batch(candidates, on_result=None):
        results = []
        for cand in candidates:
            t0 = time.monotonic()
            try:
                outcome = evaluate_body(cand.body, task=task, mode=mode, steps=steps, seed=cand.seed)
                result = EvalResult(cand, outcome.fitness, True, evaluator=f'bench/{mode}',
                                    wall_time_s=outcome.wall_time_s, env_steps=outcome.env_steps)
            except Exception as exc:  # a body the evaluator refuses, or a simulator failure
                result = EvalResult(cand, math.nan, False, error=f'{type(exc).__name__}: {exc}',
                                    evaluator=f'bench/{mode}', wall_time_s=time.monotonic() - t0)
            results.append(result)
            if on_result is not None:
                on_result(result)
        return results

    return evaluate_batch


class RemoteEvaluations:
    """evaluate_batch for the loop with ``bench --on-ros``: the batch goes to the bench's process,
    whose pool of ROS evaluators evaluates it (bench_ros.RosEvaluations); results come back one by one."""

    def __init__(self, channel: dict, task: str, train_steps: int):
        self.key, self.requests, self.replies = channel['key'], channel['requests'], channel['replies']
        self.task, self.train_steps = task, train_steps

    def __call__(self, candidates, on_result=None):
        self.requests.put((self.key, self.task, self.train_steps, list(candidates)))
        while True:
            kind, payload = self.replies.get()
            if kind == 'result':
                if on_result is not None:
                    on_result(payload)
            elif kind == 'batch':
                return payload
            else:
                raise RuntimeError(f'ROS evaluators: {payload}')


def generator_for(weights: Optional[str], settings: dict):
    """This process's OffspringGenerator for a prior and generator settings (built once, then reused)."""
    key = (weights, json.dumps(settings))
    if key not in _GENERATOR:
        import torch
        from pgde_generator.generator import GuidanceConfig, OffspringGenerator
        # One core per worker; also fixes the generator's answers (see generator.py).  Set here, not at
        # the worker's start, so that runs without a generator never import torch (PPO sets its own).
        torch.set_num_threads(1)
        _GENERATOR[key] = OffspringGenerator(GuidanceConfig(**settings), weights=weights)
    return _GENERATOR[key]


def run_one(job: dict) -> dict:
    """Run (or continue) one run; returns what the progress line and the report need, never raises."""
    from .bag import read_run
    from .loop import run_evolution
    from .recording import BagRecorder, resumed_bag_path
    t0 = time.monotonic()
    spec, config, out = job['spec'], EvolutionConfig.from_dict(job['config']), Path(job['out'])
    bag = spec.bag_path(out)
    info = dict(spec=spec, resumed=False, error='', best=math.nan, evaluations=0)
    try:
        if job['simulator'] != (ROS_SIMULATOR if job.get('ros') else local_simulator()):
            raise RuntimeError('the simulator changed since the bench started; run the bench again')
        resume, path, copy_from = None, bag, None
        if job.get('resume_from'):
            copy_from = Path(job['resume_from'])
            resume = read_run(copy_from).resume_state(config)
            path, info['resumed'] = resumed_bag_path(bag), True
        elif bag.exists():  # a bag without a readable run in it (died before RunInfo)
            bag.unlink()
        evaluator = job['evaluator']
        if job.get('ros'):
            evaluate = RemoteEvaluations(job['ros'], config.task, config.train_steps)
            used = f'ROS evaluators on the graph, {evaluator.get("steps")} steps'
        else:
            evaluate = make_evaluate_batch(config.task, evaluator.get('mode', 'ppo'), evaluator.get('steps'))
            used = f'{evaluator.get("mode")} {evaluator.get("steps")} steps'
        settings = job.get('generator') or {}
        generate = generator_for(job.get('weights'), settings).generate if config.settings.diffusion else None
        versions = {'bench_evaluator': used, 'bench_preset': str(job.get('preset', '')),
                    GENERATOR_VERSION_KEY: json.dumps(settings), SIMULATOR_VERSION_KEY: job['simulator']}
        bag.parent.mkdir(parents=True, exist_ok=True)
        # The run's own progress lines (one per generation) go beside its bag, to follow a long run.
        with BagRecorder(path, copy_from=copy_from) as recorder, open(bag.with_suffix('.log'), 'a') as log:
            result = run_evolution(config, evaluate, generate, observers=[recorder], resume=resume,
                                   progress=lambda line: print(line, file=log, flush=True), versions=versions)
        if path != bag:  # the finished resume holds the whole run: it becomes the run's one bag
            os.replace(path, bag)
            for stale in run_files(bag)[1:]:
                stale.unlink()
        info['best'] = float(result.best_fitness)
        info['evaluations'] = result.evaluations_used - (config.budget - job['evaluations_left'])
    except Exception as exc:  # one broken run must not stop the bench; it is reported and re-run next time
        info['error'] = ' '.join(f'{type(exc).__name__}: {exc}'.split())  # one line per run, also here
    info['wall_s'] = time.monotonic() - t0
    return info


# ---------------------------------------------------------------------------------------------
# The bench.

def _fmt_duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return '?'
    seconds = int(round(seconds))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}'


def eta_seconds(finished: Sequence[dict], evaluations_left: Sequence[int], workers: int) -> float:
    """Time left: the finished runs' seconds per evaluation x the evaluations the unfinished runs have
    left / the runs at once.  Per evaluation, not per run: the presets' budgets differ by task, and a
    resumed run's wall time covers only its own part.  The runs in progress count whole, so it errs
    long by at most one run's share per worker.  Elapsed / runs done would count the first runs'
    parallel start twice.  Failed runs say nothing of the rate; NaN until a run has evaluated."""
    timed = [i for i in finished if not i['error'] and i['evaluations'] > 0]
    if not timed:
        return math.nan
    per_evaluation = sum(i['wall_s'] for i in timed) / sum(i['evaluations'] for i in timed)
    return per_evaluation * sum(evaluations_left) / max(1, min(workers, len(evaluations_left)))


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

    ``ros``: a bench_ros.RosEvaluations; then every evaluation goes to the ROS evaluators it holds.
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
            log(f'{s.task:<24} {s.label:<18} seed {s.seed:<3} {what} | {_fmt_duration(info["wall_s"])}'
                + (' (resumed)' if info['resumed'] else '') + f' | {finished}/{total} done | ETA {_fmt_duration(eta)}')
    return infos


def run_bench_on_ros(preset: dict, specs: Sequence[RunSpec], out: Path, workers: Optional[int],
                     weights: Optional[str], discovery_wait_s: float, log=print):
    """run_bench with every evaluation on the evaluator nodes of the ROS graph.

    Returns (infos, runs at once, {'evaluations': n, 'per_minute': rate from the first goal to the last result}).
    Without ``workers``, as many runs at once as keep the evaluators' advertised capacity busy.
    """
    from .bench_ros import RosEvaluations, runs_at_once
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
    p.add_argument('--preset', default='quick', help=f'{", ".join(PRESETS)}, or a path to a preset YAML (default quick)')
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
    p.add_argument('--on-ros', action='store_true', help='send every evaluation to the evaluator nodes on the ROS graph '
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
    from . import bench_report
    report_dir = Path(args.report_dir) if args.report_dir else out / 'report'
    summary = bench_report.write_report(out, preset, specs, report_dir, command=' '.join(['bench'] + list(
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
