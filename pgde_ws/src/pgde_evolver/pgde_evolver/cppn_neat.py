"""CPPN-NEAT as an offspring source of the one evolution loop (method ``cppn-neat``).

EvoGym's CPPN-NEAT baseline (examples/cppn_neat, the paper's "default EvoGym configuration"):
neat-python evolves CPPN genomes; a body is the CPPN queried at every voxel (row x, column y,
distance d to the grid centre; each node has its own bias) with the voxel type the argmax of
its 5 outputs (empty, rigid, soft, horizontal, vertical actuator).  Genomes whose body is
invalid (disconnected, no actuator) or already seen are replaced by fresh genomes before
anything is evaluated, as EvoGym's constraint check does.

How the loop drives it (sources.CppnOffspring, generation g >= 1 of a cppn-neat run):

    CppnNeat.offspring(g, summaries)   -> the valid, new bodies of NEAT generation g - 1
        g == 1: NEAT's initial genome population (pop_size = offspring_per_generation)
        g >= 2: fitness of generation g-1's genomes from the loop's recorded evaluations,
                NEAT reproduction (speciation, stagnation, crossover, mutation), speciation
        then the constraint pass: invalid / duplicate genomes replaced by fresh genomes
        (at most CPPN_FRESH_GENOMES per generation), species recomputed
    the loop evaluates the first n of them (n = the generation's offspring count); a slot
    left empty (the cap was hit) gets a random valid body (origin "random", noted).

NEAT's state is a pure function of (run seed, the recorded fitness of earlier generations'
offspring): each NEAT step runs with Python's global ``random`` (which neat-python uses)
seeded from ``SeedSequence([seed, g, STREAM_CPPN])`` and restored afterwards.  Nothing of
NEAT is recorded; a resumed run (or a fresh CppnNeat) rebuilds it by replaying the steps
with the fitness in the bag, checking that each replayed generation gives the recorded
bodies - no evaluation is redone.

Genomes that get no trusted fitness from the loop (a failed evaluation, or offered beyond a
short last generation's count) get the worst fitness of their NEAT generation (the lowest
accepted fitness among its genomes, 0.0 if none), so they rarely become parents without
stretching NEAT's fitness range.  Invalid and duplicate bodies never reach the evaluator and
cost no evaluation.
"""

from __future__ import annotations

import os
import random
import tempfile
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

import numpy as np

from pgde_core import InvalidBodyError, body_hash, check_valid

from .streams import STREAM_CPPN  # the per-generation seed of NEAT's random

# ---------------------------------------------------------------------------------------------
# Constants of the method (one place).

# CPPN inputs, in this order: row index x, column index y (integers, as EvoGym's
# get_cppn_input), Euclidean distance d of the voxel to the grid centre.  Bias: NEAT's node bias.
CPPN_INPUTS = ('x', 'y', 'd')
# CPPN outputs: one per voxel type (EvoGym's order: empty, rigid, soft, h-actuator, v-actuator);
# the voxel type is the argmax (first on ties).
CPPN_OUTPUTS = ('empty', 'rigid', 'soft', 'h_actuator', 'v_actuator')
# Fresh genomes tried per generation to replace invalid or duplicate ones (EvoGym retries
# without limit; a cap keeps a degenerate configuration from hanging the run).
CPPN_FRESH_GENOMES = 1000

# neat-python's configuration: EvoGym's examples/cppn_neat/neat.cfg, except pop_size, which is
# the loop's offspring_per_generation (one NEAT generation = one loop generation), and the
# sections neat.cfg leaves empty, spelt out with neat-python's defaults (2.0 wants them).
NEAT_CONFIG: Dict[str, Dict[str, object]] = {
    'NEAT': dict(fitness_criterion='max', fitness_threshold=0, no_fitness_termination=True,
                 pop_size=None, reset_on_extinction=True),
    'DefaultGenome': dict(
        num_inputs=len(CPPN_INPUTS), num_hidden=1, num_outputs=len(CPPN_OUTPUTS),
        initial_connection='partial_direct 0.5', feed_forward=True,
        compatibility_disjoint_coefficient=1.0, compatibility_weight_coefficient=0.6,
        conn_add_prob=0.2, conn_delete_prob=0.2, node_add_prob=0.2, node_delete_prob=0.2,
        activation_default='sigmoid', activation_options='sigmoid', activation_mutate_rate=0.0,
        aggregation_default='sum', aggregation_options='sum', aggregation_mutate_rate=0.0,
        bias_init_mean=0.0, bias_init_stdev=1.0, bias_replace_rate=0.1, bias_mutate_rate=0.7,
        bias_mutate_power=0.5, bias_max_value=30.0, bias_min_value=-30.0,
        response_init_mean=1.0, response_init_stdev=0.0, response_replace_rate=0.0,
        response_mutate_rate=0.0, response_mutate_power=0.0, response_max_value=30.0,
        response_min_value=-30.0,
        weight_max_value=30, weight_min_value=-30, weight_init_mean=0.0, weight_init_stdev=1.0,
        weight_mutate_rate=0.8, weight_replace_rate=0.1, weight_mutate_power=0.5,
        enabled_default=True, enabled_mutate_rate=0.01),
    'DefaultSpeciesSet': dict(compatibility_threshold=3.0),
    'DefaultStagnation': dict(species_fitness_func='mean', max_stagnation=15, species_elitism=0),
    'DefaultReproduction': dict(elitism=0, survival_threshold=0.2, min_species_size=1),
}


