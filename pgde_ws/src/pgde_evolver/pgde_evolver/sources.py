"""Offspring sources: each proposes n valid bodies, not evaluated before, from the run's state.

    mutation   children of tournament-chosen parents (EvoGym GA mutation)        N_m of PGDE
    diffusion  samples of the generator, guided by the evaluated batches         N_d of PGDE
    random     random valid bodies (EvoGym's sampler)                            random search
    cppn       bodies of NEAT's CPPN genomes (cppn_neat.py)                      CPPN-NEAT

A method (methods.py) names its sources by these names; the loop asks each for its share of a
generation's offspring with ``source.propose(n, out, run)``, which adds exactly n bodies to
``out``: a source that cannot make them all has the rest made by its fallback (noted).  Every
source draws from its own random stream (streams.py), so adding one changes no other.  A run
builds its own sources (``SOURCES[name]()``): CPPN-NEAT keeps NEAT's population between
generations and rebuilds it from the recorded generations after a resume.  No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Set, Tuple

import numpy as np

from pgde_core import InvalidBodyError, body_hash, check_valid, mutate, sample_random_body

from .cppn_neat import CppnNeat
from .selection import tournament
from .streams import (STREAM_CPPN_FALLBACK, STREAM_FALLBACK, STREAM_GENERATOR, STREAM_INIT, STREAM_MUTATION,
                      STREAM_RANDOM, generation_rng)

# A mutation slot whose parent gives no valid new child in mutation_max_tries draws another
# parent, at most this many times, before the slot is filled with a random valid new body.
PARENT_ATTEMPTS = 5
# Draws of EvoGym's random sampler for one body not yet seen before giving up (the 5x5 space
# has ~10^17 valid bodies, so a repeat is rare; the cap only guards a degenerate tiny grid).
RANDOM_BODY_ATTEMPTS = 1000


@dataclass(eq=False)
class Run:
    """What a source may read: the run's EvolutionConfig, its loop.RunState (population,
    fitness, evaluated batches, summaries), the generate callable and the observers."""
    config: object
    state: object
    generate: Optional[Callable]
    notify: Callable


class Offspring:
    """One generation's offspring as the sources propose them, with what was special about them."""

    def __init__(self, generation: int, seen: Set[str]):
        self.generation = generation
        self.seen = set(seen)
        self.items: List[Tuple[np.ndarray, str, str, Tuple[str, ...]]] = []  # body, id, origin, parents
        self.notes: List[str] = []
        self.generator_fallback = False

    def add(self, body, key, origin, parents=()):
        self.seen.add(key)
        self.items.append((body, key, origin, tuple(parents)))

    def add_random(self, rng, shape, origin='random'):
        for _ in range(RANDOM_BODY_ATTEMPTS):
            body = sample_random_body(rng, shape)
            key = body_hash(body)
            if key not in self.seen:
                self.add(body, key, origin)
                return
        raise RuntimeError(f'no unseen random {shape[0]}x{shape[1]} body in {RANDOM_BODY_ATTEMPTS} draws')


class Source:
    """An offspring source.  ``origin`` names it (the candidates' origin, the methods' rows)."""
    origin = ''
    needs_generator = False

    def propose(self, n: int, out: Offspring, run: Run) -> None:
        """Add n valid bodies not in ``out.seen`` to ``out``."""
        raise NotImplementedError


class RandomBodies(Source):
    origin = 'random'

    def __init__(self, stream: int = STREAM_RANDOM, origin: str = 'random'):
        self.stream, self.origin = stream, origin

    def propose(self, n, out, run):
        rng = generation_rng(run.config.seed, out.generation, self.stream)
        for _ in range(n):
            out.add_random(rng, run.config.shape, self.origin)


# Generation 0: random valid bodies, the same for every method with the same seed.
INITIAL = RandomBodies(STREAM_INIT, origin='init')


class Mutation(Source):
    """Children of tournament-chosen parents; a slot no parent can fill becomes a random body."""
    origin = 'mutation'

    def __init__(self, stream: int = STREAM_MUTATION):
        self.stream = stream

    def propose(self, n, out, run):
        config, population, fitness = run.config, run.state.population, run.state.fitness
        rng = generation_rng(config.seed, out.generation, self.stream)
        fallback = 0
        for _ in range(n):
            child = None
            for _ in range(PARENT_ATTEMPTS if population else 0):
                parent = population[tournament(rng, fitness, config.tournament_size)]
                child = mutate(parent.body, rng, rate=config.mutation_rate,
                               max_tries=config.mutation_max_tries, seen=out.seen)
                if child is not None:
                    out.add(child, body_hash(child), self.origin, (parent.id,))
                    break
            if child is None:
                fallback += 1
                out.add_random(rng, config.shape)
        if fallback:
            why = 'population is empty' if not population else 'no valid new mutant'
            out.notes.append(f'{fallback} mutation slot(s) filled with random bodies ({why})')


