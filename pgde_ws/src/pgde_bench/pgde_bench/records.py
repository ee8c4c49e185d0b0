"""A finished run as the report sees it, read from its bag alone: :class:`RunRecord`, and the runs of a bench."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from pgde_evolver.methods import METHODS

from . import stats
from .presets import SIMULATOR_VERSION_KEY

TITLES = {name: method.title for name, method in METHODS.items()}



@dataclass
class RunRecord:
    best: float                 # best fitness of the final population
    curve: np.ndarray           # best-so-far fitness after each evaluation (NaN before the first success)
    generations: List[int]
    p_m: List[float]            # p_m used in each generation
    wall_s: float
    evaluations: int
    budget: int
    failed: int                 # failed evaluations
    init_best: float = math.nan  # best of the initial population (the same for every method of a seed)
    best_origin: str = ''       # operator that made the final best body: init, mutation, diffusion, random, cppn
    new_best: Dict[str, int] = field(default_factory=dict)  # offspring that raised the best-so-far, by origin
    n_d: float = math.nan       # diffusion offspring a generation (N_d as allocated), mean over generations >= 1
    confidence: float = math.nan  # mean over generations of the generator's mean confidence (eq. 6)
    regressor_loss: float = math.nan  # mean over generations of the regressor's loss (eq. 4)
    generator_failures: int = 0
    simulator: str = ''         # the simulator's fingerprint recorded in the bag ('' when none was)
    best_body: Optional[np.ndarray] = None  # the final best body (None when no evaluation succeeded)

    @property
    def complete(self) -> bool:
        return self.evaluations >= self.budget

    @property
    def auc(self) -> float:
        return stats.area_under_curve(self.curve, self.budget)


def record_of(bag: Path) -> Optional[RunRecord]:
    from pgde_evolver.bag import BagError, read_run
    try:
        contents = read_run(bag)
    except BagError:
        return None
    s = contents.summaries
    if not s:
        return None
    results = [r for g in s for r in g.offspring]
    values = [r.fitness if r.ok else math.nan for r in results]
    curve = np.fmax.accumulate(np.array(values, dtype=float)) if values else np.zeros(0)
    init = s[0].offspring
    top, new_best = max((r.fitness for r in init if r.ok), default=-math.inf), {}
    for r in results[len(init):]:  # offspring after the initial population, in evaluation order
        if r.ok and r.fitness > top:
            new_best[r.candidate.origin] = new_best.get(r.candidate.origin, 0) + 1
            top = r.fitness
    reports = list(contents.reports.values())

    def mean_of(key):
        v = [float(x.get(key, math.nan)) for x in reports if not x.get('failed')]
        v = [x for x in v if math.isfinite(x)]
        return float(np.mean(v)) if v else math.nan

    return RunRecord(best=float(s[-1].best_fitness), curve=curve, generations=[g.index for g in s],
                     p_m=[g.p_m for g in s], wall_s=float(s[-1].wall_time_s), evaluations=s[-1].evaluations_used,
                     budget=int(contents.parameters.get('budget', s[-1].budget)),
                     failed=sum(not r.ok for r in results), init_best=float(s[0].best_fitness),
                     best_origin=s[-1].best.origin if s[-1].best is not None else '', new_best=new_best,
                     n_d=float(np.mean([g.n_d for g in s[1:]])) if len(s) > 1 else math.nan,
                     confidence=mean_of('mean_confidence'), regressor_loss=mean_of('regressor_loss'),
                     generator_failures=sum(1 for x in reports if x.get('failed')),
                     simulator=contents.versions.get(SIMULATOR_VERSION_KEY, ''),
                     best_body=np.asarray(s[-1].best.body) if s[-1].best is not None else None)


def collect(out: Path, specs) -> Dict[tuple, RunRecord]:
    """(task, label, seed) -> RunRecord of every finished run of ``specs`` found under ``out``."""
    records = {}
    for spec in specs:
        bag = spec.bag_path(out)
        rec = record_of(bag) if bag.is_file() else None
        if rec is not None and rec.complete:
            records[(spec.task, spec.label, spec.seed)] = rec
    return records


def cell_values(records, task, label, metric='best') -> List[float]:
    """The metric (a METRICS key) of each run of the cell, seeds ascending."""
    return [getattr(records[k], metric) for k in sorted(k for k in records if k[0] == task and k[1] == label)]



def title(label: str) -> str:
    """A method's name in tables and plots."""
    return TITLES.get(label, label)
