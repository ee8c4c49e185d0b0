"""(mu + lambda) evolution with the adaptive mutation-diffusion ratio (paper, section III-C).

One generation g >= 1 of a method (methods.py: its row names its offspring sources and its
rule for p_m):

    N_m, N_d = the ratio's split of N (eq. 12: N_m = floor(N p_m(g)), N_d = N - N_m)
    each source proposes its share (sources.py): PGDE's mutation N_m bodies, its diffusion N_d;
    a method with one source (GA, random search, CPPN-NEAT) has it propose all N
    evaluate all offspring; keep the best mu of parents + offspring (selection.py)
    b(g), Delta(g), p_m(g+1) as the method's ratio rule says (ratio.py, eq. 9-11)

Generation 0 is the evaluated initial population (random valid bodies, the same for every
method with the same seed).  Evaluator and generator are injected callables, so the loop runs
in-process and over ROS alike; observers receive every event (the MCAP recorder and the ROS
publisher are observers).  No rclpy here.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
import math
import platform
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from pgde_core import render_ascii

from . import __version__
from .config import EvolutionConfig
from .ratio import best_fitness, p_m_text, window_delta
from .selection import select
from .sources import INITIAL, SOURCES, Offspring, Run
from .streams import evaluation_seed


@dataclass(eq=False)
class Candidate:
    """A body sent for evaluation.  ``seed`` is the evaluation seed (from run seed + candidate index)."""
    body: np.ndarray
    id: str
    origin: str
    parent_ids: Tuple[str, ...] = ()
    generation: int = 0
    seed: int = 0


@dataclass(eq=False)
class EvalResult:
    candidate: Candidate
    fitness: float
    ok: bool
    error: str = ''
    evaluator: str = ''
    wall_time_s: float = 0.0
    env_steps: int = 0


@dataclass(eq=False)
class GenerationSummary:
    """Everything of pgde_interfaces/msg/Generation for one finished generation."""
    index: int
    method: str
    task: str
    population: List[Candidate]
    population_fitness: List[float]
    offspring: List[EvalResult]
    best: Optional[Candidate]
    best_fitness: float
    mean_fitness: float
    delta: float
    p_m: float
    n_m: int
    n_d: int
    evaluations_used: int
    budget: int
    wall_time_s: float
    generator_fallback: bool = False
    note: str = ''


@dataclass(eq=False)
class RunResult:
    population: List[Candidate]
    fitness: List[float]
    best_body: Optional[np.ndarray]
    best_fitness: float
    summaries: List[GenerationSummary]
    evaluations_used: int
    run_id: str = ''


# ---------------------------------------------------------------------------------------------
# Run state: what a generation needs from the past.  The live loop and a resume from a bag
# (bag.read_run(path).resume_state()) build it the same way (RunState.apply on each GenerationSummary).

@dataclass(eq=False)
class RunState:
    run_id: str
    p_m: float                                        # p_m of the next generation (NaN: no ratio)
    generation: int = -1                              # last complete generation
    population: List[Candidate] = field(default_factory=list)
    fitness: List[float] = field(default_factory=list)
    best_history: List[float] = field(default_factory=list)   # b(0..generation)
    seen: Set[str] = field(default_factory=set)       # ids of every body evaluated (failed too)
    evaluations_used: int = 0
    history: List[Tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # accepted batches
    summaries: List[GenerationSummary] = field(default_factory=list)
    wall_time_s: float = 0.0
    # The incomplete generation (generation + 1) as far as the bag holds it.
    pending_candidates: Optional[List[Candidate]] = None
    pending_results: Dict[str, EvalResult] = field(default_factory=dict)
    pending_report: Optional[dict] = None
    parameters: Optional[dict] = None                 # the run's recorded parameters (from a bag)

    def apply(self, summary: GenerationSummary, config: EvolutionConfig) -> None:
        """Advance to the end of generation ``summary.index``."""
        if summary.index != self.generation + 1:
            raise ValueError(f'generation {summary.index} follows generation {self.generation}')
        self.population = list(summary.population)
        self.fitness = [float(f) for f in summary.population_fitness]
        self.best_history.append(float(summary.best_fitness))
        self.seen.update(r.candidate.id for r in summary.offspring)
        self.evaluations_used = int(summary.evaluations_used)
        accepted = [r for r in summary.offspring if r.ok]
        if accepted:
            self.history.append((np.stack([r.candidate.body for r in accepted]).astype(np.uint8),
                                 np.array([r.fitness for r in accepted], dtype=np.float64)))
        self.p_m = config.settings.ratio.next_p_m(float(summary.p_m), float(summary.delta), summary.index, config)
        self.generation = summary.index
        self.wall_time_s = float(summary.wall_time_s)
        self.summaries.append(summary)
        self.pending_candidates, self.pending_results, self.pending_report = None, {}, None

    @classmethod
    def from_summaries(cls, config: EvolutionConfig, run_id: str, summaries: Sequence[GenerationSummary],
                       pending_candidates: Optional[List[Candidate]] = None,
                       pending_results: Sequence[EvalResult] = (),
                       pending_report: Optional[dict] = None) -> 'RunState':
        state = cls(run_id=run_id, p_m=config.settings.ratio.initial_p_m(config))
        for summary in summaries:
            state.apply(summary, config)
        state.pending_candidates = pending_candidates
        ids = {c.id for c in pending_candidates or ()}
        state.pending_results = {r.candidate.id: r for r in pending_results if r.candidate.id in ids}
        state.pending_report = pending_report
        return state


# ---------------------------------------------------------------------------------------------
# Evaluation.

def accept_result(result: EvalResult, fitness_bound: float) -> EvalResult:
    """The result as the loop trusts it: ok false unless fitness is finite and |f| <= bound."""
    if not result.ok:
        return result if result.error else dataclasses.replace(result, error='evaluation failed (no reason given)')
    try:
        f = float(result.fitness)
    except (TypeError, ValueError):
        f = math.nan
    if not math.isfinite(f) or abs(f) > fitness_bound:
        return dataclasses.replace(result, ok=False, error=f'untrusted fitness {result.fitness!r} '
                                                         f'(non-finite or |f| > fitness_bound {fitness_bound:g})')
    return dataclasses.replace(result, fitness=f)


def _accepts_on_result(fn) -> bool:
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == 'on_result' or p.kind is p.VAR_KEYWORD for p in params)


def _evaluate(evaluate_batch, todo: List[Candidate], config: EvolutionConfig, notify) -> List[EvalResult]:
    """Evaluate ``todo``; each result reaches the observers once, as soon as it is known.

    ``evaluate_batch(candidates)`` may take a keyword ``on_result`` (a callable of one
    EvalResult, safe to call from any thread): then each result is recorded when it
    finishes, so a crash loses only the evaluations in flight.
    """
    if not todo:
        return []
    ids = {c.id for c in todo}
    reported: Set[str] = set()
    lock = threading.Lock()

    def report(result: EvalResult):
        result = accept_result(result, config.fitness_bound)
        with lock:
            if result.candidate.id in ids and result.candidate.id not in reported:
                reported.add(result.candidate.id)
                notify('on_evaluation', result)
        return result

    if _accepts_on_result(evaluate_batch):
        results = evaluate_batch(list(todo), on_result=report)
    else:
        results = evaluate_batch(list(todo))
    results = list(results)
    if len(results) != len(todo):
        raise ValueError(f'evaluate_batch returned {len(results)} results for {len(todo)} candidates')
    for cand, result in zip(todo, results):
        if result.candidate.id != cand.id:
            raise ValueError(f'evaluate_batch result for {result.candidate.id} where {cand.id} was expected '
                             '(results must keep the order of the candidates)')
    return [report(r) for r in results]


# ---------------------------------------------------------------------------------------------
# The loop.

class _Notifier:
    def __init__(self, observers):
        self.observers = list(observers)

    def __call__(self, event, *args):
        for obs in self.observers:
            method = getattr(obs, event, None)
            if method is not None:
                method(*args)


def default_run_id(config: EvolutionConfig) -> str:
    task = config.task.split('/')[-1]
    return f'{config.method}-{task}-s{config.seed}-{datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")}'


def software_versions() -> Dict[str, str]:
    import pgde_core
    return {'pgde_evolver': __version__, 'pgde_core': getattr(pgde_core, '__version__', 'unknown'),
            'numpy': np.__version__, 'python': platform.python_version(), 'cpu': cpu_kind()}


def cpu_kind() -> str:
    """The CPU's model name and whether it has AVX-512: on another kind of CPU the same seed gives the same
    run only to the last bits of each fitness (numpy's vector math and OpenBLAS's kernels round otherwise;
    docs/evaluator.md, "Determinism"), so a bag says where it was recorded."""
    flags = next((line.split(':', 1)[1].split() for line in _cpuinfo() if line.startswith('flags')), [])
    return f"{cpu_model()}, {'AVX-512' if 'avx512f' in flags else 'no AVX-512'}"


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), else what platform knows."""
    return next((line.split(':', 1)[1].strip() for line in _cpuinfo() if line.startswith('model name')),
                platform.processor() or platform.machine())


