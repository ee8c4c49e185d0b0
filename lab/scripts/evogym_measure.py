#!/usr/bin/env python3
"""What does EvoGym itself do on bodies and gaits beyond the shipped reference?  Measured in EvoGym.

Runs in its own interpreter with EvoGym installed, never in the project's venv (EvoGym 2.0's wheels
exist for CPython 3.7-3.10 only):

    python3.10 -m venv /tmp/evogym-venv && /tmp/evogym-venv/bin/pip install evogym==2.0.0
    /tmp/evogym-venv/bin/pip install pymunk==7.4.0 'numba<0.62' numpy==1.26.4   # for ``fit`` only (below)
    /tmp/evogym-venv/bin/python lab/scripts/evogym_measure.py episodes Walker-v0 --bodies 60 --seed 1001 --out dev.json
    /tmp/evogym-venv/bin/python lab/scripts/evogym_measure.py free-turn

``episodes``: new bodies from EvoGym's ``sample_robot`` (seeded; not the reference's, which were drawn
with seed 7) x the reference's six gaits, with the reference's protocol (``reset(seed=0)``, up to 500
env steps, the robot's mean point every 25 steps, in voxels).  The output file is read by
``python -m pgde_bench.bench_fidelity --extra FILE``: a second, independent check of a model
that was chosen on the reference's calibration part.

``perturbed``: the reference's own bodies of one task under its gaits with a changed amplitude (default
0.48 for 0.5) or period: EvoGym against itself, the ceiling of what another simulator can agree on
(``python lab/scripts/fidelity_ceiling.py`` reads the files).

``gait-search``: speed_bot and sampled bodies under the same random open-loop gaits that our ``open_loop``
mode draws from (pgde_evaluator.open_loop.PeriodicGait's formula, four numbers in the unit cube), whole
episodes from ``reset(seed=0)``: each gait's return, x displacement and the furthest x its robot's mean point
reached, in voxels.  Whether any such gait passes a task's first obstacle in EvoGym; ``python
lab/scripts/open_loop_ceiling.py FILE`` replays the file's bodies and gaits in ours beside it.  ``--period-range LO HI``
draws only gaits of periods LO-HI env steps (the short ones that the evaluator's fits end at).

``gaits``: the bodies of a file, each under its own list of those gaits (whole episodes from ``reset(seed=0)``):
``python lab/scripts/evolved_in_evogym.py`` writes the file from a bench's bags (each run's final best body, the gait
our evaluator fitted to it, and random gaits) and compares the two simulators on the bodies evolution chose.

``fit``: the same file's bodies under our own open-loop evaluator (pgde_evaluator.open_loop, from the project's
sources) run on EvoGym's env: the fitness EvoGym would have given each run's final best body.

``speed``: EvoGym's env steps per second on speed_bot under random actions, timed as bench_sim times ours: the
baseline of the simulator's speed target (at least 10x EvoGym), measured in the same sitting.

``free-turn``: bodies floating in empty space under a column wave, and the angle they have turned
after 25, 50 and 100 steps -- what sim.py's travel limits were checked against (docs/simulator.md).

This script only drives EvoGym through its public Python API (``fit`` with the project's own fitter);
nothing of EvoGym is in the project.
"""

import argparse
import json
import random
import sys
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).resolve().parents[2] / 'pgde_ws/src/pgde_bench/pgde_bench/data/evogym_reference.json'
STEPS, SAMPLE_EVERY = 500, 25
FREE_BODIES = [([[0, 1], [3, 3]], 1.1, 0.5), ([[0, 1], [3, 3]], 1.0, 0.2), ([[0, 2], [3, 3]], 1.1, 0.5),
               ([[0, 2], [3, 3]], 1.0, 0.2), ([[2, 2], [3, 3]], 1.1, 0.5), ([[3, 3], [3, 3]], 1.1, 0.5)]


