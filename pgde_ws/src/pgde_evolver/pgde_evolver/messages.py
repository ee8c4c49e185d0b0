"""Loop objects <-> messages, the recorded topics, and their ros2msg schemas.

Used by the MCAP recorder, the bag reader, replay and the evolver node's publisher, so a
message means the same thing on the wire and in the bag.  Besides pgde_interfaces, each
generation's best body is a standard sensor_msgs/msg/Image, so that viewers such as Foxglove
show it without the PGDE types.
"""

from __future__ import annotations

import array
import json
import math
import re
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from pgde_core import as_body
from pgde_core.ros_conversion import body_to_msg
from pgde_interfaces.msg import Evaluation, Generation, GeneratorReport, Morphology, MorphologyBatch, RunInfo
from sensor_msgs.msg import Image

from .config import EvolutionConfig
from .loop import Candidate, EvalResult, GenerationSummary
from .pictures import body_image

# Recorded topics (absolute names in the bag; the node publishes them under its namespace).
TOPIC_RUN_INFO = '/pgde/run_info'
TOPIC_CANDIDATES = '/pgde/candidates'
TOPIC_EVALUATIONS = '/pgde/evaluations'
TOPIC_GENERATION = '/pgde/generation'
TOPIC_GENERATOR_REPORT = '/pgde/generator_report'
TOPIC_BEST_BODY_IMAGE = '/pgde/best_body_image'
TOPICS: Dict[str, type] = {
    TOPIC_RUN_INFO: RunInfo,
    TOPIC_CANDIDATES: MorphologyBatch,
    TOPIC_EVALUATIONS: Evaluation,
    TOPIC_GENERATION: Generation,
    TOPIC_GENERATOR_REPORT: GeneratorReport,
    TOPIC_BEST_BODY_IMAGE: Image,
}
# Published transient_local (latched), so a viewer that connects mid-run sees the latest state.
LATCHED_TOPICS = (TOPIC_GENERATION, TOPIC_BEST_BODY_IMAGE)
BEST_BODY_CELL_PX = 32   # pixels per voxel of the best body's picture (a 5x5 body: 160 x 160)


def type_name(cls: type) -> str:
    """The ROS 2 name of a message class: pgde_interfaces/msg/Generation, sensor_msgs/msg/Image."""
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


# ------------------------------------------------------------------------------- schemas

_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
               'uint32', 'int64', 'uint64', 'string', 'wstring'}


def _msg_text(pkg: str, name: str) -> str:
    """A .msg definition: the installed share/<pkg>/msg/<name>.msg, else pgde_interfaces' source tree."""
    paths = []
    try:
        from ament_index_python.packages import get_package_share_directory
        paths.append(Path(get_package_share_directory(pkg)) / 'msg' / f'{name}.msg')
    except Exception:  # not installed / not sourced
        pass
    paths.append(Path(__file__).resolve().parents[2] / pkg / 'msg' / f'{name}.msg')
    for path in paths:
        if path.is_file():
            return path.read_text()
    raise FileNotFoundError(f'no definition of {pkg}/msg/{name} (looked in {", ".join(map(str, paths))})')


def _field_types(text: str, pkg: str) -> List[str]:
    """Full names (pkg/msg/Type) of the message types of a definition's fields, in order."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        base = re.sub(r'\[[^\]]*\]$', '', line.split()[0])   # arrays: T[], T[N], T[<=N]
        base = re.sub(r'<=\d+$', '', base)                  # bounded strings: string<=N
        if base in _PRIMITIVES:
            continue
        parts = base.split('/')
        dep_pkg, dep = (pkg, parts[0]) if len(parts) == 1 else (parts[0], parts[-1])
        out.append(f'{dep_pkg}/msg/{dep}')
    return out


def schema_text(full_name: str) -> str:
    """ros2msg schema: the definition, then each dependency once after an 80 '=' line and 'MSG: name'."""
    pkg, _, name = full_name.split('/')
    text = _msg_text(pkg, name)
    deps, stack = [], _field_types(text, pkg)[::-1]
    while stack:
        dep = stack.pop()
        if dep in deps:
            continue
        deps.append(dep)
        dpkg, _, dname = dep.split('/')
        stack.extend(_field_types(_msg_text(dpkg, dname), dpkg)[::-1])
    parts = [text.rstrip('\n')]
    for dep in deps:
        dpkg, _, dname = dep.split('/')
        parts.append('=' * 80 + f'\nMSG: {dep}\n' + _msg_text(dpkg, dname).rstrip('\n'))
    return '\n'.join(parts) + '\n'


# ---------------------------------------------------------------------------- conversions

def candidate_to_msg(c: Candidate) -> Morphology:
    return body_to_msg(c.body, origin=c.origin, parent_ids=c.parent_ids, body_id=c.id)


def _body_of(msg: Morphology) -> np.ndarray:
    h, w = int(msg.height), int(msg.width)
    voxels = np.frombuffer(bytes(msg.voxels), dtype=np.uint8)
    if voxels.size != h * w or h == 0:
        raise ValueError(f'morphology {msg.id!r}: {voxels.size} voxels for a {h}x{w} grid')
    return as_body(voxels.reshape(h, w))


def candidate_from_msg(msg: Morphology, generation: int = 0, seed: int = 0) -> Candidate:
    return Candidate(body=_body_of(msg), id=str(msg.id), origin=str(msg.origin),
                     parent_ids=tuple(str(p) for p in msg.parent_ids), generation=int(generation), seed=int(seed))


def batch_to_msg(generation: int, candidates: List[Candidate]) -> MorphologyBatch:
    return MorphologyBatch(generation=int(generation), bodies=[candidate_to_msg(c) for c in candidates])


def batch_from_msg(msg: MorphologyBatch) -> List[Candidate]:
    """The batch's candidates; their evaluation seeds are not in the message (seed 0 here)."""
    return [candidate_from_msg(b, msg.generation) for b in msg.bodies]


