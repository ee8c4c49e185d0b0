"""(mu + lambda) evolution with the adaptive mutation-diffusion ratio (paper, section III-C).

One generation g >= 1:

    N_m = floor(N * p_m(g)),  N_d = N - N_m                               (eq. 12)
    N_m mutation offspring from tournament-selected parents (EvoGym GA mutation)
    N_d diffusion offspring from the generator (guided by the latest evaluated batch)
    evaluate all offspring; keep the best mu of parents + offspring
    b(g) = best fitness of the population                                 (eq. 9)
    Delta(g) = b(g) - b(g-k)                 for g >= k                   (eq. 10)
    p_m(g+1) = max(p_min, p_m - eta) if Delta < epsilon
               min(p_max, p_m + eta) otherwise; unchanged while g < k     (eq. 11)

Generation 0 is the evaluated initial population (random valid bodies, the same for
every method with the same seed).  Methods without the ratio make their offspring otherwise:
random search draws random valid bodies, CPPN-NEAT takes them from NEAT's own population of
CPPN genomes (cppn_neat.py; NEAT advances one generation per loop generation, fed with the
loop's recorded fitness).  Evaluator and generator are injected callables, so
the loop runs in-process and over ROS alike; observers receive every event (the MCAP
recorder and the ROS publisher are observers).  No rclpy here.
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

from pgde_core import InvalidBodyError, body_hash, check_valid, mutate, render_ascii, sample_random_body

from . import __version__
from .config import PARENT_ATTEMPTS, RANDOM_BODY_ATTEMPTS, EvolutionConfig
from .streams import (STREAM_CPPN_FALLBACK, STREAM_FALLBACK, STREAM_GENERATOR, STREAM_INIT, STREAM_MUTATION,
                      STREAM_RANDOM, evaluation_seed)

ORIGINS = ('init', 'mutation', 'diffusion', 'random', 'cppn')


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
# The adaptive ratio (eq. 9-12), as plain functions.

def initial_p_m(config: EvolutionConfig) -> float:
    fixed = config.settings.fixed_p_m
    return float(config.p_m0 if fixed is None else fixed)


def window_delta(best_history: Sequence[float], g: int, k: int) -> float:
    """Delta(g) = b(g) - b(g-k) (eq. 10); NaN while g < k."""
    return float(best_history[g] - best_history[g - k]) if g >= k else math.nan


def next_p_m(p_m: float, delta: float, g: int, config: EvolutionConfig) -> float:
    """p_m(g+1) from p_m(g) and Delta(g) (eq. 11).

    Unchanged while g < k and for the non-adaptive methods.  A NaN Delta (no accepted
    fitness in the window) counts as stagnation.  The result is rounded to 12 decimals so
    that repeated +-eta steps land on the exact grid (0.1 + 0.2 is not 0.3 in binary).
    """
    if not config.settings.adaptive or g < config.window:
        return p_m
    if delta >= config.epsilon:
        return min(config.p_max, round(p_m + config.eta, 12))
    return max(config.p_min, round(p_m - config.eta, 12))


def allocate(n: int, p_m: float) -> Tuple[int, int]:
    """N_m = floor(N p_m), N_d = N - N_m (eq. 12)."""
    n_m = min(n, int(math.floor(n * p_m + 1e-9)))
    return n_m, n - n_m


# ---------------------------------------------------------------------------------------------
# Run state: what a generation needs from the past.  The live loop and a resume from a bag
# (bag.read_run(path).resume_state()) build it the same way (RunState.apply on each GenerationSummary).

@dataclass(eq=False)
class RunState:
    run_id: str
    p_m: float                                        # ratio for the next generation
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
        self.p_m = next_p_m(float(summary.p_m), float(summary.delta), summary.index, config)
        self.generation = summary.index
        self.wall_time_s = float(summary.wall_time_s)
        self.summaries.append(summary)
        self.pending_candidates, self.pending_results, self.pending_report = None, {}, None

    @classmethod
    def from_summaries(cls, config: EvolutionConfig, run_id: str, summaries: Sequence[GenerationSummary],
                       pending_candidates: Optional[List[Candidate]] = None,
                       pending_results: Sequence[EvalResult] = (),
                       pending_report: Optional[dict] = None) -> 'RunState':
        state = cls(run_id=run_id, p_m=initial_p_m(config))
        for summary in summaries:
            state.apply(summary, config)
        state.pending_candidates = pending_candidates
        ids = {c.id for c in pending_candidates or ()}
        state.pending_results = {r.candidate.id: r for r in pending_results if r.candidate.id in ids}
        state.pending_report = pending_report
        return state


# ---------------------------------------------------------------------------------------------
# Offspring operators.

def _rng(config: EvolutionConfig, generation: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([config.seed, generation, stream])


def _random_new_body(rng, seen: Set[str], shape) -> Tuple[np.ndarray, str]:
    for _ in range(RANDOM_BODY_ATTEMPTS):
        body = sample_random_body(rng, shape)
        key = body_hash(body)
        if key not in seen:
            return body, key
    raise RuntimeError(f'no unseen random {shape[0]}x{shape[1]} body in {RANDOM_BODY_ATTEMPTS} draws')


def _tournament(rng, fitness: Sequence[float], size: int) -> int:
    """Index of the fittest of ``size`` members drawn with replacement."""
    picks = rng.integers(len(fitness), size=size)
    return int(max(picks, key=lambda i: (fitness[i], -i)))


class _Offspring:
    """Accumulates one generation's candidates (and what was special about them)."""

    def __init__(self, generation: int, seen: Set[str]):
        self.generation = generation
        self.seen = set(seen)
        self.items: List[Tuple[np.ndarray, str, str, Tuple[str, ...]]] = []
        self.notes: List[str] = []

    def add(self, body, key, origin, parents=()):
        self.seen.add(key)
        self.items.append((body, key, origin, tuple(parents)))

    def add_random(self, rng, shape, origin='random'):
        body, key = _random_new_body(rng, self.seen, shape)
        self.add(body, key, origin)

    def add_mutants(self, count, rng, population, fitness, config):
        """``count`` mutation children; a slot no parent can fill becomes a random body."""
        fallback = 0
        for _ in range(count):
            child = None
            for _ in range(PARENT_ATTEMPTS if population else 0):
                parent = population[_tournament(rng, fitness, config.tournament_size)]
                child = mutate(parent.body, rng, rate=config.mutation_rate,
                               max_tries=config.mutation_max_tries, seen=self.seen)
                if child is not None:
                    self.add(child, body_hash(child), 'mutation', (parent.id,))
                    break
            if child is None:
                fallback += 1
                self.add_random(rng, config.shape)
        if fallback:
            why = 'population is empty' if not population else 'no valid new mutant'
            self.notes.append(f'{fallback} mutation slot(s) filled with random bodies ({why})')

    def candidates(self, first_index: int, run_seed: int) -> List[Candidate]:
        return [Candidate(body=b, id=k, origin=o, parent_ids=p, generation=self.generation,
                          seed=evaluation_seed(run_seed, first_index + i))
                for i, (b, k, o, p) in enumerate(self.items)]


