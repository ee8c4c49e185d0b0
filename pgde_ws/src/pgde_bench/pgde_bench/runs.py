"""One run of the bench: whether its bag is finished, partial or missing, and running (or continuing) it.

A run is one in-process :func:`run_evolution`: evaluate_batch calls pgde_evaluator's evaluate_body serially
(or, on ROS, hands the batch to the bench process's pool: ros_pool), generate is an in-process
OffspringGenerator (one per worker process), and a BagRecorder writes ``<out>/<task>/<method>/seed<k>.mcap``
(the run's progress lines go to seed<k>.log).  A partial bag (a killed bench) is continued from its last
complete generation (BagContents.resume_state).
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from pathlib import Path
from typing import List, Optional

from pgde_evolver.config import EvolutionConfig

from .presets import GENERATOR_VERSION_KEY, SIMULATOR_VERSION_KEY, RunSpec

# Parameters that name a run rather than define it: a bag differing only in these is the same run.
NAMING_PARAMETERS = ('run_id', 'record_dir')
# What a run on ROS evaluators records there: the bench cannot see the evaluators' code.
ROS_SIMULATOR = 'ROS evaluators (not fingerprinted)'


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
    from pgde_evolver.bag import BagError, read_run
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

    from pgde_evolver.loop import EvalResult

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
    whose pool of ROS evaluators evaluates it (ros_pool.RosEvaluations); results come back one by one."""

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
    from pgde_evolver.bag import read_run
    from pgde_evolver.loop import run_evolution
    from pgde_evolver.recording import BagRecorder, resumed_bag_path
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

