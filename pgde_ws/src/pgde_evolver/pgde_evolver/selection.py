"""Selection: who survives a generation, and who becomes a parent of a mutant.  No rclpy here.

    environmental selection   (mu + lambda): the best mu of parents and accepted offspring
    parent choice             tournament: the fittest of ``tournament_size`` members drawn
                              with replacement from the population
"""

from __future__ import annotations

from typing import List, Sequence, Tuple


def select(population: Sequence, fitness: Sequence[float], results: Sequence, mu: int) -> Tuple[List, List[float]]:
    """(mu + lambda) environmental selection: the best mu of parents and accepted offspring.

    ``results`` are the generation's EvalResults; a failed one never survives.  Ties keep the
    earlier one (parents before offspring, offspring in evaluation order).
    """
    pool = list(zip(population, fitness)) + [(r.candidate, float(r.fitness)) for r in results if r.ok]
    order = sorted(range(len(pool)), key=lambda i: -pool[i][1])[:mu]
    return [pool[i][0] for i in order], [pool[i][1] for i in order]


def tournament(rng, fitness: Sequence[float], size: int) -> int:
    """Index of the parent: the fittest of ``size`` members drawn with replacement (ties: the lower index)."""
    picks = rng.integers(len(fitness), size=size)
    return int(max(picks, key=lambda i: (fitness[i], -i)))
