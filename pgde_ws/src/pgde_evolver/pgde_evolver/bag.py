"""Reading a run's bag: mcap's record scanner + rclpy deserialisation (no pickle, nothing executable).

The file is scanned record by record from the start (mcap's StreamReader), never through
the summary section, so a bag whose writer was killed (no summary, a torn last chunk) still
yields every message before the damage.  Only the types of messages.TOPICS are kept (their
bytes, so that a resumed run copies them) and only the pgde_interfaces ones are deserialised;
anything else in the file is skipped.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rclpy.serialization import deserialize_message

from .config import EvolutionConfig
from .loop import Candidate, EvalResult, GenerationSummary, RunState
from .messages import (TOPIC_BEST_BODY_IMAGE, TOPIC_CANDIDATES, TOPIC_EVALUATIONS, TOPIC_GENERATION,
                       TOPIC_GENERATOR_REPORT, TOPIC_RUN_INFO, TOPICS, batch_from_msg, evaluation_from_msg,
                       report_from_msg, run_info_from_msg, summary_from_msg, type_name)
from .ratio import p_m_text
from .streams import evaluation_seed

# A record longer than this is taken as corruption (a whole bag of a 200-evaluation run is ~1 MB).
RECORD_SIZE_LIMIT = 256 * 2 ** 20


class BagError(RuntimeError):
    """The bag cannot be used at all (missing, not MCAP, no run in it)."""


def read_records(path: str | os.PathLike) -> Tuple[List[Tuple[str, int, bytes]], str]:
    """(topic, log_time, cdr bytes) of every readable message of our topics, and an error text.

    The error text is empty when the file was read to its footer (a closed bag); otherwise it
    says where and why reading stopped (truncated, corrupt, or never closed) and the list holds
    what came before.
    """
    path = Path(path)
    if not path.is_file():
        raise BagError(f'{path}: no such bag file')
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    out: List[Tuple[str, int, bytes]] = []
    error = ''
    with open(path, 'rb') as f:
        reader = StreamReader(f, validate_crcs=True, record_size_limit=RECORD_SIZE_LIMIT)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    schema = schemas.get(channel.schema_id) if channel else None
                    cls = TOPICS.get(channel.topic) if channel else None
                    if (cls is None or schema is None or schema.name != type_name(cls)
                            or channel.message_encoding != 'cdr'):
                        continue  # not one of ours: never decoded
                    out.append((channel.topic, record.log_time, bytes(record.data)))
        except Exception as exc:  # McapError, struct.error, zstd/CRC errors...: damage here; keep the rest
            size, at = path.stat().st_size, f.tell()
            why = ('it ends without the footer: the writer was killed or never closed' if at >= size
                   else f'damaged at byte {at} of {size}: {type(exc).__name__}: {exc}')
            error = f'{path}: bag is truncated or corrupt after {len(out)} readable messages ({why})'
    return out, error


@dataclass(eq=False)
class BagContents:
    """What a run's bag holds: complete generations, and the incomplete one as far as it got."""
    path: Path
    parameters: dict
    versions: dict
    summaries: List[GenerationSummary]
    candidates: Dict[int, List[Candidate]]
    evaluations: List[EvalResult]
    reports: Dict[int, dict]
    error: str = ''
    resumes: List[dict] = field(default_factory=list)  # versions of later RunInfo messages (resumes)

    @property
    def run_id(self) -> str:
        return str(self.parameters.get('run_id', ''))

    def config(self) -> EvolutionConfig:
        return EvolutionConfig.from_dict(self.parameters)

    def resume_state(self, config: Optional[EvolutionConfig] = None) -> RunState:
        """State at the last complete generation plus the bag's part of the next one.

        The recorded parameters are used unless ``config`` is given (e.g. a larger budget).
        """
        config = config or self.config()
        state = RunState.from_summaries(config, self.run_id, self.summaries)
        state.parameters = dict(self.parameters)
        g = state.generation + 1
        batch = self.candidates.get(g)
        if batch is not None:
            pending = [Candidate(body=c.body, id=c.id, origin=c.origin, parent_ids=c.parent_ids, generation=g,
                                 seed=evaluation_seed(config.seed, state.evaluations_used + i))
                       for i, c in enumerate(batch)]
            ids = {c.id for c in pending}
            results = [r for r in self.evaluations if r.candidate.generation == g and r.candidate.id in ids]
            state.pending_candidates = pending
            state.pending_results = {r.candidate.id: r for r in results}
        state.pending_report = self.reports.get(g)
        return state


