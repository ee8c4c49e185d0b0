"""How a bench was made, for the report's header: the commit, the machine, the generator prior and settings,
and the simulator(s) its runs were evaluated by."""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
from pathlib import Path

from pgde_evolver.loop import cpu_model

def git_commit() -> str:
    """HEAD of the checkout this module runs from (when the report is written), and which of its
    tracked source files under pgde_ws/src differ from HEAD.  The module usually runs from
    pgde_ws/install, which git ignores, so the source tree is named from the checkout's top."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(['git', '-C', str(here), 'rev-parse', 'HEAD'], capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(here), 'status', '--porcelain', '--untracked-files=no',
                                '--', ':/pgde_ws/src'], capture_output=True, text=True, timeout=10).stdout.split('\n')
    except (OSError, subprocess.SubprocessError):
        head = ''
    if not head:
        return 'unknown (not run from a git checkout)'
    changed = [line[3:] for line in dirty if line.strip()]
    return head + (f' with uncommitted changes in {", ".join(changed)}' if changed else '')


def machine() -> str:
    return (f'{platform.system()} {platform.machine()}, {os.cpu_count()} CPU(s) ({cpu_model()}), '
            f'Python {platform.python_version()}')


def generator_text(settings) -> str:
    if not settings:
        return 'the defaults of pgde_generator.generator.GuidanceConfig'
    return ', '.join(f'{k}={v}' for k, v in settings.items()) + ' (the rest GuidanceConfig\'s defaults)'


def simulator_text(records) -> str:
    """The simulator(s) the finished runs were evaluated by.  Methods are compared within a task, so each task's
    runs must share one: tasks of different simulators are named task by task, two within a task said loudly."""
    counts = {}
    for (task, _, _), rec in records.items():
        per_task = counts.setdefault(task, {})
        name = rec.simulator or 'not recorded'
        per_task[name] = per_task.get(name, 0) + 1
    names = {name for per_task in counts.values() for name in per_task}
    if len(names) <= 1:
        return next(iter(names), 'no finished run')
    mixed = [task for task, per_task in counts.items() if len(per_task) > 1]
    text = '; '.join(f'{task}: ' + ', '.join(f'{n} runs by {name}' for name, n in sorted(per_task.items()))
                     for task, per_task in sorted(counts.items()))
    if mixed:
        return f'MIXED within {", ".join(sorted(mixed))}, these runs do not compare: {text}'
    return f'one per task (each table compares runs of one simulator): {text}'


def prior_text(weights) -> str:
    """Which generator prior the diffusion runs used: path, sha256 prefix, and its recipe's steps."""
    import hashlib
    try:
        if weights is None:
            from pgde_generator.prior import WEIGHTS_NAME, shipped_weights_dir
            weights = shipped_weights_dir() / WEIGHTS_NAME
        path = Path(weights)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:12]
    except (ImportError, OSError):
        return f'{weights} (not readable now)'
    text = f'{path} (sha256 {digest}'
    recipe = path.with_suffix('.json')
    try:
        training = json.loads(recipe.read_text()).get('training', {})
        text += f', pretrained {training.get("steps")} steps, final loss {training.get("final_loss", math.nan):.4f}'
    except (OSError, ValueError, AttributeError, TypeError):
        pass
    return text + ')'

