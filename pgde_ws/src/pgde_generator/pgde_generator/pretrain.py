"""Pretrain the task-agnostic DDPM prior on feasible bodies: ``python -m pgde_generator.pretrain``.

Data: ``--data`` bodies from pgde_core.sample_random_body (EvoGym's sampler:
weights 0.6:0.2:0.2:0.2:0.2, redrawn until valid), seeded by ``--seed``.
Training: DDPM simple loss, AdamW, linear warm-up then cosine decay of the
learning rate, and an exponential moving average (EMA) of the weights, which is
what is saved.  Writes ``prior.pt`` and ``prior.json`` (recipe, loss, timing and
the check_prior figures of the result) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from .check_prior import prior_figures
from .diffusion import encode, prior_loss
from .prior import (RECIPE_NAME, WEIGHTS_NAME, PriorArch, build_prior, feasible_bodies, save_prior,
                    shipped_weights_dir)

WARMUP_STEPS = 200
EMA_DECAY = 0.999
WEIGHT_DECAY = 1e-4


def pretrain(arch: PriorArch, data: int, steps: int, batch: int, lr: float, seed: int, log_every: int = 500):
    torch.manual_seed(seed)
    prior = build_prior(arch)
    ema = build_prior(arch).eps_model
    ema.load_state_dict(prior.eps_model.state_dict())
    x0 = encode(feasible_bodies(data, seed, arch.shape))
    gen = torch.Generator().manual_seed(seed)
    opt = torch.optim.AdamW(prior.eps_model.parameters(), lr=lr, weight_decay=WEIGHT_DECAY)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / WARMUP_STEPS) * 0.5 * (1 + math.cos(math.pi * s / steps)))
    start, losses = time.perf_counter(), []
    for step in range(steps):
        idx = torch.randint(0, x0.shape[0], (batch,), generator=gen)
        loss = prior_loss(prior.eps_model, prior.schedule, x0[idx], gen)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        with torch.no_grad():
            for pe, p in zip(ema.parameters(), prior.eps_model.parameters()):
                pe.lerp_(p, 1 - EMA_DECAY)
        losses.append(loss.item())
        if log_every and (step + 1) % log_every == 0:
            print(f'step {step + 1}/{steps} loss {np.mean(losses[-log_every:]):.4f} '
                  f'{time.perf_counter() - start:.0f}s', flush=True)
    prior.eps_model = ema.eval()
    tail = max(1, steps // 10)
    return prior, {'train_seconds': round(time.perf_counter() - start, 1),
                   'final_loss': float(np.mean(losses[-tail:]))}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--out', type=Path, default=shipped_weights_dir(), help='output folder (default: the shipped one)')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--data', type=int, default=200_000, help='number of feasible training bodies')
    p.add_argument('--steps', type=int, default=18_000)
    p.add_argument('--batch', type=int, default=256)
    p.add_argument('--lr', type=float, default=2e-3)
    p.add_argument('--T', type=int, default=PriorArch.T)
    p.add_argument('--channels', type=int, default=PriorArch.channels)
    p.add_argument('--blocks', type=int, default=PriorArch.blocks)
    p.add_argument('--threads', type=int, default=2)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    arch = PriorArch(T=args.T, channels=args.channels, blocks=args.blocks)
    prior, train = pretrain(arch, args.data, args.steps, args.batch, args.lr, args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    save_prior(prior, args.out / WEIGHTS_NAME)

    torch.set_num_threads(1)
    figures = prior_figures(prior, seed=args.seed)
    recipe = {
        'arch': asdict(arch), 'schedule': 'cosine (Nichol & Dhariwal 2021, s=0.008)',
        'representation': 'one channel HxW, type k -> 2k/4 - 1',
        'data': {'source': 'pgde_core.sample_random_body (EvoGym weights, rejection to valid)',
                 'size': args.data, 'seed': args.seed},
        'training': {'steps': args.steps, 'batch': args.batch, 'lr': args.lr, 'optimizer': 'AdamW',
                     'weight_decay': WEIGHT_DECAY, 'warmup_steps': WARMUP_STEPS, 'lr_decay': 'cosine',
                     'ema_decay': EMA_DECAY, 'threads': args.threads, 'seed': args.seed, **train},
        'parameters': sum(p.numel() for p in prior.eps_model.parameters()),
        'metrics': figures,
        'torch': torch.__version__,
    }
    (args.out / RECIPE_NAME).write_text(json.dumps(recipe, indent=2) + '\n')
    print(json.dumps(recipe))


if __name__ == '__main__':
    main()
