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
statistics themselves are in bench_stats.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from . import bench_stats
from .bench_presets import SIMULATOR_VERSION_KEY, run_config, short_task
from .bench_stats import mean_std
from .config import METHODS
from .loop import cpu_model

# The ordering the issue asks about: each method at least as good as the next (mean best fitness).
# CPPN-NEAT is in Table I but not in the chain (the paper ranks it neither above nor below GA/CDMEO).
ORDER = ('pgde', 'cdmeo', 'ga', 'random')
# Vertical offset between the seeds' p_m lines (p_m moves in steps of eta = 0.1).
PM_PLOT_OFFSET = 0.01
# What a run is measured by: the final best fitness, and the sample efficiency of the search.
METRICS = {'best': 'final best fitness', 'auc': 'area under the best-so-far curve / budget'}
TITLES = {name: method.title for name, method in METHODS.items()}


@dataclass
class RunRecord:
    best: float                 # best fitness of the final population
    curve: np.ndarray           # best-so-far fitness after each evaluation (NaN before the first success)
    generations: List[int]
    p_m: List[float]            # p_m used in each generation
    wall_s: float
    evaluations: int
    budget: int
    failed: int                 # failed evaluations
    init_best: float = math.nan  # best of the initial population (the same for every method of a seed)
    best_origin: str = ''       # operator that made the final best body: init, mutation, diffusion, random, cppn
    new_best: Dict[str, int] = field(default_factory=dict)  # offspring that raised the best-so-far, by origin
    n_d: float = math.nan       # diffusion offspring a generation (N_d as allocated), mean over generations >= 1
    confidence: float = math.nan  # mean over generations of the generator's mean confidence (eq. 6)
    regressor_loss: float = math.nan  # mean over generations of the regressor's loss (eq. 4)
    generator_failures: int = 0
    simulator: str = ''         # the simulator's fingerprint recorded in the bag ('' when none was)
    best_body: Optional[np.ndarray] = None  # the final best body (None when no evaluation succeeded)

    @property
    def complete(self) -> bool:
        return self.evaluations >= self.budget

    @property
    def auc(self) -> float:
        return bench_stats.area_under_curve(self.curve, self.budget)


def record_of(bag: Path) -> Optional[RunRecord]:
    from .bag import BagError, read_run
    try:
        contents = read_run(bag)
    except BagError:
        return None
    s = contents.summaries
    if not s:
        return None
    results = [r for g in s for r in g.offspring]
    values = [r.fitness if r.ok else math.nan for r in results]
    curve = np.fmax.accumulate(np.array(values, dtype=float)) if values else np.zeros(0)
    init = s[0].offspring
    top, new_best = max((r.fitness for r in init if r.ok), default=-math.inf), {}
    for r in results[len(init):]:  # offspring after the initial population, in evaluation order
        if r.ok and r.fitness > top:
            new_best[r.candidate.origin] = new_best.get(r.candidate.origin, 0) + 1
            top = r.fitness
    reports = list(contents.reports.values())

    def mean_of(key):
        v = [float(x.get(key, math.nan)) for x in reports if not x.get('failed')]
        v = [x for x in v if math.isfinite(x)]
        return float(np.mean(v)) if v else math.nan

    return RunRecord(best=float(s[-1].best_fitness), curve=curve, generations=[g.index for g in s],
                     p_m=[g.p_m for g in s], wall_s=float(s[-1].wall_time_s), evaluations=s[-1].evaluations_used,
                     budget=int(contents.parameters.get('budget', s[-1].budget)),
                     failed=sum(not r.ok for r in results), init_best=float(s[0].best_fitness),
                     best_origin=s[-1].best.origin if s[-1].best is not None else '', new_best=new_best,
                     n_d=float(np.mean([g.n_d for g in s[1:]])) if len(s) > 1 else math.nan,
                     confidence=mean_of('mean_confidence'), regressor_loss=mean_of('regressor_loss'),
                     generator_failures=sum(1 for x in reports if x.get('failed')),
                     simulator=contents.versions.get(SIMULATOR_VERSION_KEY, ''),
                     best_body=np.asarray(s[-1].best.body) if s[-1].best is not None else None)