def _error_text(exc: BaseException) -> str:
    return f'{type(exc).__name__}: {exc}'


def _diffusion(out: _Offspring, n_d: int, generate, state: RunState, config: EvolutionConfig,
               notify) -> Tuple[int, bool]:
    """Ask the generator for n_d bodies; returns (how many it gave that are valid and new, fallback)."""
    s = config.settings
    seed = int(_rng(config, out.generation, STREAM_GENERATOR).integers(2 ** 31))
    report = dict(generation=out.generation, regressor_loss=math.nan, mean_confidence=math.nan,
                  requested=n_d, returned=0, valid_raw_fraction=math.nan, failed=False, error='')
    errors = []
    for _ in range(1 + config.generator_retries):
        try:
            result = generate(run_id=state.run_id, generation=out.generation, history=list(state.history),
                              seen=frozenset(out.seen), count=n_d, seed=seed, label_mode=s.label_mode,
                              binary_top_fraction=config.binary_top_fraction,
                              use_confidence=s.use_confidence, use_guidance=s.use_guidance,
                              shape=config.shape, regressor_seed=config.seed)
            bodies = list(result.bodies)
            break
        except Exception as exc:  # the generator is untrusted: any failure falls back to mutation
            errors.append(_error_text(exc))
    else:
        report.update(failed=True, error='; '.join(errors))
        notify('on_generator_report', out.generation, report)
        out.notes.append(f'generator failed {len(errors)} time(s) ({errors[-1]}); N_d made by mutation')
        return 0, True
    given = 0
    rejected = []
    for body in bodies[:n_d]:
        try:
            body = check_valid(body, config.shape)
        except InvalidBodyError as exc:
            rejected.append(exc.reason)
            continue
        key = body_hash(body)
        if key in out.seen:
            rejected.append('duplicate')
            continue
        out.add(body, key, 'diffusion')
        given += 1
    report.update(regressor_loss=float(getattr(result, 'regressor_loss', math.nan)),
                  mean_confidence=float(getattr(result, 'mean_confidence', math.nan)),
                  returned=len(bodies), valid_raw_fraction=float(getattr(result, 'valid_raw_fraction', math.nan)))
    notify('on_generator_report', out.generation, report)
    if rejected:
        out.notes.append(f'generator bodies rejected ({", ".join(sorted(set(rejected)))}): {len(rejected)}')
    if given < n_d:
        out.notes.append(f'{n_d - given} diffusion slot(s) made by mutation')
    return given, False


