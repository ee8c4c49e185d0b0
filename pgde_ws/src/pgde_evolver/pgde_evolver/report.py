"""`ros2 run pgde_evolver report <bag> --out DIR`: pictures of a recorded run (matplotlib, Agg).

Writes to DIR:
    fitness.png     best and mean population fitness vs evaluations used
    ratio.png       p_m per generation and the N_m / N_d split (eq. 11-12)
    population.png  the final population's bodies in EvoGym's colours, with their fitness
    best.gif        the best body moving with a controller fitted for it (needs pgde_evaluator;
                    skipped with a note otherwise, or with --gif-mode none)
    summary.txt     the per-generation table

A truncated or corrupt bag is reported and drawn from its complete generations (exit 3).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from .pictures import body_image
from .replay import EXIT_DAMAGED, EXIT_UNUSABLE


def plot_fitness(summaries, path):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    x = [s.evaluations_used for s in summaries]
    ax.plot(x, [s.best_fitness for s in summaries], 'o-', label='best b(g)')
    ax.plot(x, [s.mean_fitness for s in summaries], 's--', label='population mean')
    ax.set_xlabel('evaluations used')
    ax.set_ylabel('fitness')
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_ratio(summaries, path):
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    g = [s.index for s in summaries]
    p_m = [s.p_m for s in summaries]
    ax1.step(g, p_m, where='mid', marker='o')
    if all(np.isnan(p_m)):  # a method without a ratio (random search, CPPN-NEAT) records p_m as NaN
        ax1.text(0.5, 0.5, 'no ratio (p_m none)', transform=ax1.transAxes, ha='center', va='center')
    ax1.set_ylabel('p_m')
    ax1.set_ylim(-0.05, 1.05)
    ax1.grid(alpha=0.3)
    n_m, n_d = np.array([s.n_m for s in summaries]), np.array([s.n_d for s in summaries])
    ax2.bar(g, n_m, label='N_m (mutation)', color='tab:orange')
    ax2.bar(g, n_d, bottom=n_m, label='N_d (diffusion)', color='tab:blue')
    ax2.set_xlabel('generation')
    ax2.set_ylabel('offspring')
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_population(summary, path):
    import matplotlib.pyplot as plt
    members = list(zip(summary.population, summary.population_fitness))
    cols = min(5, max(1, len(members)))
    rows = max(1, -(-len(members) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.0 * cols, 2.6 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis('off')
    for ax, (cand, fit) in zip(axes.flat, members):
        ax.imshow(body_image(cand.body))
        ax.set_title(f'{fit:.3f}\n{cand.origin}', fontsize=8)
    fig.suptitle(f'generation {summary.index}: final population')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def save_best_gif(body, task: str, mode: str, seed: int, path) -> str:
    """Fit a controller for ``body`` with pgde_evaluator (``mode``) and write its episode as a GIF."""
    import gymnasium

    from pgde_evaluator import tasks  # noqa: F401  (registers the pgde/* envs)
    from pgde_evaluator.evaluation import evaluate_body
    from pgde_evaluator.render import save_episode_gif
    outcome = evaluate_body(body, task=task, mode=mode, seed=seed)
    env = gymnasium.make(task, body=body, render_mode='rgb_array')
    try:
        outcome.controller.reset()
        ret = save_episode_gif(env, path, policy=outcome.controller, seed=seed)
    finally:
        env.close()
    return f'best.gif: {mode} controller, fitted fitness {outcome.fitness:.3f}, episode return {ret:.3f}'


def _parser():
    p = argparse.ArgumentParser(prog='report', description=__doc__.split('\n')[0])
    p.add_argument('bag', help="the run's .mcap file")
    p.add_argument('--out', required=True, help='directory for the pictures')
    p.add_argument('--gif-mode', default='open_loop', choices=('open_loop', 'ppo', 'none'),
                   help='controller fitted for best.gif: open_loop (a few seconds, default), ppo (the '
                        "paper's evaluation, minutes), none (no GIF)")
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    os.environ.setdefault('MPLBACKEND', 'Agg')
    import matplotlib
    matplotlib.use('Agg')
    from .bag import BagError, read_run, summary_table
    try:
        contents = read_run(args.bag)
    except BagError as exc:
        print(f'report: {exc}', file=sys.stderr)
        return EXIT_UNUSABLE
    if contents.error:
        print(f'report: {contents.error}\nreport: drawing its {len(contents.summaries)} complete generation(s)',
              file=sys.stderr)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summaries = contents.summaries
    (out / 'summary.txt').write_text(summary_table(contents) + '\n')
    written = ['summary.txt']
    if summaries:
        plot_fitness(summaries, out / 'fitness.png')
        plot_ratio(summaries, out / 'ratio.png')
        written += ['fitness.png', 'ratio.png']
        if summaries[-1].population:
            plot_population(summaries[-1], out / 'population.png')
            written.append('population.png')
    best = summaries[-1].best if summaries else None
    if args.gif_mode == 'none' or best is None:
        print('report: no GIF (' + ('--gif-mode none' if best is not None else 'no best body') + ')')
    else:
        try:
            # Refit with the seed of the best body's recorded evaluation: with the evaluator mode
            # of the run, the GIF shows the controller that earned the recorded fitness.
            recorded = next((r for r in contents.evaluations if r.ok and r.candidate.id == best.id), None)
            seed = recorded.candidate.seed if recorded else int(contents.parameters.get('seed', 0))
            print('report: ' + save_best_gif(best.body, str(contents.parameters.get('task')), args.gif_mode,
                                             seed, out / 'best.gif')
                  + (f' (recorded fitness {recorded.fitness:.3f})' if recorded else ''))
            written.append('best.gif')
        except ImportError as exc:
            print(f'report: no GIF: pgde_evaluator is not available ({exc})')
        except Exception as exc:  # a GIF is a nicety: the report stands without it
            print(f'report: no GIF: {type(exc).__name__}: {exc}')
    print(f'report: wrote {", ".join(written)} to {out}')
    return EXIT_DAMAGED if contents.error else 0


if __name__ == '__main__':
    sys.exit(main())