def gait_action(gait, rows, cols, t, amplitude=0.5, period_scale=1.0):
    """The reference's gait formula (docs/simulator.md, "EvoGym's reference data"); ``amplitude`` and
    ``period_scale`` perturb it (the reference's own: 0.5 and 1)."""
    if gait['period'] is None:
        return np.ones(len(rows))
    phase = {'col': 2 * np.pi * cols / 5, 'row': 2 * np.pi * rows / 5, 'zero': 0 * cols}[gait['phase_mode']]
    return 1.1 + amplitude * np.sin(2 * np.pi * t / (gait['period'] * period_scale) + phase)


def episode(task, body, action_at, max_steps=STEPS):
    """One episode from ``reset(seed=0)`` under ``action_at(t)``, up to ``max_steps`` env steps (None: until
    the env ends it): the return, the robot's mean point every SAMPLE_EVERY steps and at the end, and the
    largest x it reached, in voxels."""
    import gymnasium as gym
    import evogym.envs  # noqa: F401  (registers the tasks)
    env = gym.make(task, body=body)
    env.reset(seed=0)
    sim = env.unwrapped.sim

    def com():
        return sim.object_pos_at_time(sim.get_time(), 'robot').mean(1).tolist()   # voxels
    out = {'com': [com()], 'return': 0.0, 'x_max': -np.inf}
    steps, terminated = 0, False
    while max_steps is None or steps < max_steps:
        _, reward, terminated, truncated, _ = env.step(action_at(steps))
        out['return'] += float(reward)
        steps += 1
        position = com()
        out['x_max'] = max(out['x_max'], position[0])
        if steps % SAMPLE_EVERY == 0:
            out['com'].append(position)
        if terminated or truncated:
            break
    out.update(com_end=com(), ended_at=steps, terminated=bool(terminated and steps < STEPS))
    env.close()
    return out


def reference_episode(task, body, gait, amplitude=0.5, period_scale=1.0):
    """The reference's protocol: 500 steps at most, the fields its file has."""
    rows, cols = np.nonzero(np.isin(body, (3, 4)))
    out = episode(task, body, lambda t: gait_action(gait, rows, cols, t, amplitude, period_scale))
    return {key: out[key] for key in ('com', 'return', 'com_end', 'ended_at', 'terminated')}


def episodes(args):
    from evogym import sample_robot
    gaits = json.loads(REFERENCE.read_text())['gaits']
    random.seed(args.seed)
    np.random.seed(args.seed)
    bodies = [sample_robot((5, 5))[0].astype(int) for _ in range(args.bodies)]
    results = []
    for n, body in enumerate(bodies, 1):
        results.append([reference_episode(args.task, body, g) for g in gaits])
        Path(args.out).write_text(json.dumps({
            'task': args.task, 'sampler_seed': args.seed, 'gaits': [g['name'] for g in gaits],
            'protocol': 'gym.make(task, body=body); reset(seed=0); up to 500 steps; com in voxels every 25 steps',
            'bodies': [b.tolist() for b in bodies[:n]], 'results': results}))
        print(f'{args.task}: body {n}/{len(bodies)}', flush=True)


def perturbed(args):
    """The reference's own bodies of a task under its gaits changed a little: how far EvoGym's outcomes
    move under a perturbation that should not matter is the most any other simulator can agree with it."""
    ref = json.loads(REFERENCE.read_text())
    n_bodies = ref['tasks'][args.task]['n_bodies']
    indices = args.indices or list(range(n_bodies))
    if not all(0 <= i < n_bodies for i in indices):
        sys.exit(f'{args.task} has the reference bodies 0-{n_bodies - 1} only')
    results = []
    for n, i in enumerate(indices, 1):
        results.append([reference_episode(args.task, np.array(ref['bodies'][i]), g, args.amplitude, args.period_scale)
                        for g in ref['gaits']])
        Path(args.out).write_text(json.dumps({
            'task': args.task, 'gaits': [g['name'] for g in ref['gaits']], 'reference_indices': indices[:n],
            'amplitude': args.amplitude, 'period_scale': args.period_scale,
            'protocol': 'the reference\'s bodies and protocol; '
                        'gait 1.1 + amplitude sin(2 pi t / (period x period_scale) + phase)',
            'results': results}))
        print(f'{args.task}: body {n}/{len(indices)}', flush=True)


