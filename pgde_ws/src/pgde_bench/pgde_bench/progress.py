"""The bench's progress lines: how long a run took (the evolver's own H:MM:SS), and how long the bench has left."""

from __future__ import annotations

import math
from typing import Sequence

from pgde_evolver.loop import fmt_duration

__all__ = ['eta_seconds', 'fmt_duration']


def eta_seconds(finished: Sequence[dict], evaluations_left: Sequence[int], workers: int) -> float:
    """Time left: the finished runs' seconds per evaluation x the evaluations the unfinished runs have
    left / the runs at once.  Per evaluation, not per run: the presets' budgets differ by task, and a
    resumed run's wall time covers only its own part.  The runs in progress count whole, so it errs
    long by at most one run's share per worker.  Elapsed / runs done would count the first runs'
    parallel start twice.  Failed runs say nothing of the rate; NaN until a run has evaluated."""
    timed = [i for i in finished if not i['error'] and i['evaluations'] > 0]
    if not timed:
        return math.nan
    per_evaluation = sum(i['wall_s'] for i in timed) / sum(i['evaluations'] for i in timed)
    return per_evaluation * sum(evaluations_left) / max(1, min(workers, len(evaluations_left)))

