#!/usr/bin/env python3
"""How well does the open-loop evaluator's gait fit measure a body?  Three fitters at the same budget.

Every body is fitted with each fitter at evaluator seeds 0 and 1, and once with a long fit (CEM on whole
episodes, 4x the budget, seed 2).  A gait's return is deterministic (the physics has no randomness), so
the best return that any fit found for a body is a lower bound on what the body can do with an open-loop
gait; it is the yardstick ("best found").  Printed per fitter:
  - mean fitness at each seed;
  - repeat: Spearman rho over bodies between the two seeds, and over the better half by best found;
  - vs best: rho with the best found (mean over the two seeds), and over the better half;
  - gap: mean (best found - fitness).
Fitters:
  - ``cem``: the cross-entropy method on whole episodes (8 gaits a generation, 3 elites), the evaluator's
    fitter until 2026-12-21;
  - ``halving``: successive halving of random gaits: 8n on a quarter episode, the best 2n on half of one,
    the best n on whole episodes (n sized to the budget);
  - ``screened``: the evaluator's fitter (pgde_evaluator.open_loop: CEM whose 16 gaits a generation are
    screened on a quarter episode, the best 4 run whole).
Bodies: random ones from EvoGym's sampler (seed 0), or those in a JSON file (``--bodies-file``; a list of
5x5 grids), or the best distinct bodies of runs' bags (``--from-bags``).

    source pgde_ws/install/setup.bash && source .venv/bin/activate
    python lab/scripts/compare_open_loop_fitters.py --task Pusher-v0 --bodies 24 --out random-pusher.json
"""

import argparse
import glob
import json
import time
from multiprocessing import Pool

import numpy as np

from pgde_core.morphology import sample_random_body
from pgde_evaluator.episodes import SimClock, make_env, rollout
from pgde_evaluator.evaluation import evaluate_body
from pgde_bench.stats import spearman
from pgde_evaluator.open_loop import N_ELITE, SIGMA_0, SIGMA_MIN, PeriodicGait

CEM_POP = 8
HALVING_RUNGS = ((8, 0.25), (2, 0.5), (1, 1.0))   # (gaits per gait of the last rung, share of an episode)
LONG_SEED, SEEDS = 2, (0, 1)


def cem(body, task, budget, seed):
    env = make_env(body, task, SimClock())
    episode = env.spec.max_episode_steps
    rng = np.random.default_rng(seed)
    mu, sigma, best, used = np.full(4, 0.5), np.full(4, SIGMA_0), -np.inf, 0
    while used < budget:
        zs, returns = np.clip(mu + sigma * rng.standard_normal((CEM_POP, 4)), 0, 1), []
        for z in zs:
            if used >= budget:
                break
            returns.append(rollout(env, PeriodicGait(body, z), 0))
            used, best = used + episode, max(best, returns[-1])
        elite = zs[np.argsort(returns)[::-1][:N_ELITE]]
        mu, sigma = elite.mean(0), np.maximum(elite.std(0), SIGMA_MIN)
    return best


def halving(body, task, budget, seed):
    env = make_env(body, task, SimClock())
    episode = env.spec.max_episode_steps
    n_last = max(1, round(budget / (episode * sum(m * share for m, share in HALVING_RUNGS))))
    gaits = np.random.default_rng(seed).random((HALVING_RUNGS[0][0] * n_last, 4))
    for m, share in HALVING_RUNGS:
        gaits = gaits[:m * n_last]
        returns = np.array([rollout(env, PeriodicGait(body, z), 0, max_steps=int(episode * share)) for z in gaits])
        gaits = gaits[np.argsort(-returns, kind='stable')]
    return returns.max()


def screened(body, task, budget, seed):
    return evaluate_body(body, task, 'open_loop', budget, seed).fitness


FITTERS = {'cem': cem, 'halving': halving, 'screened': screened}


def job(args):
    name, task, index, body, budget, seed = args
    return name, index, budget, seed, float(FITTERS[name](np.array(body), task, budget, seed))


def bodies_from_bags(pattern, per_run, top):
    """The ``per_run`` best distinct bodies of each bag, then the ``top`` best distinct of them all."""
    from pgde_evolver.bag import read_run
    found = {}
    for path in sorted(glob.glob(pattern)):
        picked = 0
        for result in sorted(read_run(path).evaluations, key=lambda r: -r.fitness):
            key = tuple(map(tuple, np.asarray(result.candidate.body).tolist()))
            if picked == per_run:
                break
            if key not in found:
                found[key], picked = result.fitness, picked + 1
    return [np.array(k).tolist() for k, _ in sorted(found.items(), key=lambda kv: -kv[1])[:top]]


