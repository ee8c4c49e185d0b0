"""OffspringGenerator: one request of the generate_offspring contract, in plain Python.

Per request: (1) bring the run's preference regressor up to date with the
evaluated batches it carries (eq. 1-4, preference.py), (2) draw bodies from the
DDPM prior with confidence-aware guidance (eq. 5-8, guidance.py), (3) decode,
repair invalid ones with pgde_core.repair, drop duplicates of ``seen``, of every
body in ``history`` and of each other, until ``count`` bodies are found.

The regressor state of a run is a cache.  Training on batch i of ``history``
uses a seed derived only from (regressor_seed, i), starting from parameters
seeded by regressor_seed (the evolver sends its run seed: run_id names a run and
carries its start time, so seeding from it would make two runs of one seed and
config differ), so the state after n batches is a function of the first n batches only;
the generator keeps a snapshot after each batch (keyed by a fingerprint of the
batch and its labelling) and replays whatever it has not trained on.  Sampling
uses ``seed`` only.  A request's answer is therefore a pure function of the
request (given the same torch thread count), whichever generator serves it.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Iterable, List, Optional, Sequence, Tuple

import numpy as np
import torch

from pgde_core import InvalidBodyError, as_body, body_hash, check_valid, is_valid, repair

from .diffusion import decode, encode, sample
from .guidance import ConfidenceGuide, confidence
from .model import PreferenceRegressor
from .preference import LABEL_MODES, preference_targets, train_regressor
from .prior import load_prior

MAX_COUNT = 256
# Samples drawn per round: the missing count times this, plus a few, so that one
# round nearly always suffices (repair fails only on an all-empty grid).
OVERSAMPLE = 1.25
OVERSAMPLE_EXTRA = 4
# CDMEO baseline: fraction of the batch labelled 1 (a median split: balanced classes).
DEFAULT_BINARY_TOP_FRACTION = 0.5
# Where reverse diffusion starts: 'noise' is the paper's x_T ~ N(0, I); 'elite' (a deviation, off by
# default) noises one of the ELITE_POOL best bodies evaluated so far to step start_t and denoises it.
START_MODES = ('noise', 'elite')
# The paper's population size: with (mu + lambda) selection the population is the best bodies so far.
ELITE_POOL = 10


class GeneratorError(ValueError):
    """A request the generator cannot serve; the message says why."""


@dataclass(frozen=True)
class GuidanceConfig:
    """Guidance (eq. 5-8) and online-regressor settings; defaults are PGDE's.

    lam: base guidance scale lambda (eq. 8).  rho: floor of the confidence scaling
    (eq. 8).  t_thresh: guidance acts only at reverse steps t <= t_thresh (of T).
    eps: s_phi is clipped to [eps, 1 - eps] before the entropy (eq. 6).
    regressor_*: Adam steps and learning rate per evaluated batch, rows per step
    (the batch is repeated up to this), and the net size.  eval_draws: (t, eps)
    draws per body for the reported loss.  max_rounds: sampling rounds before a
    request that cannot find ``count`` new bodies fails.
    regressor_batches: how many of the latest evaluated batches the regressor trains on after
    each new batch, each with its own within-batch rank targets (eq. 1).  1 is the paper's
    reading (the latest batch; earlier ones live on only in the parameters); more keeps older
    batches in the loss, so that the regressor does not forget them.
    start_from, start_t: 'noise' samples from x_T as the paper does (start_t unused); 'elite' starts
    each sample at step start_t from a body drawn uniformly among the ELITE_POOL best evaluated so
    far, noised by eq. 3, so that guidance refines bodies near what the run has found instead of
    extrapolating the regressor to bodies unlike any it was trained on (docs/bench.md).
    """

    lam: float = 30.0
    rho: float = 0.2
    t_thresh: int = 30
    eps: float = 1e-3
    regressor_steps: int = 100
    regressor_lr: float = 2e-3
    regressor_min_batch: int = 64
    regressor_channels: int = 32
    regressor_blocks: int = 2
    eval_draws: int = 8
    max_rounds: int = 8
    regressor_batches: int = 1
    start_from: str = 'noise'
    start_t: int = 30

    def __post_init__(self):
        if not (math.isfinite(self.lam) and self.lam >= 0):
            raise ValueError(f'lam must be finite and >= 0, got {self.lam}')
        if not 0.0 <= self.rho <= 1.0:
            raise ValueError(f'rho must be in [0, 1], got {self.rho}')
        if self.t_thresh < 0:
            raise ValueError(f't_thresh must be >= 0, got {self.t_thresh}')
        if not 0.0 < self.eps < 0.5:
            raise ValueError(f'eps must be in (0, 0.5), got {self.eps}')
        if self.regressor_steps < 0 or self.regressor_min_batch < 1 or self.max_rounds < 1:
            raise ValueError('regressor_steps >= 0, regressor_min_batch >= 1 and max_rounds >= 1 are required')
        if self.regressor_batches < 1:
            raise ValueError(f'regressor_batches must be >= 1, got {self.regressor_batches}')
        if self.start_from not in START_MODES:
            raise ValueError(f"start_from must be one of {', '.join(START_MODES)}, got {self.start_from!r}")
        if self.start_t < 1:
            raise ValueError(f'start_t must be >= 1, got {self.start_t}')


@dataclass
class GenerationResult:
    bodies: List[np.ndarray]
    preference: List[float]
    confidence: List[float]
    regressor_loss: float
    mean_confidence: float
    valid_raw_fraction: float


@dataclass
class _RunCache:
    keys: List[str] = field(default_factory=list)        # fingerprint of each batch trained on
    snapshots: List[dict] = field(default_factory=list)  # regressor params after each batch
    losses: List[float] = field(default_factory=list)    # eq. 4 after each batch


def derive_seed(*parts) -> int:
    """A 63-bit seed from any printable parts (stable across processes, unlike hash())."""
    return int.from_bytes(hashlib.sha256(repr(parts).encode()).digest()[:8], 'little') >> 1


def _batch_key(bodies: Sequence[np.ndarray], fitness: np.ndarray, label_mode: str, top_fraction: float) -> str:
    h = hashlib.sha256(f'{label_mode}:{top_fraction!r}:{len(bodies)}'.encode())
    for b in bodies:
        h.update(f'{b.shape}'.encode() + b.tobytes())
    h.update(np.ascontiguousarray(fitness, dtype=np.float64).tobytes())
    return h.hexdigest()


def _elites(batches) -> List[np.ndarray]:
    """The ELITE_POOL best distinct bodies of the evaluated batches (the earlier of equal fitness first)."""
    evaluated = [(body, f) for bodies, fitness in batches for body, f in zip(bodies, fitness)]
    best, keys = [], set()
    for body, _ in sorted(evaluated, key=lambda pair: -pair[1]):   # sorted() is stable: ties keep their order
        key = body_hash(body)
        if key not in keys:
            keys.add(key)
            best.append(body)
        if len(best) == ELITE_POOL:
            break
    return best


class OffspringGenerator:
    """Serves generate() requests; keeps the regressor state of the ``max_runs`` latest runs."""

    def __init__(self, config: Optional[GuidanceConfig] = None, weights=None, max_runs: int = 4):
        self.config = config or GuidanceConfig()
        self.prior = load_prior(weights)
        if self.config.start_from == 'elite' and self.config.start_t > self.prior.schedule.T:
            raise ValueError(f'start_t must be <= the prior\'s T = {self.prior.schedule.T}, got {self.config.start_t}')
        self.max_runs = int(max_runs)
        self._runs: 'OrderedDict[str, _RunCache]' = OrderedDict()

    @property
    def shape(self) -> Tuple[int, int]:
        return self.prior.arch.shape

    # ------------------------------------------------------------------ checks
    def _check_batches(self, history) -> List[Tuple[List[np.ndarray], np.ndarray]]:
        if not history:
            raise GeneratorError('history is empty: the latest evaluated batch is required')
        batches = []
        for i, entry in enumerate(history):
            which = 'latest batch' if i == len(history) - 1 else f'history batch {i}'
            try:
                bodies, fitness = entry
            except (TypeError, ValueError):
                raise GeneratorError(f'{which} must be a pair (bodies, fitness)')
            bodies = list(bodies)
            f = np.asarray(list(fitness), dtype=float)
            if not bodies:
                raise GeneratorError(f'{which} is empty: the regressor needs evaluated bodies')
            if f.ndim != 1 or f.size != len(bodies):
                raise GeneratorError(f'{which} has {len(bodies)} bodies but {f.size} fitness values')
            if not np.all(np.isfinite(f)):
                first = int(np.flatnonzero(~np.isfinite(f))[0])
                raise GeneratorError(f'{which} has non-finite fitness at index {first}')
            checked = []
            for j, b in enumerate(bodies):
                try:
                    checked.append(check_valid(b, self.shape))
                except InvalidBodyError as exc:
                    raise GeneratorError(f'{which}, body {j}: {exc}')
            batches.append((checked, f))
        return batches

    def _seen_keys(self, seen, batches) -> set:
        keys = set()
        for j, item in enumerate(seen or ()):
            if isinstance(item, str):
                keys.add(item)
            else:
                try:
                    keys.add(body_hash(as_body(item)))
                except InvalidBodyError as exc:
                    raise GeneratorError(f'seen entry {j}: {exc}')
        keys.update(body_hash(b) for bodies, _ in batches for b in bodies)
        return keys

    # --------------------------------------------------------------- regressor
    def _new_regressor(self, regressor_seed: int) -> PreferenceRegressor:
        with torch.random.fork_rng():  # seeded init without touching the caller's global RNG
            torch.manual_seed(derive_seed('regressor', regressor_seed, 'init'))
            reg = PreferenceRegressor(self.shape, self.config.regressor_channels, self.config.regressor_blocks)
        return reg.eval()

    def regressor_for(self, run_id: str, regressor_seed: int, batches, label_mode: str, top_fraction: float):
        """The run's regressor trained on ``batches`` in order (from the cache where it can); and eq. 4."""
        cfg = self.config
        keys = [_batch_key(b, f, label_mode, top_fraction) for b, f in batches]
        run_key = (run_id, regressor_seed)
        cache = self._runs.pop(run_key, None) or _RunCache()
        self._runs[run_key] = cache
        while len(self._runs) > self.max_runs:
            self._runs.popitem(last=False)
        known = 0
        while known < min(len(keys), len(cache.keys)) and keys[known] == cache.keys[known]:
            known += 1
        reg = self._new_regressor(regressor_seed)
        if known:
            reg.load_state_dict(cache.snapshots[known - 1])
        if known == len(batches):  # all trained already (a repeated or earlier generation)
            return reg, cache.losses[known - 1]
        del cache.keys[known:], cache.snapshots[known:], cache.losses[known:]  # a different branch
        for i in range(known, len(batches)):
            window = batches[max(0, i + 1 - cfg.regressor_batches):i + 1]   # each with its own targets (eq. 1)
            bodies = [b for batch, _ in window for b in batch]
            y = np.concatenate([preference_targets(f, label_mode, top_fraction) for _, f in window])
            gen = torch.Generator().manual_seed(derive_seed('regressor', regressor_seed, i))
            loss = train_regressor(reg, self.prior.schedule, encode(bodies), y, gen, cfg.regressor_steps,
                                   cfg.regressor_lr, cfg.regressor_min_batch, cfg.eval_draws)
            cache.keys.append(keys[i])
            cache.snapshots.append({k: v.detach().clone() for k, v in reg.state_dict().items()})
            cache.losses.append(loss)
        return reg, cache.losses[-1]

    # ----------------------------------------------------------------- request
    def generate(self, run_id: str, generation: int, history, seen: Iterable, count: int, seed: int,
                 label_mode: str = 'soft', binary_top_fraction: float = DEFAULT_BINARY_TOP_FRACTION,
                 use_confidence: bool = True, use_guidance: bool = True,
                 shape: tuple = (5, 5), regressor_seed: int = 0) -> GenerationResult:
        cfg = self.config
        if not isinstance(count, (int, np.integer)) or not 1 <= count <= MAX_COUNT:
            raise GeneratorError(f'count must be an integer in 1..{MAX_COUNT}, got {count!r}')
        if label_mode not in LABEL_MODES:
            raise GeneratorError(f"unknown label_mode {label_mode!r}; use one of {', '.join(LABEL_MODES)}")
        if label_mode == 'binary' and not 0.0 < binary_top_fraction <= 1.0:
            raise GeneratorError(f'binary_top_fraction must be in (0, 1], got {binary_top_fraction}')
        if tuple(shape) != self.shape:
            raise GeneratorError(f'the prior generates {self.shape[0]}x{self.shape[1]} bodies, '
                                 f'not {shape[0]}x{shape[1]}')
        batches = self._check_batches(history)
        seen_keys = self._seen_keys(seen, batches)
        reg, loss = self.regressor_for(str(run_id), int(regressor_seed), batches, label_mode,
                                       float(binary_top_fraction))

        sample_seed = derive_seed('sample', int(seed))
        gen = torch.Generator().manual_seed(sample_seed)
        rng = np.random.default_rng(sample_seed)
        guide = ConfidenceGuide(reg, self.prior.schedule.betas, cfg.lam, cfg.rho, cfg.t_thresh, cfg.eps,
                                use_confidence=use_confidence, apply=use_guidance)
        elites = _elites(batches) if cfg.start_from == 'elite' else None
        bodies, n_drawn, n_valid_raw = [], 0, 0
        for _ in range(cfg.max_rounds):
            missing = count - len(bodies)
            if missing == 0:
                break
            n = math.ceil(missing * OVERSAMPLE) + OVERSAMPLE_EXTRA
            start = None if elites is None else (encode([elites[i] for i in rng.integers(len(elites), size=n)]),
                                                 cfg.start_t)
            grids = decode(sample(self.prior.eps_model, self.prior.schedule, n, self.shape, gen, guide, start))
            for grid in grids:
                n_drawn += 1
                if is_valid(grid):
                    n_valid_raw += 1
                    body = grid
                else:
                    body = repair(grid, rng)
                if body is None or len(bodies) == count:
                    continue
                key = body_hash(body)
                if key not in seen_keys:
                    seen_keys.add(key)
                    bodies.append(body)
        if len(bodies) < count:
            raise GeneratorError(f'found only {len(bodies)} of {count} new valid bodies in {n_drawn} samples '
                                 f'({cfg.max_rounds} rounds); the prior may be exhausted around `seen`')
        with torch.no_grad():
            s = reg(encode(bodies), torch.zeros(len(bodies), dtype=torch.long))
        return GenerationResult(
            bodies=[b.astype(np.uint8) for b in bodies],
            preference=[float(v) for v in s],
            confidence=[float(v) for v in confidence(s, cfg.eps)],
            regressor_loss=float(loss),
            mean_confidence=guide.mean_confidence,
            valid_raw_fraction=n_valid_raw / n_drawn,
        )