def _cppn(out: _Offspring, n: int, neat, state: RunState, config: EvolutionConfig) -> None:
    """n CPPN-NEAT offspring: the first n of NEAT's valid new bodies for this generation.

    ``neat`` is the run's CppnNeat (it replays itself from ``state.summaries`` on resume).  A slot
    NEAT cannot fill (its fresh-genome cap was hit) gets a random valid new body (noted).
    """
    offers = neat.offspring(out.generation, state.summaries)
    out.notes.extend(neat.notes)
    for offer in offers[:n]:
        if offer.id in out.seen:  # cannot happen (NEAT checks against the same seen set); kept as a guard
            raise RuntimeError(f'cppn-neat offered body {offer.id}, which was already evaluated')
        out.add(offer.body, offer.id, 'cppn')
    missing = n - min(n, len(offers))
    if missing:
        rng = _rng(config, out.generation, STREAM_CPPN_FALLBACK)
        for _ in range(missing):
            out.add_random(rng, config.shape)
        out.notes.append(f'{missing} cppn slot(s) filled with random bodies (NEAT gave no valid new body)')


# ---------------------------------------------------------------------------------------------
# Evaluation, selection.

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


def select(population: Sequence[Candidate], fitness: Sequence[float], results: Sequence[EvalResult],
           mu: int) -> Tuple[List[Candidate], List[float]]:
    """(mu + lambda) environmental selection: the best mu of parents and accepted offspring.

    Ties keep the earlier one (parents before offspring, offspring in evaluation order).
    """
    pool = list(zip(population, fitness)) + [(r.candidate, float(r.fitness)) for r in results if r.ok]
    order = sorted(range(len(pool)), key=lambda i: -pool[i][1])[:mu]
    return [pool[i][0] for i in order], [pool[i][1] for i in order]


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


def _fmt_duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return '?'
    seconds = int(round(seconds))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}'