SPEED_BOT = [[0, 0, 0, 0, 0], [2, 3, 3, 3, 1], [1, 3, 3, 3, 1], [3, 1, 0, 1, 3], [3, 0, 0, 0, 3]]


def periodic_gait_action(body, z, t):
    """pgde_evaluator.open_loop.PeriodicGait's action at env step t (its constants: the action box's middle
    1.1 and half-width 0.5, periods 6-120 steps log-uniform); open_loop_ceiling.py checks that they agree."""
    rows, cols = np.nonzero(np.isin(body, (3, 4)))
    vertical = body[rows, cols] == 4
    period = 6.0 * (120.0 / 6.0) ** z[0]
    phase = 2 * np.pi * (z[1] - 0.5) * cols + 2 * np.pi * (z[2] - 0.5) * rows + 2 * np.pi * z[3] * vertical
    return 1.1 + 0.5 * np.sin(2 * np.pi * t / period + phase)


def gait_returns(task, body, gaits):
    """Whole episodes of ``body`` under each gait (PeriodicGait's four numbers): return, furthest x, x
    displacement of the robot's mean point (voxels), steps."""
    runs = [episode(task, body, lambda t, z=z: periodic_gait_action(body, z, t), max_steps=None) for z in gaits]
    return [{'return': r['return'], 'x_max': r['x_max'], 'dx': r['com_end'][0] - r['com'][0][0], 'steps': r['ended_at']}
            for r in runs]


def random_gaits(rng, n, period_range=(6.0, 120.0)):
    """n of PeriodicGait's four numbers, uniform in the unit cube but for the period's number, uniform over the
    part that gives periods in ``period_range`` (env steps; the default, the whole family, leaves it uniform)."""
    z = rng.random((n, 4))
    lo, hi = (np.log(p / 6.0) / np.log(120.0 / 6.0) for p in period_range)
    z[:, 0] = lo + (hi - lo) * z[:, 0]
    return z


def first_actions(body, gaits):
    """Each gait's first three actions on ``body``: the reader checks them against its own PeriodicGait."""
    return [[periodic_gait_action(body, z, t).tolist() for t in range(3)] for z in gaits]


GAITS_PROTOCOL = ('gym.make(task, body=body); reset(seed=0); whole episode; x_max: the robot mean point\'s '
                  'largest x in voxels')


def gait_search(args):
    from evogym import sample_robot
    random.seed(args.seed)
    np.random.seed(args.seed)
    bodies = [np.array(SPEED_BOT)] + [sample_robot((5, 5))[0].astype(int) for _ in range(args.bodies)]
    gaits = random_gaits(np.random.default_rng(args.seed), args.gaits, args.period_range)
    results = []
    for n, body in enumerate(bodies, 1):
        results.append(gait_returns(args.task, body, gaits))
        Path(args.out).write_text(json.dumps({
            'task': args.task, 'sampler_seed': args.seed, 'period_range': list(args.period_range),
            'gaits': gaits.tolist(),
            'first_actions': first_actions(bodies[0], gaits),
            'protocol': GAITS_PROTOCOL + '; bodies[0] is speed_bot', 'bodies': [b.tolist() for b in bodies[:n]],
            'results': results}))
        best = max(r['return'] for r in results[-1])
        print(f'{args.task}: body {n}/{len(bodies)}, best return {best:.3f}', flush=True)


