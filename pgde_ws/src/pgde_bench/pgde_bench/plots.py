"""The report's plots (matplotlib, Agg): best-so-far curves, p_m per generation, the final best bodies,
and the two sweeps (Fig. 3 and 4)."""

from __future__ import annotations

import math
import os

import numpy as np

from pgde_evolver.config import METHODS

from .records import title

# Vertical offset between the seeds' p_m lines (p_m moves in steps of eta = 0.1).
PM_PLOT_OFFSET = 0.01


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
        line, = ax.plot(x, mean, label=f'{title(m)} (n={len(curves)})')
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
                    marker='o', markersize=3, label=title(m) if j == 0 else None)
            drawn = True
    ax.set_xlabel('generation')
    ax.set_ylabel('p_m (mutation share)')
    ax.set_ylim(0, 1)
    ax.set_title(f'{task}: p_m per generation (eq. 11), one line per seed,\n'
                 f'seeds offset by {PM_PLOT_OFFSET} so that equal trajectories stay visible', fontsize=9)
    return _save_lines(plt, fig, ax, drawn, path)


def plot_bodies(records, task, labels, path) -> bool:
    """Each run's final best body, a row per method and a column per seed, titled with its fitness."""
    from pgde_evolver.pictures import body_image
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
                ax.set_ylabel(title(m), fontsize=8)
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