def progress_line(summary: GenerationSummary, eta_s: float) -> str:
    return (f'gen {summary.index:3d} | evals {summary.evaluations_used:4d}/{summary.budget} | '
            f'best {summary.best_fitness:9.4f} | mean {summary.mean_fitness:9.4f} | p_m {summary.p_m:.2f} | '
            f'N_m/N_d {summary.n_m}/{summary.n_d} | {_fmt_duration(summary.wall_time_s)} | '
            f'ETA {_fmt_duration(eta_s)}' + (f' | {summary.note}' if summary.note else ''))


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


def _generation(g: int, state: RunState, config: EvolutionConfig, evaluate_batch, generate,
                notify, wall_offset: float, t0: float, sources: Optional[dict] = None) -> GenerationSummary:
    s = config.settings
    fallback, notes = False, []
    n = config.population_size if g == 0 else min(config.offspring_per_generation,
                                                 config.budget - state.evaluations_used)
    n_m, n_d = (0, 0) if g == 0 or s.random_only or s.cppn_neat else allocate(n, state.p_m)
    if state.pending_candidates is not None:
        # Resume: this generation's batch is in the bag; reuse it and what of it was evaluated.
        candidates, reused = state.pending_candidates, state.pending_results
        report = state.pending_report or {}
        fallback = bool(report.get('failed', False))
        notes.append(f'resumed: {len(reused)} of {len(candidates)} evaluations taken from the bag')
    else:
        out = _Offspring(g, state.seen)
        if g == 0:
            rng = _rng(config, g, STREAM_INIT)
            for _ in range(n):
                out.add_random(rng, config.shape, origin='init')
        elif s.random_only:
            rng = _rng(config, g, STREAM_RANDOM)
            for _ in range(n):
                out.add_random(rng, config.shape)
        elif s.cppn_neat:
            sources = {} if sources is None else sources
            if 'neat' not in sources:
                from .cppn_neat import CppnNeat  # neat-python is needed by this method only
                sources['neat'] = CppnNeat(config)
            _cppn(out, n, sources['neat'], state, config)
        else:
            out.add_mutants(n_m, _rng(config, g, STREAM_MUTATION), state.population, state.fitness, config)
            if n_d:
                given, fallback = _diffusion(out, n_d, generate, state, config, notify)
                out.add_mutants(n_d - given, _rng(config, g, STREAM_FALLBACK), state.population,
                                state.fitness, config)
        candidates, reused = out.candidates(state.evaluations_used, config.seed), {}
        notes.extend(out.notes)
        notify('on_candidates', g, candidates)
    todo = [c for c in candidates if c.id not in reused]
    fresh = iter(_evaluate(evaluate_batch, todo, config, notify))
    results = [reused[c.id] if c.id in reused else next(fresh) for c in candidates]
    failed = sum(not r.ok for r in results)
    if failed:
        notes.append(f'{failed} failed evaluation(s)')
    population, fitness = select(state.population, state.fitness, results, config.population_size)
    best_fitness = fitness[0] if fitness else math.nan
    return GenerationSummary(
        index=g, method=config.method, task=config.task, population=population, population_fitness=fitness,
        offspring=results, best=population[0] if population else None, best_fitness=best_fitness,
        mean_fitness=float(np.mean(fitness)) if fitness else math.nan,
        delta=window_delta(state.best_history + [best_fitness], g, config.window),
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
        state = RunState(run_id=config.run_id or default_run_id(config), p_m=initial_p_m(config))
    else:
        state = copy.deepcopy(resume)
    run_versions = dict(software_versions(), **(versions or {}))
    if resume is not None:
        run_versions['resumed_after_generation'] = str(state.generation)
    notify('on_run_start', config, state.run_id, run_versions)
    t0, wall_offset, evals_at_start = time.monotonic(), state.wall_time_s, state.evaluations_used
    # Offspring sources with a state of their own (cppn-neat's NEAT), built on first use; never
    # part of RunState: after a resume they are rebuilt from the recorded generations.
    sources: dict = {}
    while state.evaluations_used < config.budget:
        summary = _generation(state.generation + 1, state, config, evaluate_batch, generate, notify,
                              wall_offset, t0, sources)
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