def gaits_of_file(args):
    """The bodies of a file, each under its own list of gaits (``{"task", "bodies", "gaits": [[z, ...] per
    body]}``, as lab/scripts/evolved_in_evogym.py writes it)."""
    request = json.loads(Path(args.file).read_text())
    bodies, gaits = [np.array(b) for b in request['bodies']], [np.array(g) for g in request['gaits']]
    results = []
    for n, (body, own) in enumerate(zip(bodies, gaits), 1):
        results.append(gait_returns(request['task'], body, own))
        Path(args.out).write_text(json.dumps({
            'task': request['task'], 'request': Path(args.file).name, 'protocol': GAITS_PROTOCOL,
            'first_actions': [first_actions(b, g) for b, g in zip(bodies[:n], gaits[:n])], 'results': results}))
        print(f'{request["task"]}: body {n}/{len(bodies)}', flush=True)


def fit(args):
    """The bodies of a file under our own open-loop evaluator with EvoGym's env in place of ours: the
    fitness that EvoGym would give the runs' bodies.  pgde_evaluator.open_loop is imported from the
    project's sources and runs unchanged; only the env it makes is EvoGym's, each evaluation with its run's
    own seed and steps.  It imports pgde_evaluator.sim for ``libm`` (the platform-independent sin), so this
    venv needs pymunk and numba as well (installed beside EvoGym's numpy 1.26: the docstring's second pip
    line); none of our physics runs here."""
    src = Path(__file__).resolve().parents[2] / 'pgde_ws/src'
    sys.path[:0] = [str(src / 'pgde_core'), str(src / 'pgde_evaluator')]
    import gymnasium as gym
    import evogym.envs  # noqa: F401  (registers the tasks)
    from pgde_evaluator import episodes, open_loop
    open_loop.make_env = lambda body, task, clock: episodes.TimedEnv(gym.make(task, body=body), clock)
    request = json.loads(Path(args.file).read_text())
    results = []
    for n, (body, run) in enumerate(zip(request['bodies'], request['runs']), 1):
        if run['mode'] != 'open_loop':
            sys.exit(f"{run['method']} seed {run['seed']}: evaluated by {run['mode']}; only open_loop is replayed")
        clock = episodes.SimClock()
        fitness, gait = open_loop.fit_and_evaluate(np.array(body), request['task'], run['steps'], run['eval_seed'],
                                                   clock)
        # the gait it fitted, so that ours can play it: is a lower fitness here the physics or the search?
        results.append({'fitness': float(fitness), 'env_steps': clock.steps, 'period': float(gait.period),
                        'phase': gait.phase.tolist()})
        Path(args.out).write_text(json.dumps({
            'task': request['task'], 'request': Path(args.file).name, 'runs': request['runs'][:n],
            'protocol': "pgde_evaluator.open_loop.fit_and_evaluate on EvoGym's env, each run's eval_seed and steps",
            'results': results}))
        print(f"{request['task']}: body {n}/{len(request['bodies'])}: {run['method']} seed {run['seed']}, fitness "
              f"{fitness:.3f} (ours {run['fitness']:.3f})", flush=True)


def speed(args):
    """EvoGym's env steps per second of CPU time on one task and body under random actions, as
    ``python -m pgde_evaluator.bench_sim`` times ours (actions drawn beforehand, resets at episode ends
    included): the baseline of its speed target, measured in the same sitting."""
    import time
    import gymnasium as gym
    import evogym.envs  # noqa: F401  (registers the tasks)
    env = gym.make(args.task, body=np.array(SPEED_BOT))
    rates = []
    for run in range(args.runs):
        env.reset(seed=run)
        actions = np.random.default_rng(run).uniform(0.6, 1.6, (args.steps, env.action_space.shape[0]))
        start = time.process_time()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        rates.append(args.steps / (time.process_time() - start))
    print(f'EvoGym {args.task} speed_bot: {np.median(rates):.0f} env steps/s (median of {args.runs} x {args.steps} '
          f'steps, CPU time; runs {", ".join(f"{r:.0f}" for r in rates)})')


