#!/usr/bin/env python3
"""How fast are EvoGym 2.0 and jax-evogym at stepping speed_bot on Walker-v0, per core, at batch 1, 16 and 64?

A lab tool, never a dependency of the product: it imports no pgde package and installs nothing.  It needs only
the standard library itself; each peer runs in its own venv, in a subprocess that steps the peer and prints one
line of JSON, which this script gathers into one file.

Set up the venvs (outside the project; nothing goes into the project's .venv):

    # EvoGym 2.0: wheels for CPython 3.7-3.10 only; its build wants setuptools<81
    PYENV_VERSION=3.10.13 python3.10 -m venv /tmp/evogym-venv
    /tmp/evogym-venv/bin/pip install "setuptools<81" evogym==2.0.0

    # jax-evogym (github btgaskin/jax-evogym; not on PyPI; needs Python >= 3.11; pins jax/jaxlib 0.9.0.1)
    PYENV_VERSION=3.11.7 python3.11 -m venv /tmp/jax-venv
    /tmp/jax-venv/bin/pip install jax==0.9.0.1 jaxlib==0.9.0.1 numpy     # plain CPU wheels, no CUDA
    # and its source at /tmp/jax-evogym (git clone; put on PYTHONPATH as /tmp/jax-evogym/src, not pip-installed)

Run (EvoGym about 40 s; jax-evogym about 30 min, most of it at batch 64, on a core shared with other jobs;
peak memory about 6.3 GB):

    python3 lab/scripts/peer_speed.py --evogym-python /tmp/evogym-venv/bin/python \\
        --jax-python /tmp/jax-venv/bin/python --jax-evogym-src /tmp/jax-evogym/src \\
        --out lab/results/peer-speed/peer_speed.json

What is measured, for each batch size K: env steps per second (K per batch step) under random actions drawn
uniformly from [0.6, 1.6] per actuator, episodes reset when they end (terminated or truncated at 500 steps).
Rates are on process CPU time (time.process_time: all threads of the process, so per core however many threads
ran) and on wall time; each figure is the median of ``--runs`` runs of at least ``--min-seconds`` CPU seconds
each, after an untimed warm-up (which includes JAX's compilation).  Each subprocess is pinned to one core
(``taskset -c CPU``) and held to one thread (OMP/MKL/OpenBLAS variables; for XLA
``--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1``).

* EvoGym: no batched world, so batch K = K gym envs (``gymnasium.make('Walker-v0', body=speed_bot)``) stepped one
  after the other in one process.
* jax-evogym: ``WalkerV0(body)``; its ``step(state, action)`` is ``jax.vmap``-ed over K states and ``jax.jit``-ed
  with the action draw and the reset of finished episodes inside the same compiled function, one call per batch
  step (``--jax-scan N`` also times N batch steps per call under ``jax.lax.scan``).

speed_bot is EvoGym's speed_bot.json body as the PGDE project defines it (pgde_core.SPEED_BOT, row 0 on top:
types 0 empty, 1 rigid, 2 soft, 3 horizontal, 4 vertical actuator); it is copied below, not imported.

``--jax-max-triples N`` sizes jax-evogym's collision-triple buffers to N slots instead of its default 131072
(not the library's default; shows what the fixed buffer costs).  ``--check-steps N`` also steps both peers N env
steps from reset under one random action sequence and compares
the robot's mean point (in voxels) step by step: how close jax-evogym's physics is to EvoGym's on this body.

If a peer cannot be run, its entry in the output holds the error (the subprocess's exit status and the tail of
its stderr) instead of figures.  On 2026-12-25 no git snapshot of jax-evogym could be had on the machine; the
figures in lab/results/peer-speed/ come from a copy of its Walker-v0 code path rebuilt from stored source text
(that README says how, and what was left out).
"""

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

SPEED_BOT = [[0, 0, 0, 0, 0], [2, 3, 3, 3, 1], [1, 3, 3, 3, 1], [3, 1, 0, 1, 3], [3, 0, 0, 0, 3]]
ACTION_LOW, ACTION_HIGH = 0.6, 1.6
TASK = 'Walker-v0'