def collect(out: Path, specs) -> Dict[tuple, RunRecord]:
    """(task, label, seed) -> RunRecord of every finished run of ``specs`` found under ``out``."""
    records = {}
    for spec in specs:
        bag = spec.bag_path(out)
        rec = record_of(bag) if bag.is_file() else None
        if rec is not None and rec.complete:
            records[(spec.task, spec.label, spec.seed)] = rec
    return records


def _values(records, task, label, metric='best') -> List[float]:
    """The metric (a METRICS key) of each run of the cell, seeds ascending."""
    return [getattr(records[k], metric) for k in sorted(k for k in records if k[0] == task and k[1] == label)]


def _title(label: str) -> str:
    return TITLES.get(label, label)


def comparison_table(records, tasks, labels, caption: str, metric='best') -> str:
    """Markdown table: rows tasks, columns methods, mean(std) of the metric, best mean in bold."""
    lines = [caption, '', '| Task | ' + ' | '.join(_title(m) for m in labels) + ' |',
             '|---|' + '---:|' * len(labels)]
    for task in tasks:
        stats = {m: mean_std(_values(records, task, m, metric)) for m in labels if _values(records, task, m, metric)}
        top = max((s[0] for s in stats.values()), default=None)
        cells = []
        for m in labels:
            if m not in stats:
                cells.append('-')
                continue
            mean, std = stats[m]
            n = len(_values(records, task, m, metric))
            text = f'{mean:.2f}({std:.2f})' + ('' if n == _expected(records, task) else f' n={n}')
            cells.append(f'**{text}**' if mean == top else text)
        lines.append(f'| {task} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _expected(records, task) -> int:
    return max((sum(1 for k in records if k[0] == task and k[1] == lab)
                for lab in {k[1] for k in records if k[0] == task}), default=0)


def seeds_table(records, tasks, labels) -> str:
    seeds = sorted({k[2] for k in records})
    lines = ['| Task | Method | ' + ' | '.join(f'seed {s}' for s in seeds) + ' | evals | wall (s, mean) |',
             '|---|---|' + '---:|' * (len(seeds) + 2)]
    for task in tasks:
        init = {k[2]: records[k].init_best for k in records if k[0] == task}
        if init:
            lines.append(f'| {task} | (initial population) | '
                         + ' | '.join(f'{init[s]:.3f}' if s in init else '-' for s in seeds) + ' | | |')
        for m in labels:
            recs = {k[2]: records[k] for k in records if k[0] == task and k[1] == m}
            if not recs:
                continue
            cells = [f'{recs[s].best:.3f}' if s in recs else '-' for s in seeds]
            evals = next(iter(recs.values())).budget
            wall = np.mean([r.wall_s for r in recs.values()])
            lines.append(f'| {task} | {_title(m)} | ' + ' | '.join(cells) + f' | {evals} | {wall:.0f} |')
    return '\n'.join(lines)


def diagnostics_table(records, tasks, labels) -> str:
    """Per task and method, over seeds: where the best bodies came from, and the generator's figures."""
    lines = ['| Task | Method | final best made by | new-best offspring by origin | N_d a generation | '
             'mean confidence | regressor loss | generator failures |', '|---|---|---|---|---:|---:|---:|---:|']
    for task in tasks:
        for m in labels:
            recs = [records[k] for k in sorted(records) if k[0] == task and k[1] == m]
            if not recs:
                continue
            origins, gains = {}, {}
            for r in recs:
                origins[r.best_origin] = origins.get(r.best_origin, 0) + 1
                for o, n in r.new_best.items():
                    gains[o] = gains.get(o, 0) + n

            def mean(values, digits):
                values = [v for v in values if math.isfinite(v)]
                return f'{np.mean(values):.{digits}f}' if values else '-'  # '-': no generator in this method

            lines.append(f'| {task} | {_title(m)} | ' + ', '.join(f'{o} {n}' for o, n in sorted(origins.items()))
                         + ' | ' + (', '.join(f'{o} {n}' for o, n in sorted(gains.items())) or 'none')
                         + f' | {mean([r.n_d for r in recs], 1)}'
                         + f' | {mean([r.confidence for r in recs], 3)} | {mean([r.regressor_loss for r in recs], 4)}'
                         + f' | {sum(r.generator_failures for r in recs)} |')
    return '\n'.join(lines)


def summaries(records, tasks, labels, metric) -> Dict[str, Dict[str, bench_stats.Summary]]:
    """{task: {method: Summary over its seeds}} of one metric, for the cells that have runs."""
    return {task: {m: bench_stats.Summary.of(_values(records, task, m, metric))
                   for m in labels if _values(records, task, m, metric)} for task in tasks}


def _fmt_interval(s: bench_stats.Summary) -> str:
    return '-' if not math.isfinite(s.low) else f'[{s.low:.2f}, {s.high:.2f}]'


def statistics_table(records, tasks, labels, metric) -> str:
    """Per task and method: the metric per seed, mean(std) and the bootstrap interval of the mean."""
    lines = ['| Task | Method | n | per seed (seeds ascending) | mean(std) '
             f'| bootstrap {bench_stats.CONFIDENCE:.0%} interval of the mean |', '|---|---|---:|---|---:|---:|']
    for task, cells in summaries(records, tasks, labels, metric).items():
        for m, s in cells.items():
            lines.append(f'| {task} | {_title(m)} | {len(s.values)} | ' + ', '.join(f'{v:.3f}' for v in s.values)
                         + f' | {s.mean:.2f}({s.std:.2f}) | {_fmt_interval(s)} |')
    return '\n'.join(lines)


def _link(a: str, b: str) -> str:
    return f'{a}>={b}'


def orderings(records, tasks, metric) -> Dict[str, Dict[str, bench_stats.Comparison]]:
    """{task: {'pgde>=cdmeo': Comparison, ...}}: each link of ORDER whose two methods ran on the task."""
    result = {}
    for task in tasks:
        values = {m: _values(records, task, m, metric) for m in ORDER}
        links = {_link(a, b): bench_stats.compare(values[a], values[b])
                 for a, b in zip(ORDER, ORDER[1:]) if values[a] and values[b]}
        if links:
            result[task] = links
    return result


def orderings_over_tasks(records, tasks, metric) -> Dict[str, bench_stats.PooledComparison]:
    """{'pgde>=cdmeo': PooledComparison, ...}: each link of ORDER whose two methods ran on two or more of
    ``tasks``, tested over those tasks together (bench_stats.compare_over_tasks).  A link with more seeds
    than the exact test enumerates (over 10 a side) is left out."""
    result = {}
    for a, b in zip(ORDER, ORDER[1:]):
        pairs = [(va, vb) for va, vb in ((_values(records, task, a, metric), _values(records, task, b, metric))
                                         for task in tasks) if len(va) >= 2 and len(vb) >= 2]
        if len(pairs) >= 2 and bench_stats.can_stratify(pairs):
            result[_link(a, b)] = bench_stats.compare_over_tasks(pairs)
    return result


def _chain_verdict(links: Dict[str, bench_stats.Comparison]) -> str:
    """The whole chain holds when every link holds; holds, not significant when every mean is in order."""
    if len(links) < len(ORDER) - 1:
        return '-'  # a method of the chain did not run
    verdicts = {c.verdict for c in links.values()}
    for verdict in (bench_stats.DOES_NOT_HOLD, bench_stats.HOLDS_NOT_SIGNIFICANT):
        if verdict in verdicts:
            return verdict
    return bench_stats.HOLDS


def _fmt_comparison(c: bench_stats.Comparison) -> str:
    p = f'p={c.p_value:.3f}' if math.isfinite(c.p_value) else 'no test: one seed'
    return f'{c.verdict} ({c.difference:+.2f}, {p})'


def _fmt_pooled(c: bench_stats.PooledComparison) -> str:
    return f'{c.verdict} ({c.tasks_ahead} of {c.tasks} tasks ahead, p={c.p_value:.3f})'


def ordering_check(records, tasks, metric='best') -> str:
    """Per task: does mean(pgde) >= mean(cdmeo) >= mean(ga) >= mean(random) hold, and is each link significant?
    Then, where a link ran on two or more tasks, the same link over those tasks together."""
    lines = ['| Task | ' + ' | '.join(f'{_title(a)} >= {_title(b)}' for a, b in zip(ORDER, ORDER[1:]))
             + ' | whole chain |', '|---|' + ':---:|' * len(ORDER)]
    for task, links in orderings(records, tasks, metric).items():
        cells = [_fmt_comparison(links[_link(a, b)]) if _link(a, b) in links else '-' for a, b in zip(ORDER, ORDER[1:])]
        lines.append(f'| {task} | ' + ' | '.join(cells) + f' | {_chain_verdict(links)} |')
    pooled = orderings_over_tasks(records, tasks, metric)
    if pooled:
        cells = [_fmt_pooled(pooled[_link(a, b)]) if _link(a, b) in pooled else '-' for a, b in zip(ORDER, ORDER[1:])]
        lines.append('| all tasks, stratified | ' + ' | '.join(cells) + f' | {_chain_verdict(pooled)} |')
    return '\n'.join(lines)


def statistics_json(records, groups) -> dict:
    """statistics.json: {'settings', 'tasks': {task: {method: {metric: Summary}}}, 'ordering': {metric: ...},
    'ordering_over_tasks': {metric: {link: PooledComparison}}}.

    ``groups``: {'comparison' | 'ablation': (tasks, methods)} of the tables that the bench ran."""
    tasks = {}
    for group_tasks, methods in groups.values():
        for metric in METRICS:
            for task, cells in summaries(records, group_tasks, methods, metric).items():
                for m, s in cells.items():
                    tasks.setdefault(task, {}).setdefault(m, {})[metric] = dataclasses.asdict(s)
    comparison_tasks = groups.get('comparison', ([], []))[0]
    return {'settings': {'bootstrap': 'percentile', 'resamples': bench_stats.BOOTSTRAP_RESAMPLES,
                         'seed': bench_stats.BOOTSTRAP_SEED, 'confidence': bench_stats.CONFIDENCE,
                         'test': 'one-sided Mann-Whitney U, exact', 'significance': bench_stats.SIGNIFICANCE,
                         'test_over_tasks': 'one-sided, stratified by task: the sum of U, exact',
                         'metrics': METRICS},
            'tasks': tasks,
            'ordering': {metric: {task: {link: dataclasses.asdict(c) for link, c in links.items()}
                                  for task, links in orderings(records, comparison_tasks, metric).items()}
                         for metric in METRICS},
            'ordering_over_tasks': {metric: {link: dataclasses.asdict(c) for link, c in
                                             orderings_over_tasks(records, comparison_tasks, metric).items()}
                                    for metric in METRICS}}


def _finite_or_none(value):
    """The value with NaN and infinities as None, so that statistics.json is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    return value


STATISTICS_NOTE = (
    f'Statistics (pgde_evolver/bench_stats.py, scipy.stats): the bootstrap interval is the percentile '
    f'{bench_stats.CONFIDENCE:.0%} interval of the mean over seeds from {bench_stats.BOOTSTRAP_RESAMPLES} '
    f'resamples (generator seed {bench_stats.BOOTSTRAP_SEED}); with few seeds it is narrower than the true '
    'uncertainty. The area under the best-so-far curve is the mean, over the budget\'s evaluations, of the '
    'best fitness found so far (the area under that step curve divided by the budget, in fitness units): '
    'it rewards finding good bodies early, not only finding them.')
ORDERING_NOTE = (
    'Each link: "holds" = the mean of the left method is at least the right one\'s and a one-sided '
    'Mann-Whitney U test (exact, ties included; H1: the left method\'s runs tend to be larger) gives p < '
    f'{bench_stats.SIGNIFICANCE}; "holds, not significant" = the means are in that order but p >= '
    f'{bench_stats.SIGNIFICANCE}; "does not hold" = the left mean is smaller. In brackets: the difference of the '
    'means and p. With n seeds on each side the smallest possible p is 1/C(2n, n): 1/252 = 0.004 for 5 vs 5, '
    '1/20 = 0.05 for 3 vs 3 (so 3 seeds can never be significant). The whole chain: "holds" when every link '
    'holds, "holds, not significant" when every mean is in order, else "does not hold"; "-" where a method '
    'did not run. No correction for the three tests per task. "all tasks, stratified": each link over every '
    'task it ran on, as one test stratified by task (the sum over tasks of U, against its exact distribution '
    'when the runs are split at random within each task; fitness scales of different tasks do not mix); '
    '"holds" there = the left method\'s runs are the larger ones more often than not over those tasks and '
    f'p < {bench_stats.SIGNIFICANCE}; in brackets the tasks where the left mean is at least the right one.')


# ---------------------------------------------------------------------------------------------
# Plots (matplotlib, Agg).

def _plt():
    os.environ.setdefault('MPLBACKEND', 'Agg')
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _save_lines(plt, fig, ax, drawn, path) -> bool:
    """Grid and legend, and the file written only when a line was drawn (an empty plot is no picture)."""
    ax.grid(alpha=0.3)
    if drawn:
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    plt.close(fig)
    return drawn


def plot_curves(records, task, labels, path) -> bool:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    drawn = False
    for m in labels:
        curves = [records[k].curve for k in sorted(records) if k[0] == task and k[1] == m]
        if not curves:
            continue
        n = min(len(c) for c in curves)
        stack = np.stack([c[:n] for c in curves])
        x = np.arange(1, n + 1)
        with np.errstate(all='ignore'):  # NaN before a seed's first successful evaluation
            mean = np.nanmean(stack, axis=0)
            std = np.nanstd(stack, axis=0, ddof=1) if len(curves) > 1 else np.zeros_like(mean)
        line, = ax.plot(x, mean, label=f'{_title(m)} (n={len(curves)})')
        ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.15)
        drawn = True
    ax.set_xlabel('fitness evaluations')
    ax.set_ylabel('best-so-far fitness')
    ax.set_title(f'{task}: mean over seeds, band = mean +- std (ddof=1)')
    return _save_lines(plt, fig, ax, drawn, path)


def plot_pm(records, task, labels, path) -> bool:
    plt = _plt()
    adaptive = [m for m in labels if m in METHODS and METHODS[m].adaptive]
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    drawn = False
    for i, m in enumerate(adaptive):
        color = f'C{i}'
        keys = sorted(k for k in records if k[0] == task and k[1] == m)
        for j, k in enumerate(keys):
            r = records[k]
            shift = PM_PLOT_OFFSET * (j - (len(keys) - 1) / 2)  # seeds on the same steps stay visible
            ax.step(r.generations[1:], np.array(r.p_m[1:]) + shift, where='post', color=color, alpha=0.7,
                    marker='o', markersize=3, label=_title(m) if j == 0 else None)
            drawn = True
    ax.set_xlabel('generation')
    ax.set_ylabel('p_m (mutation share)')
    ax.set_ylim(0, 1)
    ax.set_title(f'{task}: p_m per generation (eq. 11), one line per seed,\n'
                 f'seeds offset by {PM_PLOT_OFFSET} so that equal trajectories stay visible', fontsize=9)
    return _save_lines(plt, fig, ax, drawn, path)


def plot_bodies(records, task, labels, path) -> bool:
    """Each run's final best body, a row per method and a column per seed, titled with its fitness."""
    from .pictures import body_image
    rows = [(m, sorted((k[2], records[k]) for k in records if k[0] == task and k[1] == m)) for m in labels]
    rows = [(m, runs) for m, runs in rows if any(r.best_body is not None for _, r in runs)]
    if not rows:
        return False
    n_cols = max(len(runs) for _, runs in rows)
    plt = _plt()
    fig, axes = plt.subplots(len(rows), n_cols, figsize=(1.5 * n_cols + 0.9, 1.7 * len(rows)), squeeze=False)
    for i, (m, runs) in enumerate(rows):
        for j in range(n_cols):
            ax = axes[i][j]
            ax.set_xticks([])
            ax.set_yticks([])
            for side in ax.spines.values():
                side.set_visible(False)
            if j < len(runs) and runs[j][1].best_body is not None:
                seed, r = runs[j]
                ax.imshow(body_image(r.best_body, 16))
                ax.set_title(f'seed {seed}: {r.best:.2f}', fontsize=7)
            if j == 0:
                ax.set_ylabel(_title(m), fontsize=8)
    fig.suptitle(f'{task}: final best body of each run', fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def plot_sweep_pm(rows, path) -> None:
    """rows: {task: ([(p_m, mean, std)], adaptive (mean, std) or None)}."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for i, (task, (points, adaptive)) in enumerate(rows.items()):
        p, mean, std = (np.array(v) for v in zip(*points))
        ax.errorbar(p, mean, yerr=std, marker='o', capsize=3, color=f'C{i}', label=f'{task}: fixed p_m')
        if adaptive is not None:
            ax.axhline(adaptive[0], color=f'C{i}', linestyle='--', alpha=0.7, label=f'{task}: adaptive PGDE')
    ax.set_xlabel('fixed mutation ratio p_m')
    ax.set_ylabel('best fitness (mean, std over seeds)')
    ax.set_title('Fig. 3: fixed p_m vs the adaptive ratio')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_grid(task, epsilons, etas, grid, path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(1.0 * len(etas) + 2.5, 0.8 * len(epsilons) + 2))
    im = ax.imshow(grid, cmap='viridis', origin='lower', aspect='auto')
    ax.set_xticks(range(len(etas)), [f'{e:g}' for e in etas])
    ax.set_yticks(range(len(epsilons)), [f'{e:g}' for e in epsilons])
    ax.set_xlabel('eta (update step)')
    ax.set_ylabel('epsilon (stagnation threshold)')
    for i in range(len(epsilons)):
        for j in range(len(etas)):
            if math.isfinite(grid[i, j]):
                ax.text(j, i, f'{grid[i, j]:.2f}', ha='center', va='center', color='w', fontsize=8)
    fig.colorbar(im, ax=ax, label='mean best fitness')
    ax.set_title(f'Fig. 4: {task}')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# How the bench was made.

def _git_commit() -> str:
    """HEAD of the checkout this module runs from (when the report is written), and which of its
    tracked source files under pgde_ws/src differ from HEAD.  The module usually runs from
    pgde_ws/install, which git ignores, so the source tree is named from the checkout's top."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(['git', '-C', str(here), 'rev-parse', 'HEAD'], capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(here), 'status', '--porcelain', '--untracked-files=no',
                                '--', ':/pgde_ws/src'], capture_output=True, text=True, timeout=10).stdout.split('\n')
    except (OSError, subprocess.SubprocessError):
        head = ''
    if not head:
        return 'unknown (not run from a git checkout)'
    changed = [line[3:] for line in dirty if line.strip()]
    return head + (f' with uncommitted changes in {", ".join(changed)}' if changed else '')