def free_turn(_args):
    from evogym import EvoSim, EvoWorld
    for body, mid, amplitude in FREE_BODIES:
        world = EvoWorld()
        world.add_from_array('robot', np.array(body), 10, 50, connections=None)
        sim = EvoSim(world)
        sim.reset()
        cols = np.nonzero(np.isin(np.array(body), (3, 4)))[1]
        p0 = sim.object_pos_at_time(sim.get_time(), 'robot').T
        p0 = p0 - p0.mean(0)
        turned = []
        for t in range(100):
            sim.set_action('robot', mid + amplitude * np.sin(2 * np.pi * t / 12 + 2 * np.pi * cols / 5))
            sim.step()
            p = sim.object_pos_at_time(sim.get_time(), 'robot').T
            p = p - p.mean(0)
            turned.append(np.degrees(np.arctan2((p0[:, 0] * p[:, 1] - p0[:, 1] * p[:, 0]).sum(), (p0 * p).sum())))
        print(json.dumps({'body': body, 'action': f'{mid} + {amplitude} sin', 'turned_deg_25_50_100':
                          [round(turned[i], 2) for i in (24, 49, 99)]}))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', required=True)
    ep = sub.add_parser('episodes', help='new sampled bodies x the reference gaits on one task')
    ep.add_argument('task')
    ep.add_argument('--bodies', type=int, default=40)
    ep.add_argument('--seed', type=int, required=True, help='sample_robot seed (the reference used 7)')
    ep.add_argument('--out', required=True)
    pe = sub.add_parser('perturbed', help="the reference's bodies of one task under slightly changed gaits")
    pe.add_argument('task')
    pe.add_argument('--amplitude', type=float, default=0.48, help='gait amplitude (the reference: 0.5)')
    pe.add_argument('--period-scale', type=float, default=1.0, help='gait periods times this (the reference: 1)')
    pe.add_argument('--indices', type=int, nargs='*', help="the reference's body indices (default: all the task has)")
    pe.add_argument('--out', required=True)
    gs = sub.add_parser('gait-search', help='speed_bot and sampled bodies under random open-loop gaits of ours')
    gs.add_argument('task')
    gs.add_argument('--bodies', type=int, default=3, help='sampled bodies besides speed_bot')
    gs.add_argument('--gaits', type=int, default=24)
    gs.add_argument('--seed', type=int, default=3, help='sample_robot and gait seed')
    gs.add_argument('--period-range', type=float, nargs=2, default=(6.0, 120.0), metavar=('LO', 'HI'),
                    help="the gaits' periods drawn from LO-HI env steps only (default: the whole family, 6-120)")
    gs.add_argument('--out', required=True)
    ga = sub.add_parser('gaits', help="a file's bodies, each under its own open-loop gaits")
    ga.add_argument('file', help='{"task", "bodies", "gaits": [[z, ...] per body]}')
    ga.add_argument('--out', required=True)
    fi = sub.add_parser('fit', help="a file's bodies under our open-loop evaluator, on EvoGym's env")
    fi.add_argument('file', help='lab/scripts/evolved_in_evogym.py export\'s output')
    fi.add_argument('--out', required=True)
    sp = sub.add_parser('speed', help="EvoGym's env steps/s on speed_bot, as bench_sim times ours")
    sp.add_argument('--task', default='Walker-v0')
    sp.add_argument('--runs', type=int, default=3)
    sp.add_argument('--steps', type=int, default=2000)
    sub.add_parser('free-turn', help='free-floating bodies: how far they turn')
    args = parser.parse_args(argv)
    if args.command == 'episodes' and args.seed == 7:
        parser.error('seed 7 draws the reference bodies themselves; pick another')
    {'episodes': episodes, 'perturbed': perturbed, 'gait-search': gait_search, 'gaits': gaits_of_file,
     'fit': fit, 'speed': speed, 'free-turn': free_turn}[args.command](args)
    return 0


if __name__ == '__main__':
    sys.exit(main())