ONE_THREAD_ENV = {'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1', 'OPENBLAS_NUM_THREADS': '1',
                  'NUMEXPR_NUM_THREADS': '1', 'TF_NUM_INTEROP_THREADS': '1', 'TF_NUM_INTRAOP_THREADS': '1'}
XLA_ONE_THREAD = '--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1'

# Both snippets read one JSON object (the job) from argv[1] and print one JSON object on their last stdout line.
TIMING = r'''
import json, sys, time
import numpy as np
job = json.loads(sys.argv[1])

def timed_runs(batch_step, batch):
    """``batch_step()`` advances all ``batch`` envs by one env step (or ``job['per_call']`` steps)."""
    per_call = job.get('per_call', 1)
    runs = []
    for _ in range(job['runs']):
        calls = 0
        c0, w0 = time.process_time(), time.perf_counter()
        while True:
            batch_step()
            calls += 1
            cpu = time.process_time() - c0
            if cpu >= job['min_seconds']:
                break
        wall = time.perf_counter() - w0
        steps = calls * per_call * batch
        runs.append(dict(env_steps=steps, cpu_s=round(cpu, 4), wall_s=round(wall, 4),
                         steps_per_s_cpu=round(steps / cpu, 2), steps_per_s_wall=round(steps / wall, 2)))
    med = lambda key: float(np.median([r[key] for r in runs]))
    return dict(batch=batch, steps_per_s_cpu=med('steps_per_s_cpu'), steps_per_s_wall=med('steps_per_s_wall'),
                runs=runs)
'''

EVOGYM_SNIPPET = TIMING + r'''
import gymnasium as gym
import evogym, evogym.envs  # noqa: F401  (registers the tasks)

body = np.array(job['body'])
results = []
for batch in job['batches']:
    envs = [gym.make(job['task'], body=body) for _ in range(batch)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    n_act = envs[0].action_space.shape[0]
    rng = np.random.default_rng(0)
    pool = rng.uniform(job['low'], job['high'], (1000, batch, n_act))
    t = [0]

    def batch_step():
        actions = pool[t[0] % len(pool)]
        t[0] += 1
        for env, action in zip(envs, actions):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    for _ in range(max(1, job['warmup_env_steps'] // batch)):
        batch_step()
    r = timed_runs(batch_step, batch)
    r['batching'] = f'{batch} gymnasium envs stepped one after the other in one process (EvoGym has no batched world)'
    results.append(r)
    for env in envs:
        env.close()
from importlib.metadata import version
print(json.dumps(dict(version=version('evogym'), gymnasium=version('gymnasium'), numpy=np.__version__,
                      n_actuators=int(n_act), substeps_per_env_step=30, substep_dt=1e-4,
                      substeps_source='simulator_cpp Sim.cpp physics_updates_per_step = 30; '
                                      'Environment.cpp step_rk4(0.0001)',
                      results=results)))
'''