def _machine() -> str:
    return (f'{platform.system()} {platform.machine()}, {os.cpu_count()} CPU(s) ({cpu_model()}), '
            f'Python {platform.python_version()}')


def _generator_text(settings) -> str:
    if not settings:
        return 'the defaults of pgde_generator.generator.GuidanceConfig'
    return ', '.join(f'{k}={v}' for k, v in settings.items()) + ' (the rest GuidanceConfig\'s defaults)'


def _simulator_text(records) -> str:
    """The simulator(s) the finished runs were evaluated by.  Methods are compared within a task, so each task's
    runs must share one: tasks of different simulators are named task by task, two within a task said loudly."""
    counts = {}
    for (task, _, _), rec in records.items():
        per_task = counts.setdefault(task, {})
        name = rec.simulator or 'not recorded'
        per_task[name] = per_task.get(name, 0) + 1
    names = {name for per_task in counts.values() for name in per_task}
    if len(names) <= 1:
        return next(iter(names), 'no finished run')
    mixed = [task for task, per_task in counts.items() if len(per_task) > 1]
    text = '; '.join(f'{task}: ' + ', '.join(f'{n} runs by {name}' for name, n in sorted(per_task.items()))
                     for task, per_task in sorted(counts.items()))
    if mixed:
        return f'MIXED within {", ".join(sorted(mixed))}, these runs do not compare: {text}'
    return f'one per task (each table compares runs of one simulator): {text}'


