"""Does the generator's guidance help?  Measured from finished runs' bags, nothing re-evaluated.

    python -m pgde_evolver.guidance_check BAG_OR_DIR... [--weights prior.pt] [--json]

For every run with diffusion offspring (PGDE, CDMEO and the ablations) it reports, over its
generations g >= 1:

* ``regressor_rho``: how well the preference regressor, trained as the run trained it on the
  batches of generations 0..g-1, ranks the bodies of generation g before they are evaluated:
  Spearman of s_phi(x_0, t=0) against their fitness (mean over generations).  About 0 means the
  guidance pushes in no useful direction, whatever its strength.
* ``diffusion_rank`` / ``mutation_rank``: the mean within-generation rank (0 worst .. 1 best)
  of the offspring each operator made: which operator's bodies are better.

(The bench report's diagnostics table has the rest: mean confidence, new bests by operator.)

The regressor is rebuilt with the generator's own code, from the run's seed and recorded batches
(the generator is deterministic given its inputs); its training loss is checked against the one the
run recorded, so a wrong ``--weights`` is an error, not a silent other regressor.  Runs of other
methods are skipped.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from .bag import read_run


def _spearman(a, b) -> float:
    """Rank correlation, ties sharing their mean rank (the ranks of eq. 1)."""
    from pgde_generator.preference import soft_targets
    ra, rb = soft_targets(a), soft_targets(b)
    if ra.std() == 0 or rb.std() == 0:
        return math.nan
    return float(np.corrcoef(ra, rb)[0, 1])


def check_run(path, generator) -> dict | None:
    """The figures above for one bag, or None when its method makes no diffusion offspring or the run
    has not used its budget yet."""
    import torch
    from pgde_generator.diffusion import encode
    from pgde_generator.preference import soft_targets

    run = read_run(path)
    config = run.config()
    s = config.settings
    if not s.diffusion or not run.summaries or run.summaries[-1].evaluations_used < config.budget:
        return None
    history, rhos = [], []
    ranks = {'diffusion': [], 'mutation': []}
    for summary in run.summaries:
        ok = [r for r in summary.offspring if r.ok]
        fitness = np.array([r.fitness for r in ok])
        if summary.index >= 1 and len(ok) >= 2:
            reg, loss = generator.regressor_for(run.run_id, config.seed, history, s.label_mode,
                                                config.binary_top_fraction)
            report = run.reports.get(summary.index, {})
            recorded = report.get('regressor_loss', math.nan)
            if math.isfinite(recorded) and not math.isclose(loss, recorded, rel_tol=1e-5, abs_tol=1e-9):
                raise ValueError(f'{path}: generation {summary.index}: the rebuilt regressor\'s loss {loss:.6g} is '
                                 f'not the recorded {recorded:.6g}: not the run\'s regressor (another --weights?)')
            if len(ok) >= 3:  # a rank correlation of two bodies says nothing
                with torch.no_grad():
                    pred = reg(encode([r.candidate.body for r in ok]), torch.zeros(len(ok), dtype=torch.long))
                rhos.append(_spearman(pred.numpy(), fitness))
            for r, rank in zip(ok, soft_targets(fitness)):  # eq. 1: 0 worst .. 1 best
                ranks['diffusion' if r.candidate.origin == 'diffusion' else 'mutation'].append(rank)
        if ok:
            history.append((np.stack([r.candidate.body for r in ok]).astype(np.uint8), fitness))
    finite = [r for r in rhos if math.isfinite(r)]
    return {
        'method': config.method, 'task': config.task.split('/')[-1], 'seed': config.seed,
        'best': float(run.summaries[-1].best_fitness) if run.summaries else math.nan,
        'regressor_rho': float(np.mean(finite)) if finite else math.nan,
        'diffusion_rank': float(np.mean(ranks['diffusion'])) if ranks['diffusion'] else math.nan,
        'mutation_rank': float(np.mean(ranks['mutation'])) if ranks['mutation'] else math.nan,
        'n_diffusion': len(ranks['diffusion']), 'n_mutation': len(ranks['mutation']),
    }


def _bags(paths) -> list:
    found = []
    for p in map(Path, paths):
        found += sorted(p.rglob('*.mcap')) if p.is_dir() else [p]
    return [p for p in found if '.resume' not in p.name]


COLUMNS = ('best', 'regressor_rho', 'diffusion_rank', 'mutation_rank')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('paths', nargs='+', help='bags, or folders searched for *.mcap')
    p.add_argument('--weights', default=None, help='the prior the runs used (default: the shipped prior.pt)')
    p.add_argument('--json', action='store_true', help='print every run\'s figures as one JSON list, last line')
    args = p.parse_args(argv)
    import torch
    torch.set_num_threads(1)
    from pgde_generator.generator import OffspringGenerator
    generator = OffspringGenerator(weights=args.weights)
    rows = [r for r in (check_run(b, generator) for b in _bags(args.paths)) if r is not None]
    if not rows:
        print('guidance_check: no run with diffusion offspring in ' + ' '.join(args.paths), file=sys.stderr)
        return 2
    print(f'{"task":<22}{"method":<18}{"seed":>5}' + ''.join(f'{c:>20}' for c in COLUMNS))
    groups = {}
    for r in rows:
        groups.setdefault((r['task'], r['method']), []).append(r)
        print(f'{r["task"]:<22}{r["method"]:<18}{r["seed"]:>5}' + ''.join(f'{r[c]:>20.3f}' for c in COLUMNS))
    for (task, method), rs in sorted(groups.items()):
        print(f'{task:<22}{method:<18}{"mean":>5}'
              + ''.join(f'{float(np.nanmean([r[c] for r in rs])):>20.3f}' for c in COLUMNS))
    if args.json:
        print(json.dumps(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
