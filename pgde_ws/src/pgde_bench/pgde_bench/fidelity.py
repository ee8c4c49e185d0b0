"""How closely our simulator behaves like EvoGym's, measured on EvoGym's own data.

``data/evogym_reference.json`` (docs/simulator.md "Fidelity") holds EvoGym 2.0's measured
behaviour: 65 bodies (41 on DownStepper-v0) x 6 open-loop gaits on six tasks, 500 env steps from
``reset(seed=0)``, the robot's centre of mass every 25 steps (in voxels), the episode return and
end.  :func:`replay` runs one body x gait of it in our simulator, :func:`replay_task` all of a
task, and :func:`score` turns ours against EvoGym's into the figures bench_fidelity prints:

* ``rho_dx``: Spearman rho of the final x displacement over every body x gait pair (``rest`` left
  out), ``rho_best_gait``: of each body's best displacement over its gaits (what evolution selects
  on), ``rho_return``: of the episode return;
* ``scale``: mean |dx| ours / EvoGym's, ``scale_median``: median per-pair ratio dx_ours / dx_evogym
  over the pairs where EvoGym moves at least one voxel;
* ``traj_error``: median over pairs of the RMS (over the samples) distance between the two centre of
  mass paths, each relative to its start, in voxels, divided by max(1 voxel, |dx_evogym|);
* ``end_agreement``: share of pairs (``rest`` included) that end early in both or in neither;
* ``static_*``: the five hand bodies standing still (``rest``) on Walker-v0.

The validation part of every task is the bodies whose index is 3 mod 4 (:func:`split`); nothing is
ever fitted on it.  This module imports no ROS.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from pgde_evaluator import sim
from pgde_evaluator.tasks import ENV_CLASSES

from .share import share_file
from .stats import spearman

REFERENCE_FILE = 'evogym_reference.json'
SAMPLE_EVERY = 25            # the reference's centre-of-mass sampling, env steps
EPISODE_STEPS = 500          # the reference cuts every episode here
A_MID, A_AMP = 1.1, 0.5      # the reference's gait formula: a_i(t) = 1.1 + 0.5 sin(2 pi t / period + phase_i)
MIN_DX_FOR_RATIO = 1.0       # voxels: pairs that move less than this have no meaningful ratio
VALIDATION_MOD = (4, 3)      # a body is in the validation part when index % 4 == 3
STATIC_TASK = 'Walker-v0'    # the reference's point positions were recorded on this task
STATIC_STEPS = (10, 50, 500)


@lru_cache(maxsize=None)
def load_reference() -> dict:
    """The reference file (installed share/pgde_bench/data, else the source tree's data/)."""
    path = share_file(f'data/{REFERENCE_FILE}', Path(__file__).parent / 'data' / REFERENCE_FILE)
    if not path.is_file():
        raise FileNotFoundError(f'{REFERENCE_FILE} is neither installed nor in the source tree')
    return json.loads(path.read_text())


def reference_tasks() -> list:
    return list(load_reference()['tasks'])


def gait_names() -> list:
    return [g['name'] for g in load_reference()['gaits']]


def require_reference_gaits(names, source) -> None:
    """A file measured in EvoGym holds one episode per reference gait, in the reference's order."""
    if names != gait_names():
        raise ValueError(f'{source}: its gaits {names} are not the reference\'s {gait_names()}')


def split(n_bodies: int) -> dict:
    """Body indices of the calibration and validation parts (validation: index % 4 == 3)."""
    mod, rem = VALIDATION_MOD
    idx = np.arange(n_bodies)
    return {'calibration': idx[idx % mod != rem], 'validation': idx[idx % mod == rem]}


def gait_actions(body: np.ndarray, gait: dict, steps: int) -> np.ndarray:
    """(steps, n_actuators) actions of a reference gait; actuators row-major over the 5x5 grid.  A gait
    may carry its own ``amplitude`` (lab/scripts/fidelity_ceiling.py perturbs the reference's gaits)."""
    rows, cols = np.nonzero(np.isin(body, (3, 4)))
    if gait['period'] is None:                         # 'rest': every actuator at its initial length
        return np.ones((steps, len(rows)))
    phase = {'col': 2 * np.pi * cols / 5, 'row': 2 * np.pi * rows / 5, 'zero': 0 * cols}[gait['phase_mode']]
    t = np.arange(steps)[:, None]
    return A_MID + gait.get('amplitude', A_AMP) * np.sin(2 * np.pi * t / gait['period'] + phase[None, :])


@dataclass
class Episode:
    """One body x gait: centre of mass (voxels) at step 0 and every 25 steps, and at the end."""
    com: np.ndarray           # (n, 2)
    com_end: np.ndarray       # (2,) after the last step
    ret: float
    ended_at: int
    terminated: bool

    @classmethod
    def from_reference(cls, entry: dict) -> 'Episode':
        com = np.array(entry['com'], dtype=float)
        end = np.array(entry.get('com_end', entry['com'][-1]), dtype=float)
        return cls(com=com, com_end=end, ret=float(entry['return']), ended_at=int(entry['ended_at']),
                   terminated=bool(entry['terminated']))

    @property
    def dx(self) -> float:
        return float(self.com_end[0] - self.com[0, 0])


def _env(task: str, body, physics: sim.Physics):
    """Our ``task`` env for ``body``, reset with seed 0 as the reference's episodes were."""
    env = ENV_CLASSES[task](np.asarray(body), physics=physics)
    env.reset(seed=0)
    return env


def replay(task: str, body, gait: dict, physics: sim.Physics = sim.PHYSICS, points_at=()) -> tuple:
    """Run one body x gait in our ``task`` for up to 500 steps from ``reset(seed=0)``.

    Returns (Episode, {step: (P, 2) robot points in voxels} for the steps in ``points_at``).
    """
    env = _env(task, body, physics)
    actions = gait_actions(env.body, gait, EPISODE_STEPS).astype(np.float32)
    com, ret, points = [env.com() * 10], 0.0, {}
    if 0 in points_at:
        points[0] = env.sim.robot_pos() * 10
    steps, terminated = 0, False
    for a in actions:
        _, reward, terminated, truncated, _ = env.step(a)
        ret += reward
        steps += 1
        if steps % SAMPLE_EVERY == 0:
            com.append(env.com() * 10)
        if steps in points_at:
            points[steps] = env.sim.robot_pos() * 10
        if terminated or truncated:
            break
    episode = Episode(com=np.array(com), com_end=env.com() * 10, ret=ret, ended_at=steps,
                      terminated=bool(terminated and steps < EPISODE_STEPS))
    env.close()
    return episode, points


def _replay_body(args) -> list:
    task, body, physics, gaits = args
    return [replay(task, body, g, physics)[0] for g in gaits]


def _replay_bodies(task: str, bodies, physics: sim.Physics, pool, gaits=None) -> list:
    """[[Episode per gait] per body] for the grids ``bodies`` under ``gaits`` (default: the reference's),
    on ``pool`` if given."""
    jobs = [(task, body, physics, gaits or load_reference()['gaits']) for body in bodies]
    return list((pool.map if pool is not None else map)(_replay_body, jobs))


def replay_task(task: str, bodies=None, physics: sim.Physics = sim.PHYSICS, pool=None, gaits=None) -> dict:
    """{body index: [Episode per gait]} for ``bodies`` (default: all the task has) under ``gaits``
    (default: the reference's)."""
    ref = load_reference()
    if bodies is None:
        bodies = range(ref['tasks'][task]['n_bodies'])
    return dict(zip(bodies, _replay_bodies(task, [ref['bodies'][i] for i in bodies], physics, pool, gaits)))


def reference_episodes(task: str, bodies) -> dict:
    res = load_reference()['tasks'][task]['results']
    return {i: [Episode.from_reference(e) for e in res[i]] for i in bodies}


def replay_pairs(tasks, select=range, physics: sim.Physics = sim.PHYSICS, pool=None) -> tuple:
    """(ours, EvoGym's) episodes keyed by (task, body index), for the bodies ``select(n_bodies)`` picks
    on each task (default: all)."""
    ours, evo = {}, {}
    for task in tasks:
        bodies = list(select(load_reference()['tasks'][task]['n_bodies']))
        ours.update({(task, i): e for i, e in replay_task(task, bodies, physics, pool).items()})
        evo.update({(task, i): e for i, e in reference_episodes(task, bodies).items()})
    return ours, evo


def replay_measured(path, physics: sim.Physics = sim.PHYSICS, pool=None) -> tuple:
    """(task, ours, EvoGym's) episodes of a file written by lab/scripts/evogym_measure.py (new sampled bodies
    x the reference's gaits, measured in EvoGym with the reference's protocol), keyed by body index."""
    data = json.loads(Path(path).read_text())
    require_reference_gaits(data.get('gaits'), path)
    task = data['task']
    ours = dict(enumerate(_replay_bodies(task, data['bodies'], physics, pool)))
    evo = {i: [Episode.from_reference(e) for e in gaits] for i, gaits in enumerate(data['results'])}
    return task, ours, evo


# ---- figures -----------------------------------------------------------------------------------------
def _trajectory_error(ours: Episode, evo: Episode) -> float:
    n = min(len(ours.com), len(evo.com))
    d = (ours.com[:n] - ours.com[0]) - (evo.com[:n] - evo.com[0])
    return float(np.sqrt((d ** 2).sum(1).mean()) / max(MIN_DX_FOR_RATIO, abs(evo.dx)))


def _sink(episode: Episode) -> float:
    """How far the centre of mass went down over the episode (voxels): under ``rest``, the static sag."""
    return float(episode.com[0, 1] - episode.com_end[1])


def score(ours: dict, evo: dict) -> dict:
    """The figures of one task (or of several, when the dicts hold (task, body) keys) over the bodies
    both dicts hold; ``rest`` is the last gait of the reference and is left out of the motion figures."""
    moving = [i for i, g in enumerate(load_reference()['gaits']) if g['period'] is not None]
    keys = sorted(ours)
    dx_o = np.array([[ours[k][g].dx for g in moving] for k in keys])
    dx_e = np.array([[evo[k][g].dx for g in moving] for k in keys])
    ret_o = np.array([[ours[k][g].ret for g in moving] for k in keys])
    ret_e = np.array([[evo[k][g].ret for g in moving] for k in keys])
    big = np.abs(dx_e) >= MIN_DX_FOR_RATIO
    ends = [ours[k][g].terminated == evo[k][g].terminated for k in keys for g in range(len(ours[k]))]
    traj = [_trajectory_error(ours[k][g], evo[k][g]) for k in keys for g in moving]
    rest = [i for i, g in enumerate(load_reference()['gaits']) if g['period'] is None]
    sink = np.array([[_sink(ours[k][g]) - _sink(evo[k][g]) for g in rest] for k in keys])
    return {
        'n_bodies': len(keys),
        'rho_dx': spearman(dx_o.ravel(), dx_e.ravel()),
        'rho_best_gait': spearman(dx_o.max(1), dx_e.max(1)),
        'rho_return': spearman(ret_o.ravel(), ret_e.ravel()),
        'scale': float(np.abs(dx_o).mean() / np.abs(dx_e).mean()),
        'scale_median': float(np.median(dx_o[big] / dx_e[big])) if big.any() else float('nan'),
        'traj_error': float(np.median(traj)),
        'end_agreement': float(np.mean(ends)),
        'rest_sink_error': float(np.abs(sink).mean()) if sink.size else float('nan'),
        'ends_ours': int(sum(ours[k][g].terminated for k in keys for g in range(len(ours[k])))),
        'ends_evogym': int(sum(evo[k][g].terminated for k in keys for g in range(len(evo[k])))),
    }


def static_agreement(physics: sim.Physics = sim.PHYSICS) -> dict:
    """The five hand bodies under ``rest`` on Walker-v0: sag of the centre of mass after 500 steps
    (voxels, ours and EvoGym's) and the RMS error of the point displacements at steps 10, 50 and 500."""
    ref = load_reference()
    rest = next(g for g in ref['gaits'] if g['period'] is None)
    out = {}
    for b, name in enumerate(ref['body_names'][:len(ref['points'][STATIC_TASK]['rest'])]):
        evo = {int(s): np.array(p, dtype=float).T for s, p in ref['points'][STATIC_TASK]['rest'][b].items()}
        _, ours = replay(STATIC_TASK, ref['bodies'][b], rest, physics, points_at=(0,) + STATIC_STEPS)
        match = _match_points(ours[0], evo[0])
        row = {'sag_evogym': float(evo[0][:, 1].mean() - evo[500][:, 1].mean()),
               'sag_ours': float(ours[0][:, 1].mean() - ours[500][:, 1].mean())}
        for s in STATIC_STEPS:
            d = (ours[s] - ours[0])[match] - (evo[s] - evo[0])
            row[f'rms_{s}'] = float(np.sqrt((d ** 2).sum(1).mean()))
        out[name] = row
    return out


def _match_points(ours0: np.ndarray, evo0: np.ndarray) -> np.ndarray:
    """For each EvoGym point, the index of our point at the same start position (EvoGym keeps one
    point per edge-connected group of voxels at a corner, as we do, so start positions match)."""
    d = ((evo0[:, None, :] - ours0[None, :, :]) ** 2).sum(-1)
    return d.argmin(1)


def steps_per_second(physics: sim.Physics = sim.PHYSICS, task='Walker-v0', steps=2000) -> float:
    """Our env steps/s for speed_bot under a col wave (CPU time of this process)."""
    ref = load_reference()
    body = np.asarray(ref['bodies'][ref['body_names'].index('speed_bot')])
    env = _env(task, body, physics)
    actions = gait_actions(body, ref['gaits'][1], steps).astype(np.float32)
    t0 = time.process_time()
    for a in actions:
        _, _, terminated, _, _ = env.step(a)
        if terminated:
            env.reset(seed=0)
    return steps / (time.process_time() - t0)
