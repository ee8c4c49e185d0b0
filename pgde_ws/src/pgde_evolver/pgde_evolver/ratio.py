"""The adaptive mutation-diffusion ratio (paper, section III-C), and the ratio rules of the methods.

    b(g)     = best fitness of the population at generation g                     (eq. 9)
    Delta(g) = b(g) - b(g-k)                   for g >= k                         (eq. 10)
    p_m(g+1) = max(p_min, p_m(g) - eta)  if Delta(g) < epsilon
               min(p_max, p_m(g) + eta)  otherwise;  unchanged while g < k        (eq. 11)
    N_m = floor(N p_m),  N_d = N - N_m                                            (eq. 12)

A method names one rule for p_m: AdaptiveRatio (eq. 11), FixedRatio (p_m stays), or NoRatio
for the methods whose offspring are neither mutants nor diffusion samples (random search,
CPPN-NEAT): their p_m is NaN, "none", in every record.  No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Optional, Sequence, Tuple


def best_fitness(population_fitness: Sequence[float]) -> float:
    """b(g): the best fitness of the population (eq. 9); NaN for an empty population."""
    return max(population_fitness, default=math.nan)


def window_delta(best_history: Sequence[float], g: int, k: int) -> float:
    """Delta(g) = b(g) - b(g-k) (eq. 10); NaN while g < k."""
    return float(best_history[g] - best_history[g - k]) if g >= k else math.nan


def adapt(p_m: float, delta: float, g: int, config) -> float:
    """p_m(g+1) from p_m(g) and Delta(g) (eq. 11).

    Unchanged while g < k.  A NaN Delta (no accepted fitness in the window) counts as
    stagnation.  The result is rounded to 12 decimals so that repeated +-eta steps land on the
    exact grid (0.1 + 0.2 is not 0.3 in binary).
    """
    if g < config.window:
        return p_m
    if delta >= config.epsilon:
        return min(config.p_max, round(p_m + config.eta, 12))
    return max(config.p_min, round(p_m - config.eta, 12))


def allocate(n: int, p_m: float) -> Tuple[int, int]:
    """N_m = floor(N p_m), N_d = N - N_m (eq. 12)."""
    n_m = min(n, int(math.floor(n * p_m + 1e-9)))
    return n_m, n - n_m


@dataclass(frozen=True)
class FixedRatio:
    """p_m stays at ``p_m`` (None: the run's p_m0) for the whole run."""
    p_m: Optional[float] = None
    adaptive: ClassVar[bool] = False

    def initial_p_m(self, config) -> float:
        return float(config.p_m0 if self.p_m is None else self.p_m)

    def next_p_m(self, p_m: float, delta: float, g: int, config) -> float:
        return p_m

    def split(self, n: int, p_m: float) -> Tuple[int, int]:
        """(N_m, N_d) of a generation of n offspring (eq. 12)."""
        return allocate(n, p_m)


@dataclass(frozen=True)
class AdaptiveRatio(FixedRatio):
    """p_m starts as a fixed ratio does and then follows eq. 11."""
    adaptive: ClassVar[bool] = True

    def next_p_m(self, p_m: float, delta: float, g: int, config) -> float:
        return adapt(p_m, delta, g, config)


@dataclass(frozen=True)
class NoRatio:
    """No mutation share: p_m is NaN and N_m = N_d = 0 (the method's one source makes all N)."""
    adaptive: ClassVar[bool] = False

    def initial_p_m(self, config) -> float:
        return math.nan

    def next_p_m(self, p_m: float, delta: float, g: int, config) -> float:
        return math.nan

    def split(self, n: int, p_m: float) -> Tuple[int, int]:
        return 0, 0


def p_m_text(p_m: float) -> str:
    """p_m as the tables and progress lines print it: two decimals, "none" without a ratio (NaN)."""
    return 'none' if math.isnan(p_m) else f'{p_m:.2f}'
