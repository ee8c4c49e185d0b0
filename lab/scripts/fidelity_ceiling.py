#!/usr/bin/env python3
"""How well can any simulator agree with EvoGym?  EvoGym against itself under a perturbed gait.

    python lab/scripts/fidelity_ceiling.py FILE [FILE ...] [--workers 2] [--json OUT]

Each FILE is written by ``lab/scripts/evogym_measure.py perturbed TASK`` (EvoGym 2.0, in its own venv): the
reference's own bodies of one task under its gaits with the amplitude 0.5 changed (0.48 by default) or the
periods scaled.  Such a change should not matter to what a body is; how much it moves EvoGym's own
outcomes is the most that another simulator can hope to agree with EvoGym on.  For each file and each
part (calibration, validation: fidelity.split) this prints fidelity.score's figures for four pairs:

* ``evogym~evogym``: EvoGym perturbed against the reference (EvoGym unperturbed): the ceiling;
* ``ours~ours``: our simulator perturbed against ours unperturbed: how chaotic ours is;
* ``ours~evogym``: the ordinary comparison (bench_fidelity's figures);
* ``ours~evogym (perturbed)``: both perturbed, a second sample of the ordinary comparison.

Besides fidelity.score's figures: ``scale_top_decile``, the scale on the tenth of the pairs that the first
of the pair moves farthest (selection on one simulator, as evolution selects in ours), and per moving gait
its scale (``scale_by_gait``).

Run it in the project's environment (``source pgde_ws/install/setup.bash``).
"""

import argparse
import json
import multiprocessing
import sys
from pathlib import Path

import numpy as np

from pgde_bench import fidelity

FIGURES = ('rho_dx', 'rho_best_gait', 'scale', 'scale_top_decile', 'end_agreement')


def perturbed_gaits(data: dict) -> list:
    """The reference's gaits as the file's EvoGym run changed them."""
    fidelity.require_reference_gaits(data.get('gaits'), data['task'])
    gaits = fidelity.load_reference()['gaits']
    return [g if g['period'] is None
            else dict(g, amplitude=data['amplitude'], period=g['period'] * data['period_scale']) for g in gaits]


def moving_abs_dx(episodes: dict, gaits: list) -> np.ndarray:
    """|dx| of each body (rows, in key order) under each moving gait of ``gaits`` (columns)."""
    moving = [j for j, g in enumerate(gaits) if g['period'] is not None]
    return np.array([[abs(episodes[k][j].dx) for j in moving] for k in sorted(episodes)])


def scale_by_gait(ours: dict, evo: dict, gaits: list) -> dict:
    """{gait name: mean |dx| in ``ours`` over mean |dx| in ``evo``} for each moving gait of ``gaits``, over the
    bodies both hold: whether the disagreement depends on the gait's period."""
    a, b = moving_abs_dx(ours, gaits), moving_abs_dx(evo, gaits)
    names = [g['name'] for g in gaits if g['period'] is not None]
    return {name: float(np.mean(a[:, j]) / np.mean(b[:, j])) for j, name in enumerate(names)}


def scale_where_first_is_generous(first: dict, second: dict, gaits: list, share: float = 0.1) -> float:
    """mean |dx| in ``first`` over mean |dx| in ``second`` on the ``share`` of (body, moving gait) pairs that
    ``first`` moves farthest: what selection on ``first`` sees of the second, as evolution selects in ours."""
    return scale_on_top(moving_abs_dx(first, gaits).ravel(), moving_abs_dx(second, gaits).ravel(), share)


def scale_on_top(first_abs_dx: np.ndarray, second_abs_dx: np.ndarray, share: float = 0.1) -> float:
    """mean of the first simulator's |dx| over the second's on the ``share`` of pairs where the first's is largest."""
    top = np.argsort(-first_abs_dx, kind='stable')[:max(1, round(share * first_abs_dx.size))]
    return float(first_abs_dx[top].mean() / second_abs_dx[top].mean())


def compare(path: Path, pool) -> dict:
    """{part: {pair: figures}} for one file."""
    data = json.loads(path.read_text())
    if 'reference_indices' not in data:
        raise ValueError(f'{path}: not a `evogym_measure.py perturbed` file (it names no reference bodies)')
    task, indices = data['task'], data['reference_indices']
    evo = fidelity.reference_episodes(task, indices)
    evo_p = {i: [fidelity.Episode.from_reference(e) for e in gaits] for i, gaits in zip(indices, data['results'])}
    ours = fidelity.replay_task(task, indices, pool=pool)
    gaits, gaits_p = fidelity.load_reference()['gaits'], perturbed_gaits(data)
    ours_p = fidelity.replay_task(task, indices, pool=pool, gaits=gaits_p)
    pairs = {'evogym~evogym': (evo_p, evo), 'ours~ours': (ours_p, ours), 'ours~evogym': (ours, evo),
             'ours~evogym (perturbed)': (ours_p, evo_p)}
    out = {}
    for part, members in fidelity.split(fidelity.load_reference()['tasks'][task]['n_bodies']).items():
        keys = sorted(set(members.tolist()) & set(indices))
        if not keys:
            continue
        out[part] = {}
        for name, (a, b) in pairs.items():
            a, b = {k: a[k] for k in keys}, {k: b[k] for k in keys}
            out[part][name] = dict(fidelity.score(a, b), scale_by_gait=scale_by_gait(a, b, gaits),
                                   scale_top_decile=scale_where_first_is_generous(a, b, gaits))
    return {'task': task, 'amplitude': data['amplitude'], 'period_scale': data['period_scale'],
            'periods': {g['name']: g['period'] for g in gaits_p}, 'parts': out}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('files', nargs='+', type=Path)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--json', type=Path, help='also write every figure here')
    args = parser.parse_args(argv)
    results = []
    with multiprocessing.get_context('spawn').Pool(args.workers) as pool:
        for path in args.files:
            result = compare(path, pool)
            results.append(result)
            print(f'\n{result["task"]}: gait amplitude {result["amplitude"]} (reference 0.5), '
                  f'periods x {result["period_scale"]}')
            print(f'{"part":12s} {"pair":25s}' + ''.join(f'{f:>17s}' for f in FIGURES) + f'{"ends a/b":>10s}')
            for part, rows in result['parts'].items():
                for name, row in rows.items():
                    print(f'{part:12s} {name:25s}' + ''.join(f'{row[f]:17.3f}' for f in FIGURES)
                          + f'{row["ends_ours"]:>5d}/{row["ends_evogym"]:<4d}', flush=True)
            print('scale per gait (mean |dx| over mean |dx|; in brackets the period in env steps, perturbed):')
            for part, rows in result['parts'].items():
                for name, row in rows.items():
                    print(f'{part:12s} {name:25s}' + ''.join(f'  {g} ({result["periods"][g]:g}) {v:.3f}'
                                                             for g, v in row['scale_by_gait'].items()))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