def _cpuinfo() -> List[str]:
    try:
        return Path('/proc/cpuinfo').read_text().splitlines()
    except OSError:
        return []


def fmt_duration(seconds: float) -> str:
    """H:MM:SS, or '?' for a time not known (NaN)."""
    if not math.isfinite(seconds):
        return '?'
    seconds = int(round(seconds))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}'


def progress_line(summary: GenerationSummary, eta_s: float) -> str:
    return (f'gen {summary.index:3d} | evals {summary.evaluations_used:4d}/{summary.budget} | '
            f'best {summary.best_fitness:9.4f} | mean {summary.mean_fitness:9.4f} | p_m {p_m_text(summary.p_m)} | '
            f'N_m/N_d {summary.n_m}/{summary.n_d} | {fmt_duration(summary.wall_time_s)} | '
            f'ETA {fmt_duration(eta_s)}' + (f' | {summary.note}' if summary.note else ''))


def final_report(result: RunResult, config: EvolutionConfig) -> str:
    lines = [f'run {result.run_id} ({config.method}, {config.task}, seed {config.seed}): '
             f'{result.evaluations_used}/{config.budget} evaluations, {len(result.summaries)} generations']
    if result.best_body is None:
        lines.append('no evaluation succeeded: no best body')
    else:
        best = result.population[0]
        lines.append(f'best fitness {result.best_fitness:.4f}: body {best.id} ({best.origin}, '
                     f'generation {best.generation})')
        lines.append(render_ascii(result.best_body))
    return '\n'.join(lines)


