"""Does the generator's guidance help?  Measured from finished runs' bags, nothing re-evaluated.

    python -m pgde_bench.guidance_check BAG_OR_DIR... [--weights prior.pt] [--generator KEY=VALUE ...] [--json]
                                          [--pull LAMBDA ...]

For every finished run it reports, over its generations g >= 1 (means over the generations):

* ``regressor_rho``: how well the preference regressor, trained as the run trained it on the
  batches of generations 0..g-1, ranks the offspring of generation g before they are evaluated:
  Spearman of s_phi(x_0, t=0) against their fitness.
* ``regressor_rho_mutation``: the same over the mutation offspring only.  The diffusion offspring
  were drawn *because* the regressor rates them high, so over a mixed batch a regressor that is
  wrong about what it guided towards scores below zero; the mutants are a test it did not choose.
* ``diffusion_rank`` / ``mutation_rank``: the mean within-generation rank (0 worst .. 1 best,
  eq. 1's ranks) of the offspring each operator made: which operator's bodies are better.
* ``nearest_rho`` / ``nearest_rho_mutation``: the same two rank correlations for a predictor that
  learns nothing: an offspring's fitness is guessed as that of the evaluated bodies of generations
  0..g-1 nearest to it (fewest voxels that differ; the mean over ties).  A regressor that ranks
  below it has not learnt what those batches already tell.
* ``diffusion_distance`` / ``mutation_distance``: how many voxels each operator's offspring differ in
  from the nearest body evaluated before them: whether the guidance brings the diffusion offspring
  near the bodies the run has found (a mutant is a few voxels from its parent).

(The bench report's diagnostics table has the rest: mean confidence, new bests by operator.)

The regressor is rebuilt with the generator's own code and the generator settings the bench
recorded in the bag, from the run's seed and recorded batches (the generator is deterministic
given its inputs); its training loss is checked against the one the run recorded (to 1e-5 relative; to 2e-2 for a run
recorded on another kind of CPU, whose torch kernels round otherwise, and then the rebuilt regressor
is the run's only nearly), so other generator code or settings are an error, not a silent other
regressor.  The regressor does not depend on the prior's weights (only on its noise schedule):
``--weights`` matters for ``--pull``'s samples.  A run without diffusion offspring (GA,
random, CPPN-NEAT) trained no regressor: one is trained on its batches as the generator settings say
(the defaults, or ``--generator``'s), a test on offspring that no regressor chose; its diffusion_rank
is nan and its mutation_rank 0.5.

``--pull LAMBDA ...``: where the guidance takes the samples.  For each run with diffusion offspring, at
generations 3, 6, 9, ... it draws ``PULL_COUNT`` bodies with the run's regressor, guided at each lambda and
unguided (the same seed), and prints their mean distance from the nearest evaluated body and the
regressor's mean score s_phi(x_0, 0): how far the guidance moves the samples towards what the regressor
prefers, and whether that brings them near the bodies the run has found.

``--generator KEY=VALUE ...`` (fields of ``GuidanceConfig``, over the recorded settings, as bench's) rebuilds the
regressor otherwise, on the same batches: how another regressor would have ranked the same offspring
(not what it would have guided towards).  Then the loss is not checked, since it is not the run's.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from pathlib import Path

import numpy as np

from pgde_evolver.bag import read_run
from .runs import generator_for
from .stats import spearman
from .presets import GENERATOR_VERSION_KEY, generator_settings
from pgde_evolver.loop import cpu_kind

# How close the rebuilt regressor's training loss must come to the recorded one, relative.  On the kind of CPU
# the run was recorded on the generator repeats itself to the bit.  On another, torch's CPU kernels round
# otherwise, and since each generation's regressor goes on from the one before, the difference grows over a
# run: bench-standard's UpStepper-v0 runs of an AMD EPYC without AVX-512, rebuilt on a Xeon with it, end
# 1.2e-3 to 5.1e-3 off (PGDE and CDMEO, seeds 0-1).  Then the rebuilt regressor is the run's only nearly.
SAME_CPU_LOSS_RTOL, OTHER_CPU_LOSS_RTOL = 1e-5, 2e-2


def _spearman(a, b) -> float:
    """Spearman's rho over a generation's bodies; nan for fewer than three (a rank correlation of two says nothing)."""
    return spearman(a, b) if len(a) >= 3 else math.nan


def _mean(values) -> float:
    values = [v for v in values if math.isfinite(v)]
    return float(np.mean(values)) if values else math.nan


def nearest_evaluated(bodies: np.ndarray, fitness: np.ndarray, queries) -> tuple:
    """For each query body, the mean fitness of the ``bodies`` (K, H, W) that differ from it in the
    fewest voxels (the guess of a predictor that learns nothing), and that number of voxels."""
    guesses, apart = [], []
    for q in queries:
        differ = (bodies != q[None]).sum(axis=(1, 2))
        guesses.append(fitness[differ == differ.min()].mean())
        apart.append(differ.min())
    return np.array(guesses), np.array(apart)


def _finished_run(path, overrides) -> tuple | None:
    """(run, its config, the generator settings: the recorded ones with ``overrides`` over them) of a bag,
    or None when the run has not used its budget yet."""
    run = read_run(path)
    config = run.config()
    if not run.summaries or run.summaries[-1].evaluations_used < config.budget:
        return None
    return run, config, generator_settings({'generator': json.loads(run.versions.get(GENERATOR_VERSION_KEY, '{}'))},
                                           overrides)


def _generations(run):
    """Per generation: (its summary, its evaluated offspring, their fitness, the batches evaluated before it)."""
    history = []
    for summary in run.summaries:
        ok = [r for r in summary.offspring if r.ok]
        fitness = np.array([r.fitness for r in ok])
        yield summary, ok, fitness, list(history)
        if ok:
            history.append((np.stack([r.candidate.body for r in ok]).astype(np.uint8), fitness))


def check_run(path, generators, overrides=()) -> dict | None:
    """The figures above for one bag (``generators``: generator settings -> OffspringGenerator, as
    :func:`runs.generator_for` with the runs' prior; ``overrides``: 'KEY=VALUE' generator settings
    over the recorded ones), or None when the run has not used its budget yet."""
    import torch
    from pgde_generator.diffusion import encode
    from pgde_generator.preference import soft_targets

    finished = _finished_run(path, overrides)
    if finished is None:
        return None
    run, config, settings = finished
    s = config.settings
    generator = generators(settings)
    recorded_on = {run.versions.get('cpu', '')} | {r.get('cpu', '') for r in run.resumes}
    elsewhere = '' if recorded_on == {cpu_kind()} else ' and '.join(sorted(c or 'unrecorded' for c in recorded_on))
    where = f'recorded on {elsewhere}' if elsewhere else 'recorded on this kind of CPU'
    tolerance = OTHER_CPU_LOSS_RTOL if elsewhere else SAME_CPU_LOSS_RTOL
    loss_error = 0.0
    rho_all, rho_mutation, nearest_all, nearest_mutation = [], [], [], []
    ranks, distances = {'diffusion': [], 'mutation': []}, {'diffusion': [], 'mutation': []}
    for summary, ok, fitness, history in _generations(run):
        if summary.index >= 1 and len(ok) >= 2:
            reg, loss = generator.regressor_for(run.run_id, config.seed, history, s.label_mode,
                                                config.binary_top_fraction)
            recorded = run.reports.get(summary.index, {}).get('regressor_loss', math.nan)
            if not overrides and math.isfinite(recorded):
                loss_error = max(loss_error, abs(loss - recorded) / max(abs(recorded), 1e-9))
                if loss_error > tolerance:
                    raise ValueError(f'{path}: generation {summary.index}: the rebuilt regressor\'s loss {loss:.6g} '
                                     f'is not the recorded {recorded:.6g} (relative tolerance {tolerance:g}, '
                                     f'{where}): not the run\'s regressor (other generator code or settings?)')
            with torch.no_grad():
                pred = reg(encode([r.candidate.body for r in ok]), torch.zeros(len(ok), dtype=torch.long)).numpy()
            mutants = np.array([r.candidate.origin != 'diffusion' for r in ok])
            rho_all.append(_spearman(pred, fitness))
            rho_mutation.append(_spearman(pred[mutants], fitness[mutants]))
            guess, apart = nearest_evaluated(np.concatenate([b for b, _ in history]),
                                             np.concatenate([f for _, f in history]), [r.candidate.body for r in ok])
            nearest_all.append(_spearman(guess, fitness))
            nearest_mutation.append(_spearman(guess[mutants], fitness[mutants]))
            for is_mutant, rank, voxels in zip(mutants, soft_targets(fitness), apart):
                ranks['mutation' if is_mutant else 'diffusion'].append(rank)
                distances['mutation' if is_mutant else 'diffusion'].append(voxels)
    return {
        'method': config.method, 'task': config.task.split('/')[-1], 'seed': config.seed,
        'generator': json.dumps(settings),
        'best': float(run.summaries[-1].best_fitness),
        'regressor_rho': _mean(rho_all), 'regressor_rho_mutation': _mean(rho_mutation),
        'diffusion_rank': _mean(ranks['diffusion']), 'mutation_rank': _mean(ranks['mutation']),
        'nearest_rho': _mean(nearest_all), 'nearest_rho_mutation': _mean(nearest_mutation),
        'diffusion_distance': _mean(distances['diffusion']), 'mutation_distance': _mean(distances['mutation']),
        'n_diffusion': len(ranks['diffusion']), 'n_mutation': len(ranks['mutation']),
        'loss_error': loss_error if not overrides else math.nan, 'recorded_on': elsewhere,
    }


PULL_EVERY, PULL_COUNT = 3, 20


def guidance_pull(path, generators, lams, overrides=()) -> list:
    """``--pull``'s rows for one bag: per lambda in ``lams``, the mean over the generations drawn at of the
    guided and the unguided samples' distance from the nearest evaluated body and their regressor score;
    [] when the run makes no diffusion offspring or is not finished."""
    finished = _finished_run(path, overrides)
    if finished is None or not finished[1].settings.diffusion:
        return []
    run, config, settings = finished
    figures = {}                                  # (lam or None for unguided) -> [(distance, score)]
    for summary, _, _, history in _generations(run):
        if summary.index and summary.index % PULL_EVERY == 0:
            bodies, fitness = np.concatenate([b for b, _ in history]), np.concatenate([f for _, f in history])
            for lam in [None, *lams]:
                generator = generators(settings if lam is None else {**settings, 'lam': float(lam)})
                drawn = generator.generate(run.run_id, summary.index, history, [], PULL_COUNT,
                                           config.seed * 1000 + summary.index, config.settings.label_mode,
                                           config.binary_top_fraction, use_guidance=lam is not None,
                                           regressor_seed=config.seed)
                _, apart = nearest_evaluated(bodies, fitness, drawn.bodies)
                figures.setdefault(lam, []).append((apart.mean(), np.mean(drawn.preference)))
    unguided = np.mean(figures.get(None, [(math.nan, math.nan)]), axis=0)
    return [{'task': config.task.split('/')[-1], 'method': config.method, 'seed': config.seed, 'lam': float(lam),
             'guided_distance': float(np.mean([d for d, _ in figures[lam]])),
             'guided_score': float(np.mean([v for _, v in figures[lam]])),
             'unguided_distance': float(unguided[0]), 'unguided_score': float(unguided[1])}
            for lam in lams if lam in figures]


def _bags(paths) -> list:
    found = []
    for p in map(Path, paths):
        found += sorted(p.rglob('*.mcap')) if p.is_dir() else [p]
    return [p for p in found if '.resume' not in p.name]


COLUMNS = ('best', 'regressor_rho', 'regressor_rho_mutation', 'diffusion_rank', 'mutation_rank', 'nearest_rho',
           'nearest_rho_mutation', 'diffusion_distance', 'mutation_distance')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('paths', nargs='+', help='bags, or folders searched for *.mcap')
    p.add_argument('--weights', default=None, help='the prior the runs used (default: the shipped prior.pt)')
    p.add_argument('--generator', nargs='+', default=[], metavar='KEY=VALUE',
                   help='rebuild the regressor with these generator settings over the recorded ones')
    p.add_argument('--json', action='store_true', help='print every run\'s figures as one JSON list, last line')
    p.add_argument('--pull', nargs='+', type=float, default=[], metavar='LAMBDA',
                   help='also draw guided (at each lambda) and unguided samples with each run\'s regressor')
    args = p.parse_args(argv)
    # The bench's own generators (one torch thread, as in a bench worker: the run's regressor bit for bit).
    generators = functools.partial(generator_for, args.weights)
    try:
        rows = [r for r in (check_run(b, generators, args.generator) for b in _bags(args.paths)) if r is not None]
    except ValueError as e:
        print(f'guidance_check: {e}', file=sys.stderr)
        return 2
    if not rows:
        print('guidance_check: no finished run in ' + ' '.join(args.paths), file=sys.stderr)
        return 2
    print(f'{"task":<22}{"method":<18}{"seed":>5}' + ''.join(f'{c:>24}' for c in COLUMNS) + '  generator settings')
    groups = {}  # runs of one task and method with other generator settings are other groups
    for r in rows:
        groups.setdefault((r['task'], r['method'], r['generator']), []).append(r)
        print(f'{r["task"]:<22}{r["method"]:<18}{r["seed"]:>5}' + ''.join(f'{r[c]:>24.3f}' for c in COLUMNS)
              + f'  {r["generator"]}')
    for (task, method, settings), rs in sorted(groups.items()):
        print(f'{task:<22}{method:<18}{"mean":>5}' + ''.join(f'{_mean([r[c] for r in rs]):>24.3f}' for c in COLUMNS)
              + f'  {settings}')
    elsewhere = [r for r in rows if r['recorded_on']]
    if elsewhere and not args.generator:
        print(f'(recorded on another kind of CPU than this {cpu_kind()}, so each regressor was rebuilt to within '
              f'{OTHER_CPU_LOSS_RTOL:g} of its recorded loss, not {SAME_CPU_LOSS_RTOL:g}; largest relative error: '
              + ', '.join(f'{r["method"]} seed {r["seed"]} {r["loss_error"]:.1e} ({r["recorded_on"]})'
                          for r in elsewhere) + ')')
    if args.pull:
        pulls = [row for b in _bags(args.paths) for row in guidance_pull(b, generators, args.pull, args.generator)]
        names = ('guided_distance', 'guided_score', 'unguided_distance', 'unguided_score')
        print(f'\n{"task":<22}{"method":<18}{"seed":>5}{"lambda":>9}' + ''.join(f'{c:>20}' for c in names))
        for r in pulls:
            print(f'{r["task"]:<22}{r["method"]:<18}{r["seed"]:>5}{r["lam"]:>9g}'
                  + ''.join(f'{r[c]:>20.3f}' for c in names))
        for task, method, lam in sorted({(r['task'], r['method'], r['lam']) for r in pulls}):
            rs = [r for r in pulls if (r['task'], r['method'], r['lam']) == (task, method, lam)]
            print(f'{task:<22}{method:<18}{"mean":>5}{lam:>9g}'
                  + ''.join(f'{_mean([r[c] for r in rs]):>20.3f}' for c in names))
    if args.json:
        print(json.dumps(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