def neat_config_text(pop_size: int) -> str:
    """The neat-python config file (INI) for a NEAT population of ``pop_size`` genomes."""
    lines = []
    for section, values in NEAT_CONFIG.items():
        lines.append(f'[{section}]')
        for name, value in values.items():
            if name == 'pop_size':
                value = pop_size
            if isinstance(value, bool):
                value = 'True' if value else 'False'
            lines.append(f'{name} = {value}')
        lines.append('')
    return '\n'.join(lines)


def make_neat_config(pop_size: int):
    """neat.Config from :data:`NEAT_CONFIG` (neat-python reads only files: a temporary one)."""
    import neat
    fd, path = tempfile.mkstemp(prefix='pgde-neat-', suffix='.cfg')
    try:
        with os.fdopen(fd, 'w') as f:
            f.write(neat_config_text(pop_size))
        return neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                           neat.DefaultStagnation, path)
    finally:
        os.unlink(path)


# ---------------------------------------------------------------------------------------------
# neat-python draws from Python's global ``random``: each NEAT step runs with it seeded, and
# the caller's random state is put back afterwards.  The lock keeps two runs in one process
# (threads) from interleaving their NEAT steps; other code using ``random`` in another thread
# during a step would still see (and shift) the seeded stream - nothing in PGDE does.

_RANDOM_LOCK = threading.Lock()


@contextmanager
def seeded_random(seed: int):
    with _RANDOM_LOCK:
        saved = random.getstate()
        random.seed(seed)
        try:
            yield
        finally:
            random.setstate(saved)


def generation_seed(run_seed: int, generation: int) -> int:
    """Seed of NEAT's random for the step that makes loop generation ``generation``'s genomes."""
    return int(np.random.SeedSequence([run_seed, generation, STREAM_CPPN]).generate_state(2, np.uint64)[0])


# ---------------------------------------------------------------------------------------------
# Decoding a CPPN genome to a body.

def cppn_inputs(shape) -> np.ndarray:
    """(rows*cols, 3) array of (x, y, d) per voxel, row-major (EvoGym's get_cppn_input)."""
    rows, cols = shape
    x, y = np.meshgrid(np.arange(rows), np.arange(cols), indexing='ij')
    x, y = x.ravel().astype(float), y.ravel().astype(float)
    cx, cy = (rows - 1) / 2.0, (cols - 1) / 2.0
    d = np.sqrt((x - cx) ** 2 + (y - cy) ** 2)
    return np.stack([x, y, d], axis=1)


def decode(genome, neat_config, shape) -> np.ndarray:
    """The body a CPPN genome draws: argmax of the 5 outputs at every voxel (uint8, ``shape``).

    Always a grid of the right shape with values 0..4; it may be an invalid body.
    """
    import neat
    net = neat.nn.FeedForwardNetwork.create(genome, neat_config)
    outputs = np.array([net.activate(list(p)) for p in cppn_inputs(shape)], dtype=float)
    return outputs.argmax(axis=1).astype(np.uint8).reshape(shape)


# ---------------------------------------------------------------------------------------------
# NEAT, one loop generation at a time.

@dataclass
class Offer:
    """A genome's valid new body, offered to the loop for evaluation."""
    genome_key: int
    body: np.ndarray
    id: str


class CppnNeatMismatch(RuntimeError):
    """Replaying NEAT did not give the bodies the bag records (another neat-python, another config)."""


