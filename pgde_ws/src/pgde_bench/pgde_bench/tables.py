"""The report's tables (markdown) and statistics.json: Table I and II, their statistics, the ordering check,
the search diagnostics and the per-seed values, all from RunRecords (records.collect)."""

from __future__ import annotations

import dataclasses
import math
from typing import Dict

import numpy as np

from . import stats
from .records import cell_values, title
from .stats import mean_std

# The ordering the issue asks about: each method at least as good as the next (mean best fitness).
# CPPN-NEAT is in Table I but not in the chain (the paper ranks it neither above nor below GA/CDMEO).
ORDER = ('pgde', 'cdmeo', 'ga', 'random')
# What a run is measured by: the final best fitness, and the sample efficiency of the search.
METRICS = {'best': 'final best fitness', 'auc': 'area under the best-so-far curve / budget'}


def comparison_table(records, tasks, labels, caption: str, metric='best') -> str:
    """Markdown table: rows tasks, columns methods, mean(std) of the metric, best mean in bold."""
    lines = [caption, '', '| Task | ' + ' | '.join(title(m) for m in labels) + ' |',
             '|---|' + '---:|' * len(labels)]
    for task in tasks:
        mean_stds = {m: mean_std(cell_values(records, task, m, metric)) for m in labels
                     if cell_values(records, task, m, metric)}
        top = max((s[0] for s in mean_stds.values()), default=None)
        cells = []
        for m in labels:
            if m not in mean_stds:
                cells.append('-')
                continue
            mean, std = mean_stds[m]
            n = len(cell_values(records, task, m, metric))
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
            lines.append(f'| {task} | {title(m)} | ' + ' | '.join(cells) + f' | {evals} | {wall:.0f} |')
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

            lines.append(f'| {task} | {title(m)} | ' + ', '.join(f'{o} {n}' for o, n in sorted(origins.items()))
                         + ' | ' + (', '.join(f'{o} {n}' for o, n in sorted(gains.items())) or 'none')
                         + f' | {mean([r.n_d for r in recs], 1)}'
                         + f' | {mean([r.confidence for r in recs], 3)} | {mean([r.regressor_loss for r in recs], 4)}'
                         + f' | {sum(r.generator_failures for r in recs)} |')
    return '\n'.join(lines)


def summaries(records, tasks, labels, metric) -> Dict[str, Dict[str, stats.Summary]]:
    """{task: {method: Summary over its seeds}} of one metric, for the cells that have runs."""
    return {task: {m: stats.Summary.of(cell_values(records, task, m, metric))
                   for m in labels if cell_values(records, task, m, metric)} for task in tasks}


def _fmt_interval(s: stats.Summary) -> str:
    return '-' if not math.isfinite(s.low) else f'[{s.low:.2f}, {s.high:.2f}]'


def statistics_table(records, tasks, labels, metric) -> str:
    """Per task and method: the metric per seed, mean(std) and the bootstrap interval of the mean."""
    lines = ['| Task | Method | n | per seed (seeds ascending) | mean(std) '
             f'| bootstrap {stats.CONFIDENCE:.0%} interval of the mean |', '|---|---|---:|---|---:|---:|']
    for task, cells in summaries(records, tasks, labels, metric).items():
        for m, s in cells.items():
            lines.append(f'| {task} | {title(m)} | {len(s.values)} | ' + ', '.join(f'{v:.3f}' for v in s.values)
                         + f' | {s.mean:.2f}({s.std:.2f}) | {_fmt_interval(s)} |')
    return '\n'.join(lines)


def _link(a: str, b: str) -> str:
    return f'{a}>={b}'


def orderings(records, tasks, metric) -> Dict[str, Dict[str, stats.Comparison]]:
    """{task: {'pgde>=cdmeo': Comparison, ...}}: each link of ORDER whose two methods ran on the task."""
    result = {}
    for task in tasks:
        values = {m: cell_values(records, task, m, metric) for m in ORDER}
        links = {_link(a, b): stats.compare(values[a], values[b])
                 for a, b in zip(ORDER, ORDER[1:]) if values[a] and values[b]}
        if links:
            result[task] = links
    return result