def _offspring(g: int, n: int, n_m: int, n_d: int, sources: Sequence, run: Run) -> Offspring:
    """Generation g's n offspring: the initial population, or each source's share of them."""
    out = Offspring(g, run.state.seen)
    asked = [INITIAL] if g == 0 else sources
    for source, count in zip(asked, [n] if len(asked) == 1 else [n_m, n_d]):
        if count:
            source.propose(count, out, run)
    if len(out.items) != n:
        raise RuntimeError(f'the sources made {len(out.items)} of the {n} offspring of generation {g}')
    return out


def _generation(g: int, run: Run, sources: Sequence, evaluate_batch, wall_offset: float,
                t0: float) -> GenerationSummary:
    state, config, notify, notes = run.state, run.config, run.notify, []
    n = config.population_size if g == 0 else min(config.offspring_per_generation,
                                                 config.budget - state.evaluations_used)
    n_m, n_d = (0, 0) if g == 0 else config.settings.ratio.split(n, state.p_m)
    if state.pending_candidates is not None:
        # Resume: this generation's batch is in the bag; reuse it and what of it was evaluated.
        candidates, reused = state.pending_candidates, state.pending_results
        fallback = bool((state.pending_report or {}).get('failed', False))
        notes.append(f'resumed: {len(reused)} of {len(candidates)} evaluations taken from the bag')
    else:
        out = _offspring(g, n, n_m, n_d, sources, run)
        candidates = [Candidate(body=b, id=k, origin=o, parent_ids=p, generation=g,
                                seed=evaluation_seed(config.seed, state.evaluations_used + i))
                      for i, (b, k, o, p) in enumerate(out.items)]
        reused, fallback = {}, out.generator_fallback
        notes.extend(out.notes)
        notify('on_candidates', g, candidates)
    todo = [c for c in candidates if c.id not in reused]
    fresh = iter(_evaluate(evaluate_batch, todo, config, notify))
    results = [reused[c.id] if c.id in reused else next(fresh) for c in candidates]
    failed = sum(not r.ok for r in results)
    if failed:
        notes.append(f'{failed} failed evaluation(s)')
    population, fitness = select(state.population, state.fitness, results, config.population_size)
    b = best_fitness(fitness)
    return GenerationSummary(
        index=g, method=config.method, task=config.task, population=population, population_fitness=fitness,
        offspring=results, best=population[0] if population else None, best_fitness=b,
        mean_fitness=float(np.mean(fitness)) if fitness else math.nan,
        delta=window_delta(state.best_history + [b], g, config.window),
        p_m=state.p_m, n_m=n_m, n_d=n_d, evaluations_used=state.evaluations_used + len(candidates),
        budget=config.budget, wall_time_s=wall_offset + time.monotonic() - t0,
        generator_fallback=fallback, note='; '.join(notes))