def _prior_text(weights) -> str:
    """Which generator prior the diffusion runs used: path, sha256 prefix, and its recipe's steps."""
    import hashlib
    try:
        if weights is None:
            from pgde_generator.prior import WEIGHTS_NAME, shipped_weights_dir
            weights = shipped_weights_dir() / WEIGHTS_NAME
        path = Path(weights)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:12]
    except (ImportError, OSError):
        return f'{weights} (not readable now)'
    text = f'{path} (sha256 {digest}'
    recipe = path.with_suffix('.json')
    try:
        training = json.loads(recipe.read_text()).get('training', {})
        text += f', pretrained {training.get("steps")} steps, final loss {training.get("final_loss", math.nan):.4f}'
    except (OSError, ValueError, AttributeError, TypeError):
        pass
    return text + ')'


def _fmt_duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}'


# ---------------------------------------------------------------------------------------------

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

    best = {t: {m: _values(records, t, m) for m in labels if _values(records, t, m)} for t in order}
    best = {t: v for t, v in best.items() if v}
    (report_dir / 'summary.json').write_text(json.dumps(best, indent=1) + '\n')
    files.append('summary.json')

    evaluator = preset.get('evaluator', {})
    run_wall = sum(r.wall_s for r in records.values())
    md = ['# Bench results', '',
          f'- command: `{command}`',
          f'- preset: `{preset.get("source", "")}`',
          f'- commit: {_git_commit()}',
          f'- machine: {_machine()}; {workers} worker(s)',
          f'- evaluator: {evaluator.get("mode")} mode, {evaluator.get("steps")} env steps per evaluation',
          f'- generator prior: {_prior_text(weights)}',
          f'- generator settings: {_generator_text(preset.get("generator"))}',
          f'- simulator (pgde_evaluator fingerprint): {_simulator_text(records)}',
          f'- wall time of this invocation: {_fmt_duration(wall_s) if math.isfinite(wall_s) else "(report only)"}; '
          f'sum of the runs\' own wall times: {_fmt_duration(run_wall)}',
          f'- finished runs: {len(records)} of {len(specs)}',
          '', 'Best fitness = best of the final population. mean(std) over seeds, std with ddof=1; '
              'bold = best mean of the row; "n=k" marks a cell with fewer seeds than the row\'s others.', '',
          STATISTICS_NOTE, '']

    table_groups = {}
    for group, table, name, plot_prefix in (('comparison', 'Table I', 'comparison', 'curves_'),
                                            ('ablation', 'Table II', 'ablation', 'curves_ablation_')):
        tasks, methods = _group_cells(preset, group, specs)
        if not (tasks and methods):
            continue
        table_groups[group] = (tasks, methods)
        for metric in METRICS:
            md += [comparison_table(records, tasks, methods, f'## {table}: {name} (mean(std) of the {METRICS[metric]})',
                                    metric), '']
            check = ordering_check(records, tasks, metric) if group == 'comparison' else ''
            if check.count('\n') > 1:  # a row for at least one task with two neighbours of the chain
                md += [f'### Ordering check on the {METRICS[metric]}: PGDE >= CDMEO >= GA >= Random', '',
                       ORDERING_NOTE, '', check, '']
            md += [f'### {table}, {METRICS[metric]}: per seed, with a bootstrap interval of the mean', '',
                   statistics_table(records, tasks, methods, metric), '']
        for task in tasks:
            if plot_curves(records, task, methods, report_dir / f'{plot_prefix}{task}.png'):
                files.append(f'{plot_prefix}{task}.png')
    (report_dir / 'statistics.json').write_text(json.dumps(_finite_or_none(statistics_json(records, table_groups)),
                                                           indent=1) + '\n')
    files.append('statistics.json')
    for task in order:
        task_labels = [lab for lab in labels if any(k[0] == task and k[1] == lab for k in records)]
        if plot_pm(records, task, task_labels, report_dir / f'pm_{task}.png'):
            files.append(f'pm_{task}.png')
        if plot_bodies(records, task, task_labels, report_dir / f'bodies_{task}.png'):
            files.append(f'bodies_{task}.png')

    sweep = groups['sweep_pm']
    if sweep:
        rows, table = {}, ['## Fig. 3 data: fixed p_m (mean(std) of best fitness)', '',
                           '| Task | p_m | mean(std) | n |', '|---|---:|---:|---:|']
        for task in dict.fromkeys(s.task for s in sweep):
            points = []
            for label, p_m in sorted(dict.fromkeys((s.label, setting(s, 'p_m0')) for s in sweep if s.task == task),
                                     key=lambda cell: cell[1]):
                v = _values(records, task, label)
                if v:
                    points.append((p_m,) + mean_std(v))
                    table.append(f'| {task} | {p_m:g} | {points[-1][1]:.2f}({points[-1][2]:.2f}) | {len(v)} |')
            adaptive = _values(records, task, 'pgde')
            if adaptive:
                table.append(f'| {task} | adaptive (PGDE) | {mean_std(adaptive)[0]:.2f}({mean_std(adaptive)[1]:.2f})'
                             f' | {len(adaptive)} |')
            if points:
                rows[task] = (sorted(points), mean_std(adaptive) if adaptive else None)
        if rows:
            plot_sweep_pm(rows, report_dir / 'sweep_pm.png')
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
                v = _values(records, task, label)
                if v:
                    grid[epsilons.index(e), etas.index(h)] = np.mean(v)
            md += [f'## Fig. 4 data: {task}, mean best fitness (rows epsilon, columns eta)', '',
                   '| epsilon \\ eta | ' + ' | '.join(f'{h:g}' for h in etas) + ' |',
                   '|---|' + '---:|' * len(etas)]
            md += [f'| {e:g} | ' + ' | '.join('-' if not math.isfinite(x) else f'{x:.2f}' for x in row) + ' |'
                   for e, row in zip(epsilons, grid)]
            md.append('')
            if np.isfinite(grid).any():
                plot_grid(task, epsilons, etas, grid, report_dir / f'sweep_eps_eta_{task}.png')
                files.append(f'sweep_eps_eta_{task}.png')

    md += ['## Search diagnostics (summed over seeds)', '',
           '"final best made by": the operator that made each run\'s final best body; "new-best offspring": '
           'offspring (after the initial population) that raised the run\'s best-so-far fitness, by operator; '
           '"N_d a generation": the diffusion offspring a generation asked for (the ratio\'s allocation, eq. 12), '
           'mean over generations 1 onwards and over seeds; '
           'confidence (eq. 6) and regressor loss (eq. 4): the generator\'s reports, mean over generations.', '',
           diagnostics_table(records, order, labels), '']
    md += ['## Per seed (best fitness of each run)', '',
           'The "(initial population)" row is the best of the initial random bodies, which every method of a '
           'seed shares (generation 0): what a method adds is its value minus this one.', '',
           seeds_table(records, order, labels), '']
    (report_dir / 'tables.md').write_text('\n'.join(md))
    files.insert(0, 'tables.md')
    return {'best': best, 'files': files}