def orderings_over_tasks(records, tasks, metric) -> Dict[str, stats.PooledComparison]:
    """{'pgde>=cdmeo': PooledComparison, ...}: each link of ORDER whose two methods ran on two or more of
    ``tasks``, tested over those tasks together (stats.compare_over_tasks).  A link with more seeds
    than the exact test enumerates (over 10 a side) is left out."""
    result = {}
    for a, b in zip(ORDER, ORDER[1:]):
        pairs = [(va, vb) for va, vb in ((cell_values(records, task, a, metric), cell_values(records, task, b, metric))
                                         for task in tasks) if len(va) >= 2 and len(vb) >= 2]
        if len(pairs) >= 2 and stats.can_stratify(pairs):
            result[_link(a, b)] = stats.compare_over_tasks(pairs)
    return result


def _chain_verdict(links: Dict[str, stats.Comparison]) -> str:
    """The whole chain holds when every link holds; holds, not significant when every mean is in order."""
    if len(links) < len(ORDER) - 1:
        return '-'  # a method of the chain did not run
    verdicts = {c.verdict for c in links.values()}
    for verdict in (stats.DOES_NOT_HOLD, stats.HOLDS_NOT_SIGNIFICANT):
        if verdict in verdicts:
            return verdict
    return stats.HOLDS


def _fmt_comparison(c: stats.Comparison) -> str:
    p = f'p={c.p_value:.3f}' if math.isfinite(c.p_value) else 'no test: one seed'
    return f'{c.verdict} ({c.difference:+.2f}, {p})'


def _fmt_pooled(c: stats.PooledComparison) -> str:
    return f'{c.verdict} ({c.tasks_ahead} of {c.tasks} tasks ahead, p={c.p_value:.3f})'


def ordering_check(records, tasks, metric='best') -> str:
    """Per task: does mean(pgde) >= mean(cdmeo) >= mean(ga) >= mean(random) hold, and is each link significant?
    Then, where a link ran on two or more tasks, the same link over those tasks together."""
    lines = ['| Task | ' + ' | '.join(f'{title(a)} >= {title(b)}' for a, b in zip(ORDER, ORDER[1:]))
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
    return {'settings': {'bootstrap': 'percentile', 'resamples': stats.BOOTSTRAP_RESAMPLES,
                         'seed': stats.BOOTSTRAP_SEED, 'confidence': stats.CONFIDENCE,
                         'test': 'one-sided Mann-Whitney U, exact', 'significance': stats.SIGNIFICANCE,
                         'test_over_tasks': 'one-sided, stratified by task: the sum of U, exact',
                         'metrics': METRICS},
            'tasks': tasks,
            'ordering': {metric: {task: {link: dataclasses.asdict(c) for link, c in links.items()}
                                  for task, links in orderings(records, comparison_tasks, metric).items()}
                         for metric in METRICS},
            'ordering_over_tasks': {metric: {link: dataclasses.asdict(c) for link, c in
                                             orderings_over_tasks(records, comparison_tasks, metric).items()}
                                    for metric in METRICS}}



STATISTICS_NOTE = (
    f'Statistics (pgde_bench/stats.py, scipy.stats): the bootstrap interval is the percentile '
    f'{stats.CONFIDENCE:.0%} interval of the mean over seeds from {stats.BOOTSTRAP_RESAMPLES} '
    f'resamples (generator seed {stats.BOOTSTRAP_SEED}); with few seeds it is narrower than the true '
    'uncertainty. The area under the best-so-far curve is the mean, over the budget\'s evaluations, of the '
    'best fitness found so far (the area under that step curve divided by the budget, in fitness units): '
    'it rewards finding good bodies early, not only finding them.')
ORDERING_NOTE = (
    'Each link: "holds" = the mean of the left method is at least the right one\'s and a one-sided '
    'Mann-Whitney U test (exact, ties included; H1: the left method\'s runs tend to be larger) gives p < '
    f'{stats.SIGNIFICANCE}; "holds, not significant" = the means are in that order but p >= '
    f'{stats.SIGNIFICANCE}; "does not hold" = the left mean is smaller. In brackets: the difference of the '
    'means and p. With n seeds on each side the smallest possible p is 1/C(2n, n): 1/252 = 0.004 for 5 vs 5, '
    '1/20 = 0.05 for 3 vs 3 (so 3 seeds can never be significant). The whole chain: "holds" when every link '
    'holds, "holds, not significant" when every mean is in order, else "does not hold"; "-" where a method '
    'did not run. No correction for the three tests per task. "all tasks, stratified": each link over every '
    'task it ran on, as one test stratified by task (the sum over tasks of U, against its exact distribution '
    'when the runs are split at random within each task; fitness scales of different tasks do not mix); '
    '"holds" there = the left method\'s runs are the larger ones more often than not over those tasks and '
    f'p < {stats.SIGNIFICANCE}; in brackets the tasks where the left mean is at least the right one.')