def evaluation_to_msg(r: EvalResult, task: str) -> Evaluation:
    return Evaluation(body=candidate_to_msg(r.candidate), task=task, fitness=float(r.fitness), ok=bool(r.ok),
                      error=str(r.error), evaluator=str(r.evaluator), wall_time_s=float(r.wall_time_s),
                      env_steps=int(r.env_steps), seed=int(r.candidate.seed), generation=int(r.candidate.generation))


def evaluation_from_msg(msg: Evaluation) -> EvalResult:
    return EvalResult(candidate=candidate_from_msg(msg.body, msg.generation, msg.seed), fitness=float(msg.fitness),
                      ok=bool(msg.ok), error=str(msg.error), evaluator=str(msg.evaluator),
                      wall_time_s=float(msg.wall_time_s), env_steps=int(msg.env_steps))


def summary_to_msg(s: GenerationSummary) -> Generation:
    return Generation(
        index=int(s.index), method=s.method, task=s.task,
        population=[candidate_to_msg(c) for c in s.population],
        population_fitness=[float(f) for f in s.population_fitness],
        offspring=[evaluation_to_msg(r, s.task) for r in s.offspring],
        best=candidate_to_msg(s.best) if s.best is not None else Morphology(),
        best_fitness=float(s.best_fitness), mean_fitness=float(s.mean_fitness), delta=float(s.delta),
        p_m=float(s.p_m), n_m=int(s.n_m), n_d=int(s.n_d), evaluations_used=int(s.evaluations_used),
        budget=int(s.budget), wall_time_s=float(s.wall_time_s), generator_fallback=bool(s.generator_fallback),
        note=str(s.note))


def summary_from_msg(msg: Generation, known: Optional[Dict[str, Candidate]] = None) -> GenerationSummary:
    """``known`` maps body ids to candidates seen earlier (restores population members' seeds)."""
    offspring = [evaluation_from_msg(e) for e in msg.offspring]
    known = dict(known or {})
    known.update((r.candidate.id, r.candidate) for r in offspring)

    def member(m: Morphology) -> Candidate:
        return known.get(str(m.id)) or candidate_from_msg(m)

    population = [member(m) for m in msg.population]
    if len(population) != len(msg.population_fitness):
        raise ValueError(f'generation {msg.index}: {len(population)} members but '
                         f'{len(msg.population_fitness)} fitness values')
    return GenerationSummary(
        index=int(msg.index), method=str(msg.method), task=str(msg.task), population=population,
        population_fitness=[float(f) for f in msg.population_fitness], offspring=offspring,
        best=population[0] if population else None, best_fitness=float(msg.best_fitness),
        mean_fitness=float(msg.mean_fitness), delta=float(msg.delta), p_m=float(msg.p_m), n_m=int(msg.n_m),
        n_d=int(msg.n_d), evaluations_used=int(msg.evaluations_used), budget=int(msg.budget),
        wall_time_s=float(msg.wall_time_s), generator_fallback=bool(msg.generator_fallback), note=str(msg.note))


def image_to_msg(rgb: np.ndarray, stamp_ns: int) -> Image:
    """An (H, W, 3) uint8 array as a sensor_msgs/msg/Image, encoding rgb8, rows top to bottom."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f'an rgb8 image needs shape (H, W, 3), not {rgb.shape}')
    msg = Image(height=rgb.shape[0], width=rgb.shape[1], encoding='rgb8', is_bigendian=0, step=3 * rgb.shape[1])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 10 ** 9)
    msg.data = array.array('B', rgb.tobytes())  # the message's own type: no per-byte check
    return msg


def best_body_image_msg(summary: GenerationSummary, stamp_ns: int) -> Optional[Image]:
    """The picture of the generation's best body (None when no evaluation has succeeded yet)."""
    if summary.best is None:
        return None
    return image_to_msg(body_image(summary.best.body, BEST_BODY_CELL_PX), stamp_ns)


REPORT_FIELDS = ('generation', 'regressor_loss', 'mean_confidence', 'requested', 'returned', 'valid_raw_fraction',
                 'failed', 'error')


def report_to_msg(report: dict) -> GeneratorReport:
    def num(key):
        value = report.get(key, math.nan)
        return float(value) if value is not None else math.nan
    return GeneratorReport(generation=int(report.get('generation', -1)), regressor_loss=num('regressor_loss'),
                           mean_confidence=num('mean_confidence'), requested=int(report.get('requested', 0)),
                           returned=int(report.get('returned', 0)), valid_raw_fraction=num('valid_raw_fraction'),
                           failed=bool(report.get('failed', False)), error=str(report.get('error', '')))


def report_from_msg(msg: GeneratorReport) -> dict:
    return {key: getattr(msg, key) for key in REPORT_FIELDS}


def run_info_to_msg(config: EvolutionConfig, run_id: str, versions: dict) -> RunInfo:
    params = dict(config.to_dict(), run_id=run_id)
    return RunInfo(parameters_json=json.dumps(params, sort_keys=True),
                   versions_json=json.dumps(versions, sort_keys=True))


def run_info_from_msg(msg: RunInfo) -> tuple:
    """(parameters dict, versions dict); JSON only, nothing executable."""
    params, versions = json.loads(msg.parameters_json), json.loads(msg.versions_json or '{}')
    if not isinstance(params, dict) or not isinstance(versions, dict):
        raise ValueError('RunInfo JSON must hold objects')
    return params, versions