class CppnNeat:
    """NEAT's state for one run (``config``: the loop's EvolutionConfig).

    ``generation`` is the loop generation whose genomes NEAT holds (0: none made yet).
    """

    def __init__(self, config):
        self.config = config
        self.shape = tuple(config.shape)
        self.pop_size = int(config.offspring_per_generation)
        self.neat_config = make_neat_config(self.pop_size)
        self.generation = 0
        self.population: Dict[int, object] = {}
        self.species = None
        self.reproduction = None
        self.offers: List[Offer] = []
        self.notes: List[str] = []

    # -- the loop's entry point ---------------------------------------------------------------

    def offspring(self, generation: int, summaries: Sequence) -> List[Offer]:
        """The offers for loop ``generation`` (>= 1), given the complete summaries 0..generation-1.

        Replays from the start when this object is not at ``generation - 1`` (a resumed run,
        or a caller that skipped a generation); each replayed generation is checked against
        the bodies the summaries record.
        """
        if generation < 1 or len(summaries) < generation:
            raise ValueError(f'cppn-neat generation {generation} needs summaries 0..{generation - 1} '
                             f'({len(summaries)} given)')
        if self.generation != generation - 1:
            self._reset()
            for g in range(1, generation):
                offers = self._advance(summaries)
                recorded = [r.candidate.id for r in summaries[g].offspring if r.candidate.origin == 'cppn']
                if [o.id for o in offers[:len(recorded)]] != recorded:
                    raise CppnNeatMismatch(
                        f'replaying NEAT does not give the recorded cppn bodies of generation {g} '
                        '(recorded with another neat-python version or NEAT configuration?)')
        return self._advance(summaries)

    # -- one NEAT step ------------------------------------------------------------------------

    def _reset(self):
        self.neat_config = make_neat_config(self.pop_size)  # fresh node indexer, innovation numbers
        self.generation, self.population, self.species, self.reproduction = 0, {}, None, None
        self.offers = []

    def _advance(self, summaries) -> List[Offer]:
        import neat
        g = self.generation + 1
        seen = {r.candidate.id for s in summaries[:g] for r in s.offspring}
        cfg = self.neat_config
        self.notes = []
        with seeded_random(generation_seed(self.config.seed, g)):
            if g == 1:
                pop = neat.Population(cfg)  # its own random.seed only when cfg.seed is set (it is not)
                self.reproduction, self.species, self.population = pop.reproduction, pop.species, pop.population
            else:
                self._assign_fitness(summaries[g - 1])
                self.population = self.reproduction.reproduce(cfg, self.species, cfg.pop_size, g - 2)
                if not self.species.species:  # complete extinction: reset_on_extinction (EvoGym: True)
                    self.notes.append('NEAT population extinct: restarted from fresh genomes')
                    self.population = self.reproduction.create_new(cfg.genome_type, cfg.genome_config,
                                                                   cfg.pop_size)
                self.species.speciate(cfg, self.population, g - 1)
            self.offers = self._constraint_pass(seen, g - 1)
        self.generation = g
        return list(self.offers)

    def _assign_fitness(self, summary):
        """Fitness of the genomes offered for ``summary``'s generation, from its recorded results."""
        trusted = {r.candidate.id: float(r.fitness) for r in summary.offspring
                   if r.ok and r.candidate.origin == 'cppn'}
        values = {o.genome_key: trusted[o.id] for o in self.offers if o.id in trusted}
        worst = min(values.values(), default=0.0)
        for key, genome in self.population.items():
            genome.fitness = values.get(key, worst)

    def _constraint_pass(self, seen, neat_generation) -> List[Offer]:
        """Keep the genomes whose body is valid and new; replace the others by fresh genomes.

        EvoGym's Population.run: rejected genomes are dropped and fresh ones (create_new) drawn
        until the population is full again - here at most CPPN_FRESH_GENOMES of them - then
        the population is speciated again.  Returns the offers in genome-key order.
        """
        cfg = self.neat_config
        taken = set(seen)
        kept: Dict[int, object] = {}
        offers: List[Offer] = []
        rejected = {'invalid': 0, 'duplicate': 0}

        def consider(genomes):
            for key in sorted(genomes):
                body = body_of_genome(genomes[key], cfg, self.shape)
                if body is None:
                    rejected['invalid'] += 1
                    continue
                body_id = body_hash(body)
                if body_id in taken:
                    rejected['duplicate'] += 1
                    continue
                taken.add(body_id)
                kept[key] = genomes[key]
                offers.append(Offer(key, body, body_id))

        consider(self.population)
        fresh = 0
        while len(kept) < cfg.pop_size and fresh < CPPN_FRESH_GENOMES:
            count = min(cfg.pop_size - len(kept), CPPN_FRESH_GENOMES - fresh)
            fresh += count
            consider(self.reproduction.create_new(cfg.genome_type, cfg.genome_config, count))
        if fresh:
            self.notes.append(f'CPPN bodies rejected: {rejected["invalid"]} invalid, {rejected["duplicate"]} '
                              f'duplicate; {fresh} fresh genome(s) drawn')
        if len(kept) < cfg.pop_size:
            self.notes.append(f'only {len(kept)} of {cfg.pop_size} genomes give a valid new body '
                              f'after {fresh} fresh genomes')
        self.population = kept
        # neat-python's speciate gives every existing species one representative and fails when
        # there are fewer genomes than species (only possible when the cap above was hit): the
        # species beyond the genome count (highest ids) die out first.
        for sid in sorted(self.species.species)[len(kept):]:
            del self.species.species[sid]
        self.species.speciate(cfg, kept, neat_generation)
        return offers


def body_of_genome(genome, neat_config, shape) -> Optional[np.ndarray]:
    """The valid body a genome draws, or None when that body is invalid."""
    try:
        return check_valid(decode(genome, neat_config, shape), shape)
    except InvalidBodyError:
        return None


__all__ = ['CPPN_FRESH_GENOMES', 'CPPN_INPUTS', 'CPPN_OUTPUTS', 'NEAT_CONFIG', 'CppnNeat', 'CppnNeatMismatch',
           'Offer', 'body_of_genome', 'cppn_inputs', 'decode', 'generation_seed', 'make_neat_config',
           'neat_config_text', 'seeded_random']
