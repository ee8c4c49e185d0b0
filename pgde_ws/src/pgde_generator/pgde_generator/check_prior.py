"""Diagnostics of the prior: ``python -m pgde_generator.check_prior [--json] [--weights PATH]``.

For ``--n`` (1,000) plain samples: the fraction valid as decoded (before repair),
the fraction unique (distinct pgde_core.body_hash), the fraction valid after
repair, and the voxel-type histogram against the training distribution
(pgde_core.sample_random_body).  Then the time to sample a batch of 64, plain and
guided (default GuidanceConfig, a freshly initialised regressor: the cost does not
depend on what it learnt), best of ``--reps``, on one thread.  With --json the last
line is one JSON object (keys valid_raw, unique, sample_s_64_guided, ...).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from pgde_core import NUM_TYPES, VOXEL_NAMES, body_hash, is_valid, repair

from .diffusion import decode, sample
from .generator import GuidanceConfig
from .guidance import ConfidenceGuide
from .model import PreferenceRegressor
from .prior import feasible_bodies, load_prior

TIMING_BATCH = 64
SAMPLE_BATCH = 250


def type_histogram(grids) -> list:
    counts = np.bincount(np.concatenate([np.asarray(g).ravel() for g in grids]), minlength=NUM_TYPES)
    return [round(float(c), 4) for c in counts / counts.sum()]


def _best_time(fn, reps: int) -> float:
    best = float('inf')
    for _ in range(reps):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def prior_figures(prior, seed: int = 0, n: int = 1000, reps: int = 3) -> dict:
    gen = torch.Generator().manual_seed(seed)
    grids = np.concatenate([decode(sample(prior.eps_model, prior.schedule, min(SAMPLE_BATCH, n - i), prior.arch.shape,
                                          gen)) for i in range(0, n, SAMPLE_BATCH)])
    rng = np.random.default_rng(seed)
    repaired = [g if is_valid(g) else repair(g, rng) for g in grids]
    cfg = GuidanceConfig()
    reg = PreferenceRegressor(prior.arch.shape, cfg.regressor_channels, cfg.regressor_blocks).eval()

    def plain():
        sample(prior.eps_model, prior.schedule, TIMING_BATCH, prior.arch.shape, gen)

    def guided():
        guide = ConfidenceGuide(reg, prior.schedule.betas, cfg.lam, cfg.rho, cfg.t_thresh, cfg.eps)
        sample(prior.eps_model, prior.schedule, TIMING_BATCH, prior.arch.shape, gen, guide)

    return {
        'n': n,
        'valid_raw': float(np.mean([is_valid(g) for g in grids])),
        'unique': len({body_hash(g) for g in grids}) / n,
        'valid_after_repair': float(np.mean([b is not None for b in repaired])),
        'unique_valid_after_repair': len({body_hash(b) for b in repaired if b is not None}) / n,
        'type_names': [VOXEL_NAMES[k] for k in range(NUM_TYPES)],
        'type_hist_samples': type_histogram(grids),
        'type_hist_training': type_histogram(feasible_bodies(2000, seed + 1, prior.arch.shape)),
        'sample_s_64_plain': round(_best_time(plain, reps), 4),
        'sample_s_64_guided': round(_best_time(guided, reps), 4),
        'T': prior.arch.T,
        't_thresh': cfg.t_thresh,
    }


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--json', action='store_true', help='end with one JSON line of all figures')
    p.add_argument('--weights', default=None, help='prior weights file (default: the shipped prior)')
    p.add_argument('--n', type=int, default=1000)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--reps', type=int, default=3, help='timing repetitions (best is reported)')
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    prior = load_prior(args.weights)
    fig = prior_figures(prior, args.seed, args.n, args.reps)
    print(f'prior {prior.path} (T={fig["T"]}, guidance for t <= {fig["t_thresh"]})')
    print(f'{fig["n"]} samples: valid before repair {fig["valid_raw"]:.3f}, unique {fig["unique"]:.3f}, '
          f'valid after repair {fig["valid_after_repair"]:.3f}, unique valid {fig["unique_valid_after_repair"]:.3f}')
    print('voxel types  ' + '  '.join(f'{k:>6}' for k in fig['type_names']))
    print('samples      ' + '  '.join(f'{v:6.3f}' for v in fig['type_hist_samples']))
    print('training     ' + '  '.join(f'{v:6.3f}' for v in fig['type_hist_training']))
    print(f'sampling 64 bodies on 1 thread: plain {fig["sample_s_64_plain"]:.3f} s, '
          f'guided {fig["sample_s_64_guided"]:.3f} s')
    if args.json:
        print(json.dumps(fig))


if __name__ == '__main__':
    main()