def summarize(results):
    """Rows of figures per fitter from [(fitter, body, budget, seed, fitness)]."""
    fit = {}
    for name, index, budget, seed, fitness in results:
        fit.setdefault((name, budget, seed), {})[index] = fitness
    n = 1 + max(r[1] for r in results)
    best = np.array([max(r[4] for r in results if r[1] == i) for i in range(n)])
    top = np.argsort(best)[n // 2:]
    rows = []
    for (name, budget, seed), by_body in sorted(fit.items()):
        if seed not in (SEEDS[0], LONG_SEED):
            continue
        seeds = (seed,) if seed == LONG_SEED else SEEDS
        runs = [np.array([fit[(name, budget, s)][i] for i in range(n)]) for s in seeds]
        row = {'fitter': name, 'budget': budget, 'mean': [round(float(r.mean()), 3) for r in runs],
               'vs_best': float(np.mean([spearman(r, best) for r in runs])),
               'vs_best_top': float(np.mean([spearman(r[top], best[top]) for r in runs])),
               'gap': float(np.mean([np.mean(best - r) for r in runs]))}
        if len(runs) == 2:
            row.update(repeat=spearman(*runs), repeat_top=spearman(runs[0][top], runs[1][top]))
        rows.append(row)
    return {'bodies': n, 'best_found_mean': float(best.mean()), 'rows': rows}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--task', default='Pusher-v0')
    parser.add_argument('--bodies', type=int, default=24, help='random bodies (or the first N of a file / the bags)')
    parser.add_argument('--bodies-file', help='a JSON list of bodies instead of random ones')
    parser.add_argument('--from-bags', metavar='GLOB', help="the best bodies of runs' bags instead of random ones")
    parser.add_argument('--per-run', type=int, default=2, help='with --from-bags: distinct bodies taken per bag')
    parser.add_argument('--budget', type=int, default=12_000)
    parser.add_argument('--fitters', nargs='+', default=list(FITTERS), choices=list(FITTERS))
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--out', required=True, help='JSON file: the bodies, every fitness and the summary')
    parser.add_argument('--summarize', action='store_true', help='only recompute the summary of --out')
    args = parser.parse_args()
    if args.summarize:
        saved = json.load(open(args.out))
        saved['summary'] = summarize(saved['results'])
    else:
        if args.from_bags:
            bodies = bodies_from_bags(args.from_bags, args.per_run, args.bodies)
        elif args.bodies_file:
            bodies = json.load(open(args.bodies_file))[:args.bodies]
        else:
            rng = np.random.default_rng(0)
            bodies = [sample_random_body(rng).tolist() for _ in range(args.bodies)]
        task = f'pgde/{args.task}'
        jobs = [('cem', task, i, b, 4 * args.budget, LONG_SEED) for i, b in enumerate(bodies)]
        jobs += [(name, task, i, b, args.budget, s)
                 for name in args.fitters for s in SEEDS for i, b in enumerate(bodies)]
        t0 = time.monotonic()
        with Pool(args.workers) as pool:
            results = pool.map(job, jobs, chunksize=1)
        saved = {'task': args.task, 'budget': args.budget, 'bodies': bodies, 'results': [list(r) for r in results],
                 'seconds': round(time.monotonic() - t0)}
        saved['summary'] = summarize(saved['results'])
    json.dump(saved, open(args.out, 'w'))
    s = saved['summary']
    name = args.task if not args.summarize else saved['task']
    print(f'{name}: {s["bodies"]} bodies, best found {s["best_found_mean"]:.3f} on average')
    print(f'{"fitter":10s} {"budget":>7s} {"mean (seeds)":>14s} {"repeat":>7s} {"top":>6s} {"vs best":>8s} {"top":>6s} '
          f'{"gap":>6s}')
    for r in s['rows']:
        print(f'{r["fitter"]:10s} {r["budget"]:7d} {"/".join(map(str, r["mean"])):>14s} '
              f'{r.get("repeat", float("nan")):7.3f} {r.get("repeat_top", float("nan")):6.3f} {r["vs_best"]:8.3f} '
              f'{r["vs_best_top"]:6.3f} {r["gap"]:6.3f}')


if __name__ == '__main__':
    main()