JAX_SNIPPET = TIMING + r'''
import jax, jax.numpy as jnp
from jax_evogym import WalkerV0

if job.get('max_triples'):
    # not the library's default: its collision buffers (constants.MAX_TRIPLES = 131072 slots) sized down
    import jax_evogym.build as _build
    _build.instantiate_world.__kwdefaults__['max_triples'] = int(job['max_triples'])
env = WalkerV0(np.array(job['body']))
n_act = int(env.n_actuators)
_, state0 = env.reset()

def batched(tree, batch):
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(jnp.asarray(x), (batch,) + jnp.shape(x)), tree)

def reset_where(done, fresh, cur):
    def pick(f, c):
        return jnp.where(done.reshape(done.shape + (1,) * (c.ndim - 1)), f, c)
    return jax.tree_util.tree_map(pick, fresh, cur)

def make_step(batch):
    fresh = batched(state0, batch)
    vstep = jax.vmap(env.step)

    def one(carry, _):
        states, key = carry
        key, sub = jax.random.split(key)
        actions = jax.random.uniform(sub, (batch, n_act), minval=job['low'], maxval=job['high'])
        _, states, reward, done = vstep(states, actions)
        return (reset_where(done, fresh, states), key), reward

    if job.get('per_call', 1) == 1:
        return jax.jit(lambda carry: one(carry, None)[0]), fresh
    n = job['per_call']
    return jax.jit(lambda carry: jax.lax.scan(one, carry, None, length=n)[0]), fresh

def physics():
    # what the library says of its own step: substeps per env step, their dt, the integrator
    out = {}
    try:
        from jax_evogym import constants as JC
        out['substeps_per_env_step'] = int(JC.PHYSICS_UPDATES_PER_STEP)
        out['substep_dt'] = float(np.asarray(env.constants.dt))
        code = int(np.asarray(env.constants.integrator))
        out['integrator'] = getattr(JC, 'INTEGRATOR_CODE_TO_NAME', {}).get(code, code)
        cd = env.collision_data
        out['collision_triples'] = dict(real=int(cd.n_triples), slots=int(cd.triple_i.shape[0]),
                                        self_real=int(cd.n_self_triples), self_slots=int(cd.self_triple_i.shape[0]))
    except Exception as exc:  # an alpha library's internals may move
        out['physics_info_error'] = repr(exc)
    return out

results = []
for batch in job['batches']:
    step_fn, fresh = make_step(batch)
    carry = [(fresh, jax.random.PRNGKey(0))]
    c0, w0 = time.process_time(), time.perf_counter()
    carry[0] = step_fn(carry[0])
    jax.block_until_ready(carry[0])
    compile_cpu, compile_wall = time.process_time() - c0, time.perf_counter() - w0

    def batch_step():
        carry[0] = step_fn(carry[0])
        jax.block_until_ready(carry[0])

    for _ in range(job['jax_warmup_calls']):
        batch_step()
    r = timed_runs(batch_step, batch)
    mode = (f'one jitted call per batch step' if job.get('per_call', 1) == 1
            else f'jax.lax.scan of {job["per_call"]} batch steps per jitted call')
    r['batching'] = (f'jax.vmap of WalkerV0.step over {batch} worlds, {mode} (random actions and resets of '
                     f'finished episodes inside the call)')
    r['first_call_incl_compile_cpu_s'] = round(compile_cpu, 2)
    r['first_call_incl_compile_wall_s'] = round(compile_wall, 2)
    results.append(r)
print(json.dumps(dict(version=getattr(__import__('jax_evogym'), '__version__', 'source tree'), jax=jax.__version__,
                      jaxlib=__import__('jaxlib').__version__, numpy=np.__version__,
                      jax_devices=[str(d) for d in jax.devices()], n_actuators=n_act, **physics(), results=results)))
'''


# --check-steps: the same action sequence in both peers from reset; the robot's mean point (x, y) in voxels
# after each env step, to see how far jax-evogym's physics is from EvoGym's on this body.
EVOGYM_TRAJ = r"""
import json, sys
import numpy as np
import gymnasium as gym
import evogym.envs  # noqa: F401
job = json.loads(sys.argv[1])
env = gym.make(job['task'], body=np.array(job['body']))
env.reset(seed=0)
sim = env.unwrapped.sim
def com():
    p = sim.object_pos_at_time(sim.get_time(), 'robot')
    return [float(p[0].mean()), float(p[1].mean())]
out = [com()]
for a in job['actions']:
    env.step(np.array(a))
    out.append(com())
print(json.dumps(dict(com_voxels=out)))
"""

JAX_TRAJ = r"""
import json, sys
import numpy as np
import jax.numpy as jnp
from jax_evogym import WalkerV0
from jax_evogym import constants as JC
job = json.loads(sys.argv[1])
env = WalkerV0(np.array(job['body']))
_, state = env.reset()
idx = np.asarray(env.robot_point_indices)
def com(st):
    p = np.asarray(st.sim_state.positions)[idx] / JC.CELL_SIZE
    return [float(p[:, 0].mean()), float(p[:, 1].mean())]
out = [com(state)]
for a in job['actions']:
    _, state, _, _ = env.step(state, jnp.asarray(a, dtype=jnp.float32))
    out.append(com(state))
print(json.dumps(dict(com_voxels=out)))
"""


