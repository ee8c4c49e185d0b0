"""The bench's progress lines: how long a run took, and how long the bench has left."""

from __future__ import annotations

import math
from typing import Sequence


def fmt_duration(seconds: float) -> str:
    """H:MM:SS, or '?' for a time not known (NaN)."""
    if not math.isfinite(seconds):
        return '?'
    seconds = int(round(seconds))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}'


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

