"""Bench presets (params/bench-*.yaml) and the runs they ask for: one RunSpec and one EvolutionConfig per run.

Shared by the bench (which runs them) and its report (which names the cells and reads a sweep
point's settings back).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import yaml

from pgde_evolver.config import METHODS, EvolutionConfig

from .share import share_file

PRESETS = ('quick', 'standard', 'ppo-small', 'paper')
TASK_PREFIX = 'pgde/'
# A bench run records among its bag's versions its generator settings (GuidanceConfig, as JSON) under
# this key, and the simulator that evaluated it (pgde_evaluator.evaluation.simulator_fingerprint) under that.
GENERATOR_VERSION_KEY = 'bench_generator'
SIMULATOR_VERSION_KEY = 'bench_simulator'


def preset_path(name: str) -> Path:
    """params/bench-<name>.yaml (installed share dir, else the source tree), or a path to a YAML file."""
    if name not in PRESETS:
        return Path(name)
    file = f'params/bench-{name}.yaml'
    return share_file(file, Path(__file__).resolve().parent.parent / file)


PRESET_KEYS = {'base', 'seeds', 'budget', 'evaluator', 'evolution', 'workers', 'comparison', 'ablation', 'sweep_pm',
               'sweep_eps_eta', 'generator'}


def _read_preset(name: str, seen: tuple = ()) -> dict:
    """The preset's mapping, with ``base:`` resolved: the base preset (a preset's name, or a YAML path
    relative to this file) with each top-level key that this file gives replaced whole."""
    path = preset_path(name)
    if not path.is_file():
        raise ValueError(f'no preset {name!r}: {path} is not a file (presets: {", ".join(PRESETS)} or a YAML path)')
    if path.resolve() in seen:
        raise ValueError(f'{path}: its base presets lead back to it ({" -> ".join(str(s) for s in seen)})')
    preset = yaml.safe_load(path.read_text()) or {}
    if not isinstance(preset, dict):
        raise ValueError(f'{path}: a preset is a YAML mapping')
    unknown = sorted(set(preset) - PRESET_KEYS)
    if unknown:
        raise ValueError(f'{path}: unknown preset key(s) {", ".join(unknown)}; known: {", ".join(sorted(PRESET_KEYS))}')
    if 'base' not in preset:
        return preset
    base = str(preset.pop('base'))
    base_name = base if base in PRESETS or Path(base).is_absolute() else str(path.parent / base)
    return {**_read_preset(base_name, seen + (path.resolve(),)), **preset}


def load_preset(name: str) -> dict:
    path = preset_path(name)
    preset = _read_preset(name)
    for group in ('comparison', 'ablation'):
        for key in ('tasks', 'methods'):
            preset.setdefault(group, {}).setdefault(key, [])
        for m in preset[group]['methods']:
            if m not in METHODS:
                raise ValueError(f'{path}: {group} method {m!r} unknown; known: {", ".join(METHODS)}')
    preset['source'] = str(path)
    return preset


def generator_settings(preset: dict, overrides: Sequence[str] = ()) -> dict:
    """The generator's settings for every run: the preset's ``generator:`` mapping (fields of
    pgde_generator's GuidanceConfig, e.g. ``lam``, ``t_thresh``), then ``overrides`` ('KEY=VALUE').

    Checked by building the GuidanceConfig (unknown names and bad values raise ValueError); {} when
    nothing is set, and then torch is not imported.
    """
    if not isinstance(preset.get('generator') or {}, dict):
        raise ValueError(f'{preset.get("source", "preset")}: generator: is a mapping of GuidanceConfig fields')
    settings = dict(preset.get('generator') or {})
    for item in overrides:
        key, sep, value = item.partition('=')
        if not sep or not key:
            raise ValueError(f'--generator takes KEY=VALUE, got {item!r}')
        settings[key.strip()] = yaml.safe_load(value)
    if not settings:
        return {}
    from pgde_generator.generator import GuidanceConfig
    known = {f.name: f for f in dataclasses.fields(GuidanceConfig)}
    unknown = sorted(set(settings) - set(known))
    if unknown:
        raise ValueError(f'unknown generator setting(s) {", ".join(unknown)}; known: {", ".join(known)}')
    for key, value in settings.items():  # a value of the field's own type (ints stay ints, 60 -> 60.0)
        kind = type(getattr(GuidanceConfig(), key))
        if kind is bool and not isinstance(value, bool) or kind is not bool and isinstance(value, bool):
            raise ValueError(f'generator setting {key}: expected {kind.__name__}, got {value!r}')
        try:
            settings[key] = kind(value)
        except (TypeError, ValueError):
            raise ValueError(f'generator setting {key}: expected {kind.__name__}, got {value!r}') from None
    GuidanceConfig(**settings)  # its own range checks
    return dict(sorted(settings.items()))


def task_id(task: str) -> str:
    return task if task.startswith(TASK_PREFIX) else TASK_PREFIX + task


def short_task(task: str) -> str:
    return task[len(TASK_PREFIX):] if task.startswith(TASK_PREFIX) else task


@dataclass(frozen=True)
class RunSpec:
    """One run: ``label`` names the bag folder (a method, or a method with overridden parameters)."""
    task: str           # short name, e.g. 'Walker-v0'
    label: str
    method: str
    seed: int
    overrides: tuple = ()   # ((parameter, value), ...) on top of the preset's evolution settings
    groups: tuple = ('comparison',)  # every part of the bench that asks for this run (Table I, II, sweeps)

    def bag_path(self, out: Path) -> Path:
        return Path(out) / self.task / self.label / f'seed{self.seed}.mcap'


def budget_for(preset: dict, task: str) -> int:
    budget = preset.get('budget', {})
    if isinstance(budget, int):
        return budget
    return int(budget.get(task, budget.get('default', EvolutionConfig.budget)))


def run_config(preset: dict, spec: RunSpec, out: Path) -> EvolutionConfig:
    evaluator = preset.get('evaluator', {})
    values = dict(preset.get('evolution') or {})
    values.update(dict(spec.overrides))
    values.update(method=spec.method, task=task_id(spec.task), seed=int(spec.seed),
                  budget=budget_for(preset, spec.task), train_steps=int(evaluator.get('steps') or 0),
                  run_id=f'{spec.label}-{spec.task}-s{spec.seed}',
                  record_dir=str(spec.bag_path(out).parent))
    return EvolutionConfig.from_dict(values)


def _fmt_value(v: float) -> str:
    return f'{v:g}'


def sweep_label(base: str, overrides: Dict[str, float], defaults: EvolutionConfig) -> str:
    """Label of a sweep run; a point equal to the base method's own settings is that method's run."""
    changed = {k: v for k, v in overrides.items() if not math.isclose(float(v), float(getattr(defaults, k)))}
    if not changed:
        return base
    names = {'p_m0': 'pm', 'epsilon': 'eps', 'eta': 'eta'}
    return 'pgde-' + '-'.join(f'{names[k]}{_fmt_value(v)}' for k, v in overrides.items())


def run_specs(preset: dict, methods: Optional[Sequence[str]] = None, tasks: Optional[Sequence[str]] = None,
              seeds: Optional[Sequence[int]] = None, sweep_pm: Optional[Sequence[float]] = None,
              sweep_eps_eta: bool = False) -> List[RunSpec]:
    """Every run the preset (and the filters, and the sweep options) asks for, without repeats.

    Seed-major order, so a bench stopped early has whole seeds of every method.
    """
    seeds = list(seeds if seeds is not None else preset.get('seeds', [0]))
    keep_task = (lambda t: True) if not tasks else (lambda t: short_task(t) in {short_task(x) for x in tasks})
    keep_method = (lambda m: True) if not methods else (lambda m: m in methods)
    defaults = EvolutionConfig.from_dict(dict(preset.get('evolution') or {}))
    cells = []  # (task, label, method, overrides, group)
    for group in ('comparison', 'ablation'):
        for task in preset[group]['tasks']:
            for m in preset[group]['methods']:
                if keep_task(task) and keep_method(m):
                    cells.append((short_task(task), m, m, (), group))
    if sweep_pm:
        for task in (preset.get('sweep_pm') or {}).get('tasks', preset['ablation']['tasks']):
            for p in sweep_pm:
                label = sweep_label('pgde-fixed-ratio', {'p_m0': p}, defaults)
                if keep_task(task):
                    cells.append((short_task(task), label, 'pgde-fixed-ratio', (('p_m0', float(p)),), 'sweep_pm'))
    if sweep_eps_eta:
        grid = preset.get('sweep_eps_eta') or {}
        for task in grid.get('tasks', []):
            for eps in grid.get('epsilon', []):
                for eta in grid.get('eta', []):
                    over = {'epsilon': float(eps), 'eta': float(eta)}
                    if keep_task(task):
                        cells.append((short_task(task), sweep_label('pgde', over, defaults), 'pgde',
                                      tuple(over.items()), 'sweep_eps_eta'))
    specs, known = [], {}
    for seed in seeds:
        for task, label, method, over, group in cells:
            key = (task, label, seed)
            if key not in known:
                known[key] = len(specs)
                specs.append(RunSpec(task, label, method, int(seed), over, (group,)))
            elif group not in specs[known[key]].groups:  # the same run asked by two groups is run once
                first = specs[known[key]]
                specs[known[key]] = dataclasses.replace(first, groups=first.groups + (group,))
    return specs