def run_peer(name, python, snippet, job, cpu, extra_env, timeout):
    """Run ``snippet`` under ``python`` pinned to core ``cpu``; its JSON, or the error in a dict."""
    env = dict(os.environ, **ONE_THREAD_ENV, **extra_env)
    cmd = [python, '-c', snippet, json.dumps(job)]
    if cpu is not None and shutil.which('taskset'):
        cmd = ['taskset', '-c', str(cpu)] + cmd
    entry = dict(simulator=name, python=python, command=' '.join(cmd[:-2] + ['<snippet>', '<job>']),
                 env={k: v for k, v in extra_env.items()})
    if not Path(python).exists():
        return dict(entry, error=f'interpreter not found: {python}')
    start = time.time()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired:
        return dict(entry, error=f'timed out after {timeout} s')
    entry['elapsed_s'] = round(time.time() - start, 1)
    if proc.returncode != 0:
        return dict(entry, error=f'exit status {proc.returncode}', stderr_tail=proc.stderr.strip()[-3000:])
    try:
        return dict(entry, **json.loads(proc.stdout.strip().splitlines()[-1]))
    except (ValueError, IndexError):
        return dict(entry, error='no JSON on stdout', stdout_tail=proc.stdout[-2000:],
                    stderr_tail=proc.stderr.strip()[-2000:])


def trajectory_check(args, cpu, jax_env):
    """Both peers from reset under one action sequence; the robot's mean point per env step, in voxels."""
    import random
    rng = random.Random(0)
    n_act = sum(v in (3, 4) for row in SPEED_BOT for v in row)
    actions = [[round(rng.uniform(ACTION_LOW, ACTION_HIGH), 4) for _ in range(n_act)]
               for _ in range(args.check_steps)]
    job = dict(task=TASK, body=SPEED_BOT, actions=actions)
    print(f'trajectory check, {args.check_steps} steps ...', file=sys.stderr)
    evo = run_peer('evogym', args.evogym_python, EVOGYM_TRAJ, job, cpu, {}, args.timeout)
    jx = run_peer('jax-evogym', args.jax_python, JAX_TRAJ, job, cpu, jax_env, args.timeout)
    out = dict(steps=args.check_steps, actions='uniform [0.6, 1.6], random.Random(0)', evogym=evo, jax_evogym=jx)
    if 'com_voxels' in evo and 'com_voxels' in jx:
        a, b = evo['com_voxels'], jx['com_voxels']
        dx = [abs(p[0] - q[0]) for p, q in zip(a, b)]
        dy = [abs(p[1] - q[1]) for p, q in zip(a, b)]
        out['max_abs_diff_voxels'] = dict(x=round(max(dx), 4), y=round(max(dy), 4))
        out['final_com_voxels'] = dict(evogym=[round(v, 4) for v in a[-1]], jax_evogym=[round(v, 4) for v in b[-1]])
        out['initial_com_voxels'] = dict(evogym=[round(v, 4) for v in a[0]], jax_evogym=[round(v, 4) for v in b[0]])
    return out


