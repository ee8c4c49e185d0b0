"""Tables and plots of a bench, from its bags only (``bench --report-only`` redraws them).

Writes to the report folder:
    tables.md            Table I (comparison), Table II (ablation), their statistics (per-seed values,
                         bootstrap intervals, area under the best-so-far curve), the ordering check
                         (pgde >= cdmeo >= ga >= random per task, with one-sided Mann-Whitney p-values),
                         the sweeps' tables, per-seed values, and how it was made
    summary.json         {"task": {"method": [best fitness per seed, seeds in increasing order]}}
    statistics.json      the statistics of tables.md: per task and method, per metric, the values per
                         seed, mean, std and bootstrap interval; the ordering check's comparisons
    curves_<task>.png    best-so-far fitness vs evaluations: mean over seeds, band = mean +- std
    pm_<task>.png        p_m per generation of every adaptive run (eq. 11)
    bodies_<task>.png    each run's final best body: a row per method, a column per seed, with its fitness
    sweep_pm.png         Fig. 3: best fitness vs fixed p_m per task, adaptive PGDE as a reference line
    sweep_eps_eta_<task>.png  Fig. 4: mean best fitness over the epsilon x eta grid

"best fitness" of a run is the best fitness of its final population (= best ever evaluated,
selection being elitist).  mean(std): over seeds, std with ddof=1 (0 for one seed).  The
statistics themselves are in stats, the tables in tables, the plots in plots, the header in provenance.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from . import plots, provenance, tables
from .presets import run_config, short_task
from .progress import fmt_duration
from .records import cell_values, collect
from .stats import mean_std
from .tables import METRICS


def _finite_or_none(value):
    """The value with NaN and infinities as None, so that statistics.json is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    return value


def _group_cells(preset: dict, group: str, specs):
    """Tasks and methods of a preset group (Table I or II) that the bench ran, in the preset's order."""
    ran_tasks, ran_labels = {s.task for s in specs}, {s.label for s in specs}
    cells = preset.get(group) or {}
    tasks = [short_task(t) for t in cells.get('tasks', []) if short_task(t) in ran_tasks]
    methods = [m for m in cells.get('methods', []) if m in ran_labels]
    tasks = [t for t in tasks if any(s.task == t and s.label in methods for s in specs)]
    return tasks, methods


