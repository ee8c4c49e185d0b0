#!/usr/bin/env python3
"""How repeatable is an open-loop evaluation, and does a cheaper one rank bodies as the default does?

The benchmark's cost is almost all open-loop evaluations (a gait fitted in 12,000 env steps).
Per task, for each budget, every body is fitted at evaluator seeds 0 and 1, and this prints Spearman's
rho over the bodies between
  - the two seeds at that budget (``repeat_<steps>``): how much of a fitness is the body's, not the
    seed's;
  - seed 0 at that budget and seed 0 at 12,000 steps (``vs_full_<steps>``): the shorter fit is the
    start of the longer one, as it would be in a bench;
each also over the better half of the bodies by their 12,000-step fitness (``_top``), which is what
selection has to tell apart.  Bodies: random ones from EvoGym's sampler, or (``--ga-budget B``) the
final population of a GA run per task (population 16, B evaluations at 3,000 steps, seed 0).

    source pgde_ws/install/setup.bash && source .venv/bin/activate
    python lab/scripts/open_loop_budget.py --tasks Pusher-v0 UpStepper-v0 PlatformJumper-v0 --bodies 32 --workers 2
"""

import argparse
import json
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from pgde_core.morphology import sample_random_body
from pgde_evaluator.evaluation import DEFAULT_STEPS, evaluate_body
from pgde_bench.stats import spearman

FULL = DEFAULT_STEPS['open_loop']
SEEDS = (0, 1)
GA_STEPS, GA_POPULATION = 3000, 16


def fitnesses(job):
    """(task, body index, {steps: [fitness at each of SEEDS]})."""
    task, index, body, budgets = job
    return task, index, {steps: [evaluate_body(body, f'pgde/{task}', 'open_loop', steps, seed).fitness
                                 for seed in SEEDS] for steps in budgets}


def ga_population(job):
    """(task, the final population of a cheap GA run on it)."""
    from pgde_bench.runs import make_evaluate_batch
    from pgde_evolver.config import EvolutionConfig
    from pgde_evolver.loop import run_evolution
    task, budget = job
    config = EvolutionConfig(method='ga', task=f'pgde/{task}', budget=budget, population_size=GA_POPULATION,
                             offspring_per_generation=GA_POPULATION // 2, seed=0, run_id=f'budget-{task}')
    evaluate_batch = make_evaluate_batch(config.task, 'open_loop', GA_STEPS)
    return task, [c.body for c in run_evolution(config, evaluate_batch, progress=None).population]


def rho_pair(x, y, top):
    return spearman(x, y), spearman(x[top], y[top])


def summarize(results: dict) -> dict:
    """{task: figures} from {task: {body index: {steps: [fitness per seed]}}}.  Besides the rhos:
    ``noise_sd_<steps>``, the sd of one fitness around the body's (the seeds' difference / sqrt 2), and
    ``body_sd_<steps>``, the sd over bodies of their mean over the seeds."""
    summary = {}
    for task, by_body in results.items():
        budgets = sorted(int(s) for s in next(iter(by_body.values())))
        fit = {steps: np.array([by_body[i][steps] for i in sorted(by_body)]) for steps in budgets}  # bodies x seeds
        full = fit[FULL][:, 0]
        top = full >= np.median(full)
        figures = {'bodies': len(full)}
        for steps in budgets:
            f = fit[steps]
            figures[f'repeat_{steps}'], figures[f'repeat_{steps}_top'] = rho_pair(f[:, 0], f[:, 1], top)
            if steps != FULL:
                figures[f'vs_full_{steps}'], figures[f'vs_full_{steps}_top'] = rho_pair(f[:, 0], full, top)
            figures[f'mean_{steps}'] = float(f.mean())
            figures[f'noise_sd_{steps}'] = float(np.std(f[:, 0] - f[:, 1], ddof=1) / np.sqrt(2))
            figures[f'body_sd_{steps}'] = float(np.std(f.mean(axis=1), ddof=1))
        summary[task] = figures
    return summary


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--tasks', nargs='+', default=['Pusher-v0'])
    parser.add_argument('--bodies', type=int, default=32, help='random bodies per task (without --ga-budget)')
    parser.add_argument('--ga-budget', type=int, default=0, help='measure a GA run\'s final population instead')
    parser.add_argument('--budgets', type=int, nargs='+', default=[6000])
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--seed', type=int, default=0, help='seed of the body sampler')
    parser.add_argument('--summarize', metavar='FILE',
                        help='only recompute the figures of a saved output (its last line)')
    args = parser.parse_args()
    if args.summarize:
        saved = json.loads(Path(args.summarize).read_text().strip().splitlines()[-1])
        fitness = {task: {int(i): {int(s): f for s, f in by_steps.items()} for i, by_steps in by_body.items()}
                   for task, by_body in saved['fitness'].items()}
        print(json.dumps({'summary': summarize(fitness), 'fitness': saved['fitness']}))
        return
    budgets = sorted(set(args.budgets) | {FULL})
    t0 = time.monotonic()
    with Pool(args.workers) as pool:
        if args.ga_budget:
            bodies = dict(pool.map(ga_population, [(task, args.ga_budget) for task in args.tasks]))
            print(f'GA populations ready ({time.monotonic() - t0:.0f} s)', flush=True)
        else:
            rng = np.random.default_rng(args.seed)
            shared = [sample_random_body(rng) for _ in range(args.bodies)]
            bodies = {task: shared for task in args.tasks}
        jobs = [(task, i, body, budgets) for task in args.tasks for i, body in enumerate(bodies[task])]
        results = {task: {} for task in args.tasks}
        for n, (task, index, by_steps) in enumerate(pool.imap_unordered(fitnesses, jobs), 1):
            results[task][index] = by_steps
            print(f'{n}/{len(jobs)} evaluated ({time.monotonic() - t0:.0f} s)', flush=True)
    summary = summarize(results)
    for task, figures in summary.items():
        print(task, ' '.join(f'{k} {v:.3f}' if isinstance(v, float) else f'{k} {v}' for k, v in figures.items()))
    print(json.dumps({'summary': summary, 'fitness': {task: {str(i): {str(s): f for s, f in by_steps.items()}
                                                             for i, by_steps in by_body.items()}
                                                      for task, by_body in results.items()}}))


if __name__ == '__main__':
    main()