def machine():
    model = ''
    try:
        out = subprocess.run(['lscpu'], capture_output=True, text=True).stdout
        model = next((line.split(':', 1)[1].strip() for line in out.splitlines()
                      if line.startswith('Model name')), '')
        flags = next((line for line in out.splitlines() if line.startswith('Flags')), '')
    except OSError:
        flags = ''
    load = os.getloadavg() if hasattr(os, 'getloadavg') else None
    return dict(cpu_model=model, avx512='avx512f' in flags, cores=os.cpu_count(), platform=platform.platform(),
                loadavg_at_start=[round(x, 2) for x in load] if load else None)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--evogym-python', default='/tmp/evogym-venv/bin/python')
    ap.add_argument('--jax-python', default='/tmp/jax-venv/bin/python')
    ap.add_argument('--jax-evogym-src', default='/tmp/jax-evogym/src',
                    help='folder holding the jax_evogym package (put on PYTHONPATH of the jax subprocess)')
    ap.add_argument('--only', choices=('evogym', 'jax'), help='measure one peer only')
    ap.add_argument('--batches', type=int, nargs='+', default=[1, 16, 64])
    ap.add_argument('--runs', type=int, default=3)
    ap.add_argument('--min-seconds', type=float, default=2.0, help='CPU seconds of each timed run, at least')
    ap.add_argument('--warmup-env-steps', type=int, default=200)
    ap.add_argument('--jax-warmup-calls', type=int, default=1,
                    help='untimed jitted calls after the first (compiling) one, per batch size')
    ap.add_argument('--jax-max-triples', type=int, default=0,
                    help="size jax-evogym's collision-triple buffers to N slots instead of its default 131072 "
                         '(not the library default; to see what the fixed buffer costs)')
    ap.add_argument('--jax-scan', type=int, default=0, help='also time N batch steps per jitted call (lax.scan)')
    ap.add_argument('--cpu', type=int, default=0, help='core to pin each subprocess to (taskset); -1: none')
    ap.add_argument('--timeout', type=int, default=3600, help='seconds per peer subprocess')
    ap.add_argument('--check-steps', type=int, default=0,
                    help='also step both peers N env steps with the same random actions and compare the '
                         "robot's mean point (skips the speed runs with --check-only)")
    ap.add_argument('--check-only', action='store_true', help='only the --check-steps comparison')
    ap.add_argument('--out', help='write the JSON here (also printed)')
    args = ap.parse_args(argv)
    cpu = None if args.cpu < 0 else args.cpu

    job = dict(task=TASK, body=SPEED_BOT, batches=args.batches, runs=args.runs, min_seconds=args.min_seconds,
               warmup_env_steps=args.warmup_env_steps, low=ACTION_LOW, high=ACTION_HIGH)
    report = dict(question=__doc__.splitlines()[0], task=TASK, body='speed_bot', body_grid=SPEED_BOT,
                  actions=f'uniform [{ACTION_LOW}, {ACTION_HIGH}] per actuator per env step',
                  timing=f'median of {args.runs} runs of >= {args.min_seconds} s process CPU time each, after '
                         f'a warm-up per batch size: EvoGym about {args.warmup_env_steps} env steps; jax-evogym '
                         f'the first (compiling) call and {args.jax_warmup_calls} more',
                  pinned_core=cpu, threads='one (OMP/MKL/OpenBLAS=1; XLA: ' + XLA_ONE_THREAD + ')',
                  started_utc=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()), machine=machine(), peers=[])
    speed = not args.check_only
    if speed and args.only in (None, 'evogym'):
        print('EvoGym ...', file=sys.stderr)
        report['peers'].append(run_peer('evogym', args.evogym_python, EVOGYM_SNIPPET, job, cpu, {}, args.timeout))
    src = str(Path(args.jax_evogym_src).resolve())
    jax_env = {'XLA_FLAGS': XLA_ONE_THREAD, 'JAX_PLATFORMS': 'cpu', 'CUDA_VISIBLE_DEVICES': '',
               'PYTHONPATH': src + (os.pathsep + os.environ['PYTHONPATH'] if 'PYTHONPATH' in os.environ else '')}
    if speed and args.only in (None, 'jax'):
        modes = [1] + ([args.jax_scan] if args.jax_scan > 1 else [])
        for per_call in modes:
            print(f'jax-evogym (batch steps per call: {per_call}) ...', file=sys.stderr)
            entry = run_peer('jax-evogym', args.jax_python, JAX_SNIPPET,
                             dict(job, per_call=per_call, jax_warmup_calls=args.jax_warmup_calls,
                                  max_triples=args.jax_max_triples), cpu,
                             jax_env, args.timeout)
            entry['jax_evogym_src'] = src
            if not (Path(src) / 'jax_evogym' / '__init__.py').exists():
                entry['source_missing'] = f'no jax_evogym package under {src}'
            entry['batch_steps_per_call'] = per_call
            entry['collision_triple_slots'] = args.jax_max_triples or 'library default (131072)'
            report['peers'].append(entry)
    if args.check_steps > 0:
        report['trajectory_check'] = trajectory_check(args, cpu, jax_env)
    report['finished_utc'] = time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())
    text = json.dumps(report, indent=1)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text + '\n')
    for peer in report['peers']:
        if 'error' in peer:
            print(f"{peer['simulator']}: not measured: {peer['error']}", file=sys.stderr)
            continue
        for r in peer['results']:
            print(f"{peer['simulator']:>10} batch {r['batch']:>3}: {r['steps_per_s_cpu']:9.1f} env steps/s "
                  f"per core (CPU time), {r['steps_per_s_wall']:9.1f} (wall)", file=sys.stderr)


if __name__ == '__main__':
    main()
