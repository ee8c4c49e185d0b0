"""Evaluate one body without ROS, print its fitness and the time it took.

    python -m pgde_evaluator.evaluate --task pgde/Walker-v0 --body body.json [--steps N] [--gif out.gif]

``--body`` is a robot file in EvoGym's JSON format (or ``{"structure": [[...]]}``),
or the name ``speed_bot``.  ``--gif`` writes one episode of the fitted controller.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium
import numpy as np

from pgde_core import SPEED_BOT, load_body_json, render_ascii

from .evaluation import DEFAULT_MODE, DEFAULT_STEPS, DEFAULT_TASK, EVALUATION_MODES, evaluate_body


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='python -m pgde_evaluator.evaluate', description=__doc__.split('\n')[0])
    ap.add_argument('--body', required=True, help="robot JSON file (EvoGym format) or 'speed_bot'")
    ap.add_argument('--task', default=DEFAULT_TASK, help=f'task id (default {DEFAULT_TASK})')
    ap.add_argument('--mode', default=DEFAULT_MODE, choices=EVALUATION_MODES,
                    help=f'evaluation mode (default {DEFAULT_MODE}; open_loop is the cheap one)')
    ap.add_argument('--steps', type=int, default=None, help=f'budget in env steps (default per mode: {DEFAULT_STEPS})')
    ap.add_argument('--seed', type=int, default=0, help='evaluation seed (default 0)')
    ap.add_argument('--gif', default=None, help='write one episode of the fitted controller to this GIF')
    ap.add_argument('--quiet', action='store_true', help='no progress lines')
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        body = np.array(SPEED_BOT, dtype=np.uint8) if args.body == 'speed_bot' else load_body_json(args.body)
    except (OSError, ValueError) as exc:
        print(f'evaluate: cannot read body {args.body}: {exc}', file=sys.stderr)
        return 2
    print(render_ascii(body))

    def progress(done, total, mean_return):
        if not args.quiet:
            print(f'  {done:>9d}/{total} steps  mean return {mean_return:.4f}', flush=True)

    try:
        out = evaluate_body(body, args.task, args.mode, args.steps, args.seed, progress=progress)
    except ValueError as exc:  # InvalidBodyError, unknown task or mode, bad budget
        print(f'evaluate: {exc}', file=sys.stderr)
        return 2
    print(f'fitness {out.fitness:.4f}  ({args.mode}, {args.task}, seed {args.seed})')
    print(f'time {out.wall_time_s:.1f} s  (simulation {out.sim_time_s:.1f} s, learning {out.learn_time_s:.1f} s, '
          f'{out.env_steps} env steps)')
    if args.gif:
        from .render import save_episode_gif
        env = gymnasium.make(args.task, body=body, render_mode='rgb_array')
        out.controller.reset()
        ret = save_episode_gif(env, args.gif, policy=out.controller, seed=args.seed)
        print(f'wrote {args.gif} (episode return {ret:.4f})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