def read_run(path: str | os.PathLike) -> BagContents:
    """Read a run's bag; damage at the tail is reported in ``.error``, never raised."""
    records, error = read_records(path)
    parameters, versions, resumes = None, {}, []
    summaries: List[GenerationSummary] = []
    candidates: Dict[int, List[Candidate]] = {}
    evaluations: List[EvalResult] = []
    reports: Dict[int, dict] = {}
    known: Dict[str, Candidate] = {}
    for topic, _, data in records:
        if topic == TOPIC_BEST_BODY_IMAGE:
            continue  # a picture of what the generation message holds: nothing to restore from it
        try:
            msg = deserialize_message(data, TOPICS[topic])
            if topic == TOPIC_RUN_INFO:
                params, vers = run_info_from_msg(msg)
                if parameters is None:
                    parameters, versions = params, vers
                else:
                    resumes.append(vers)
            elif topic == TOPIC_CANDIDATES:
                candidates[int(msg.generation)] = batch_from_msg(msg)
            elif topic == TOPIC_EVALUATIONS:
                result = evaluation_from_msg(msg)
                evaluations.append(result)
                known[result.candidate.id] = result.candidate
            elif topic == TOPIC_GENERATOR_REPORT:
                reports[int(msg.generation)] = report_from_msg(msg)
            elif topic == TOPIC_GENERATION:
                if msg.index != len(summaries):
                    raise ValueError(f'generation {msg.index} where {len(summaries)} was expected')
                summary = summary_from_msg(msg, known)
                known.update((c.id, c) for c in summary.population)
                summaries.append(summary)
        except Exception as exc:  # a message that does not decode: the bag is damaged from here on
            error = error or f'{path}: message on {topic} does not decode: {type(exc).__name__}: {exc}'
            break
    if parameters is None:
        raise BagError(f'{path}: no run in this bag (no RunInfo message)' + (f'; {error}' if error else ''))
    return BagContents(path=Path(path), parameters=parameters, versions=versions, summaries=summaries,
                       candidates=candidates, evaluations=evaluations, reports=reports, error=error,
                       resumes=resumes)


def summary_table(contents: BagContents) -> str:
    """Per-generation table of a run (what `replay --summary` prints)."""
    rows = [f'run {contents.run_id}: {contents.parameters.get("method")} on {contents.parameters.get("task")}, '
            f'seed {contents.parameters.get("seed")}, budget {contents.parameters.get("budget")}',
            f'{"gen":>4} {"evals":>6} {"best":>10} {"mean":>10} {"delta":>9} {"p_m":>5} {"N_m":>4} {"N_d":>4} '
            f'{"failed":>6} {"wall_s":>9}  note']
    for s in contents.summaries:
        failed = sum(not r.ok for r in s.offspring)
        rows.append(f'{s.index:4d} {s.evaluations_used:6d} {s.best_fitness:10.4f} {s.mean_fitness:10.4f} '
                    f'{s.delta:9.4f} {p_m_text(s.p_m):>5} {s.n_m:4d} {s.n_d:4d} {failed:6d} {s.wall_time_s:9.1f}  '
                    f'{s.note}')
    if not contents.summaries:
        rows.append('(no complete generation)')
    if contents.error:
        rows.append(f'WARNING: {contents.error}; {len(contents.summaries)} complete generation(s) shown')
    return '\n'.join(rows)