def run_evolution(config: EvolutionConfig, evaluate_batch: Callable, generate: Optional[Callable] = None,
                  observers: Sequence = (), resume: Optional[RunState] = None,
                  progress: Optional[Callable[[str], None]] = print,
                  versions: Optional[Dict[str, str]] = None) -> RunResult:
    """Run (or continue, with ``resume``) one evolution until the evaluation budget is spent.

    evaluate_batch(candidates[, on_result=callable]) -> list[EvalResult] in the same order.
    generate(run_id, generation, history, seen, count, seed, label_mode, binary_top_fraction,
             use_confidence, use_guidance, shape, regressor_seed) -> object with .bodies (and
             diagnostics); regressor_seed is the run's seed, the same in every call of a run;
    needed by the methods with diffusion offspring.  observers get on_run_start(config,
    run_id, versions), on_candidates(generation, candidates), on_evaluation(result),
    on_generator_report(generation, report), on_generation(summary) where they define them.
    ``versions`` adds entries to the recorded software versions.
    """
    config.validate()
    if config.settings.diffusion and generate is None:
        raise ValueError(f'method {config.method!r} makes diffusion offspring and needs a generate callable')
    notify = _Notifier(observers)
    if resume is None:
        state = RunState(run_id=config.run_id or default_run_id(config),
                         p_m=config.settings.ratio.initial_p_m(config))
    else:
        state = copy.deepcopy(resume)
    run_versions = dict(software_versions(), **(versions or {}))
    if resume is not None:
        run_versions['resumed_after_generation'] = str(state.generation)
    notify('on_run_start', config, state.run_id, run_versions)
    t0, wall_offset, evals_at_start = time.monotonic(), state.wall_time_s, state.evaluations_used
    # The run's own sources: what one keeps between generations (cppn's NEAT) is never part of
    # RunState; after a resume it is rebuilt from the recorded generations.
    sources = [SOURCES[name]() for name in config.settings.sources]
    run = Run(config=config, state=state, generate=generate, notify=notify)
    while state.evaluations_used < config.budget:
        summary = _generation(state.generation + 1, run, sources, evaluate_batch, wall_offset, t0)
        state.apply(summary, config)
        notify('on_generation', summary)
        if progress is not None:
            done = state.evaluations_used - evals_at_start
            per_eval = (time.monotonic() - t0) / done if done else math.nan
            progress(progress_line(summary, per_eval * (config.budget - state.evaluations_used)))
    result = RunResult(population=state.population, fitness=state.fitness,
                       best_body=state.population[0].body if state.population else None,
                       best_fitness=state.fitness[0] if state.fitness else math.nan,
                       summaries=state.summaries, evaluations_used=state.evaluations_used, run_id=state.run_id)
    if progress is not None:
        progress(final_report(result, config))
    return result