def write_report(out: Path, preset: dict, specs, report_dir: Path, command: str = 'bench', wall_s: float = math.nan,
                 workers: int = 1, weights=None) -> dict:
    """Write tables.md, summary.json and the plots; returns {'best': summary mapping, 'files': [...]}."""
    out, report_dir = Path(out), Path(report_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    records = collect(out, specs)
    order = list(dict.fromkeys(s.task for s in specs))
    labels = list(dict.fromkeys(s.label for s in specs))
    groups = {g: [s for s in specs if g in s.groups] for g in ('sweep_pm', 'sweep_eps_eta')}

    def setting(spec, name):  # a sweep point's parameter value, as its run used it
        return getattr(run_config(preset, spec, out), name)

    files = []

    best = {t: {m: cell_values(records, t, m) for m in labels if cell_values(records, t, m)} for t in order}
    best = {t: v for t, v in best.items() if v}
    (report_dir / 'summary.json').write_text(json.dumps(best, indent=1) + '\n')
    files.append('summary.json')

    evaluator = preset.get('evaluator', {})
    run_wall = sum(r.wall_s for r in records.values())
    md = ['# Bench results', '',
          f'- command: `{command}`',
          f'- preset: `{preset.get("source", "")}`',
          f'- commit: {provenance.git_commit()}',
          f'- machine: {provenance.machine()}; {workers} worker(s)',
          f'- evaluator: {evaluator.get("mode")} mode, {evaluator.get("steps")} env steps per evaluation',
          f'- generator prior: {provenance.prior_text(weights)}',
          f'- generator settings: {provenance.generator_text(preset.get("generator"))}',
          f'- simulator (pgde_evaluator fingerprint): {provenance.simulator_text(records)}',
          f'- wall time of this invocation: {fmt_duration(wall_s) if math.isfinite(wall_s) else "(report only)"}; '
          f'sum of the runs\' own wall times: {fmt_duration(run_wall)}',
          f'- finished runs: {len(records)} of {len(specs)}',
          '', 'Best fitness = best of the final population. mean(std) over seeds, std with ddof=1; '
              'bold = best mean of the row; "n=k" marks a cell with fewer seeds than the row\'s others.', '',
          tables.STATISTICS_NOTE, '']

    table_groups = {}
    for group, table, name, plot_prefix in (('comparison', 'Table I', 'comparison', 'curves_'),
                                            ('ablation', 'Table II', 'ablation', 'curves_ablation_')):
        tasks, methods = _group_cells(preset, group, specs)
        if not (tasks and methods):
            continue
        table_groups[group] = (tasks, methods)
        for metric in METRICS:
            caption = f'## {table}: {name} (mean(std) of the {METRICS[metric]})'
            md += [tables.comparison_table(records, tasks, methods, caption, metric), '']
            check = tables.ordering_check(records, tasks, metric) if group == 'comparison' else ''
            if check.count('\n') > 1:  # a row for at least one task with two neighbours of the chain
                md += [f'### Ordering check on the {METRICS[metric]}: PGDE >= CDMEO >= GA >= Random', '',
                       tables.ORDERING_NOTE, '', check, '']
            md += [f'### {table}, {METRICS[metric]}: per seed, with a bootstrap interval of the mean', '',
                   tables.statistics_table(records, tasks, methods, metric), '']
        for task in tasks:
            if plots.plot_curves(records, task, methods, report_dir / f'{plot_prefix}{task}.png'):
                files.append(f'{plot_prefix}{task}.png')
    statistics = _finite_or_none(tables.statistics_json(records, table_groups))
    (report_dir / 'statistics.json').write_text(json.dumps(statistics, indent=1) + '\n')
    files.append('statistics.json')
    for task in order:
        task_labels = [lab for lab in labels if any(k[0] == task and k[1] == lab for k in records)]
        if plots.plot_pm(records, task, task_labels, report_dir / f'pm_{task}.png'):
            files.append(f'pm_{task}.png')
        if plots.plot_bodies(records, task, task_labels, report_dir / f'bodies_{task}.png'):
            files.append(f'bodies_{task}.png')

    sweep = groups['sweep_pm']
    if sweep:
        rows, table = {}, ['## Fig. 3 data: fixed p_m (mean(std) of best fitness)', '',
                           '| Task | p_m | mean(std) | n |', '|---|---:|---:|---:|']
        for task in dict.fromkeys(s.task for s in sweep):
            points = []
            for label, p_m in sorted(dict.fromkeys((s.label, setting(s, 'p_m0')) for s in sweep if s.task == task),
                                     key=lambda cell: cell[1]):
                v = cell_values(records, task, label)
                if v:
                    points.append((p_m,) + mean_std(v))
                    table.append(f'| {task} | {p_m:g} | {points[-1][1]:.2f}({points[-1][2]:.2f}) | {len(v)} |')
            adaptive = cell_values(records, task, 'pgde')
            if adaptive:
                table.append(f'| {task} | adaptive (PGDE) | {mean_std(adaptive)[0]:.2f}({mean_std(adaptive)[1]:.2f})'
                             f' | {len(adaptive)} |')
            if points:
                rows[task] = (sorted(points), mean_std(adaptive) if adaptive else None)
        if rows:
            plots.plot_sweep_pm(rows, report_dir / 'sweep_pm.png')
            files.append('sweep_pm.png')
        md += table + ['']
    grid_specs = groups['sweep_eps_eta']
    if grid_specs:
        for task in dict.fromkeys(s.task for s in grid_specs):
            cells = {(setting(s, 'epsilon'), setting(s, 'eta')): s.label for s in grid_specs if s.task == task}
            epsilons = sorted({e for e, _ in cells})
            etas = sorted({h for _, h in cells})
            grid = np.full((len(epsilons), len(etas)), np.nan)
            for (e, h), label in cells.items():
                v = cell_values(records, task, label)
                if v:
                    grid[epsilons.index(e), etas.index(h)] = np.mean(v)
            md += [f'## Fig. 4 data: {task}, mean best fitness (rows epsilon, columns eta)', '',
                   '| epsilon \\ eta | ' + ' | '.join(f'{h:g}' for h in etas) + ' |',
                   '|---|' + '---:|' * len(etas)]
            md += [f'| {e:g} | ' + ' | '.join('-' if not math.isfinite(x) else f'{x:.2f}' for x in row) + ' |'
                   for e, row in zip(epsilons, grid)]
            md.append('')
            if np.isfinite(grid).any():
                plots.plot_grid(task, epsilons, etas, grid, report_dir / f'sweep_eps_eta_{task}.png')
                files.append(f'sweep_eps_eta_{task}.png')

    md += ['## Search diagnostics (summed over seeds)', '',
           '"final best made by": the operator that made each run\'s final best body; "new-best offspring": '
           'offspring (after the initial population) that raised the run\'s best-so-far fitness, by operator; '
           '"N_d a generation": the diffusion offspring a generation asked for (the ratio\'s allocation, eq. 12), '
           'mean over generations 1 onwards and over seeds; '
           'confidence (eq. 6) and regressor loss (eq. 4): the generator\'s reports, mean over generations.', '',
           tables.diagnostics_table(records, order, labels), '']
    md += ['## Per seed (best fitness of each run)', '',
           'The "(initial population)" row is the best of the initial random bodies, which every method of a '
           'seed shares (generation 0): what a method adds is its value minus this one.', '',
           tables.seeds_table(records, order, labels), '']
    (report_dir / 'tables.md').write_text('\n'.join(md))
    files.insert(0, 'tables.md')
    return {'best': best, 'files': files}
