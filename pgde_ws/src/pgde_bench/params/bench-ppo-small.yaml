# bench-ppo-small: does the open-loop ordering of GA, CDMEO and PGDE survive real controllers?
# The same methods on one task with the default PPO evaluation (50k env steps per body), cut to
# a few hours on 2 cores.
#   ros2 run pgde_bench bench --preset ppo-small --out runs/bench-ppo-small --json
# What is reduced, against bench-paper.yaml (the paper's protocol):
#   - 1 task (Pusher-v0, easy; also in bench-standard and Table II), 3 methods, 3 seeds.
#   - budget 40 evaluations instead of 100, population 8 and 4 offspring per generation (as
#     bench-quick: 8 generations, so the window-3 adaptive ratio adapts 6 times) instead of 10 and 10.
# Size: 9 runs, 360 PPO evaluations.
# Cost: AN ESTIMATE, not yet measured on a whole bench.  One default PPO evaluation on Pusher-v0
# (random bodies, one torch thread as in a bench worker) took 21-24 s of wall time on the 2-core dev
# machine while it was loaded (load 4-5); README's PPO row says 10-19 s on Walker-v0.  At 15-20 s:
# 1.5-2 core-hours, ~45-60 minutes with 2 workers, plus ~50 generator calls (~3 s each).
# Measured since (2026-12-20, simulator sha256:6e73c885cc77dcd5, this command, nothing else running): the
# first generation of GA and CDMEO at seed 0 (the same 8 random bodies) took 5:46 and 5:58, 43-45 s of
# CPU per evaluation, about 2.3x the estimate: the 9 runs are ~2.2 hours on 2 workers.
# The whole bench (2026-12-21, sha256:e5ecc3b36cf9d856, an AMD EPYC host, 2 workers): 37-53 min a run two at
# once, 25 min alone, 6 h 9 min of runs summed: ~3 hours on 2 workers there (lab/results/bench-ppo-small/).
# Made again (2026-12-24, sha256:10e1dc648043a630, an AMD EPYC host with AVX-512, 2 workers): 9.1-10.2 min a
# run two at once, 1 h 27 min of runs summed, 48 min for the whole bench (lab/results/bench-ppo-small/).
# Seeds 3 and 4 (`--seeds 3 4`, so that 5 runs a side can give p < 0.05; committed there too): 6 runs, 11.8-11.9 min a
# run two at once with the cores to themselves on that host, about 36 min on 2 workers.
seeds: [0, 1, 2]
budget: {default: 40}
evaluator: {mode: ppo, steps: 50000}
evolution:
  population_size: 8
  offspring_per_generation: 4
workers: 2
comparison:
  tasks: [Pusher-v0]
  methods: [ga, cdmeo, pgde]
# The generator's settings: bench-standard.yaml's, where the comment says how they were chosen.
generator:
  lam: 150.0                     # base guidance scale (eq. 8); PGDE's confidence sits at rho's floor
  regressor_batches: 3           # the regressor trains on the latest 3 batches, each ranked within itself (eq. 1)
  start_from: elite              # reverse diffusion starts from one of the 10 best bodies so far noised to step
  start_t: 5                     # 5 of 50 (~3 voxels away), where the regressor ranks; not from x_T (~14 away)