def _error_text(exc: BaseException) -> str:
    return f'{type(exc).__name__}: {exc}'


class Diffusion(Source):
    """Samples of the generator, asked as the method's row says (label mode, conf, guidance).

    The generator is untrusted: a failing call is retried (generator_retries), and slots it
    leaves unfilled (failure, invalid or repeated bodies) are made by mutation, from a stream
    of their own.
    """
    origin = 'diffusion'
    needs_generator = True

    def __init__(self):
        self.fallback = Mutation(STREAM_FALLBACK)

    def propose(self, n, out, run):
        config, state, method = run.config, run.state, run.config.settings
        seed = int(generation_rng(config.seed, out.generation, STREAM_GENERATOR).integers(2 ** 31))
        report = dict(generation=out.generation, regressor_loss=math.nan, mean_confidence=math.nan,
                      requested=n, returned=0, valid_raw_fraction=math.nan, failed=False, error='')
        errors = []
        for _ in range(1 + config.generator_retries):
            try:
                result = run.generate(run_id=state.run_id, generation=out.generation, history=list(state.history),
                                      seen=frozenset(out.seen), count=n, seed=seed, label_mode=method.label_mode,
                                      binary_top_fraction=config.binary_top_fraction,
                                      use_confidence=method.use_confidence, use_guidance=method.use_guidance,
                                      shape=config.shape, regressor_seed=config.seed)
                bodies = list(result.bodies)
                break
            except Exception as exc:  # any failure of the generator falls back to mutation
                errors.append(_error_text(exc))
        else:
            report.update(failed=True, error='; '.join(errors))
            run.notify('on_generator_report', out.generation, report)
            out.notes.append(f'generator failed {len(errors)} time(s) ({errors[-1]}); N_d made by mutation')
            out.generator_fallback = True
            self.fallback.propose(n, out, run)
            return
        given = 0
        rejected = []
        for body in bodies[:n]:
            try:
                body = check_valid(body, config.shape)
            except InvalidBodyError as exc:
                rejected.append(exc.reason)
                continue
            key = body_hash(body)
            if key in out.seen:
                rejected.append('duplicate')
                continue
            out.add(body, key, self.origin)
            given += 1
        report.update(regressor_loss=float(getattr(result, 'regressor_loss', math.nan)),
                      mean_confidence=float(getattr(result, 'mean_confidence', math.nan)),
                      returned=len(bodies), valid_raw_fraction=float(getattr(result, 'valid_raw_fraction', math.nan)))
        run.notify('on_generator_report', out.generation, report)
        if rejected:
            out.notes.append(f'generator bodies rejected ({", ".join(sorted(set(rejected)))}): {len(rejected)}')
        if given < n:
            out.notes.append(f'{n - given} diffusion slot(s) made by mutation')
            self.fallback.propose(n - given, out, run)


class CppnOffspring(Source):
    """The first n of NEAT's valid new bodies for the generation (one NEAT generation per loop
    generation, fed with the loop's recorded fitness).  A slot NEAT cannot fill (its
    fresh-genome cap was hit) gets a random valid new body, from a stream of its own."""
    origin = 'cppn'

    def __init__(self):
        self.neat: Optional[CppnNeat] = None  # built on first use: NEAT replays itself from the summaries
        self.fallback = RandomBodies(STREAM_CPPN_FALLBACK)

    def propose(self, n, out, run):
        if self.neat is None:
            self.neat = CppnNeat(run.config)
        offers = self.neat.offspring(out.generation, run.state.summaries)
        out.notes.extend(self.neat.notes)
        for offer in offers[:n]:
            if offer.id in out.seen:  # cannot happen (NEAT checks against the same seen set); kept as a guard
                raise RuntimeError(f'cppn-neat offered body {offer.id}, which was already evaluated')
            out.add(offer.body, offer.id, self.origin)
        missing = n - min(n, len(offers))
        if missing:
            self.fallback.propose(missing, out, run)
            out.notes.append(f'{missing} cppn slot(s) filled with random bodies (NEAT gave no valid new body)')


SOURCES = {source.origin: source for source in (Mutation, Diffusion, RandomBodies, CppnOffspring)}
