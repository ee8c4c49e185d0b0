# bench-standard: the paper's protocol (section IV) on three of its tasks, with the open-loop
# evaluator instead of PPO, so that it fits on 2 cores.
#   ros2 run pgde_bench bench --preset standard --out runs/bench-standard --json
# (resumable: run the same command again to continue a stopped bench)
# As in the paper: population 10, 10 offspring per generation, budgets of 100 / 150 / 200
# evaluations for easy / medium / hard tasks, 5 seeds, Table I's methods, Table II's ablations.
# What differs from bench-paper.yaml:
#   - one task per difficulty of Table I: Pusher-v0 (easy), UpStepper-v0 (medium),
#     PlatformJumper-v0 (hard), instead of all 9; the ablation on Pusher-v0 (one of Table II's
#     four) and UpStepper-v0 (not in Table II) instead of Table II's four tasks.
#   - evaluator: the cheap 'open_loop' mode at its default budget (a periodic gait fitted by CEM
#     in 12000 env steps), NOT PPO, so fitness is on another scale than the paper's.
# Size: 75 comparison runs (11,250 evaluations) + 30 ablation runs (3,750): 15,000 evaluations.
# Cost, measured on its Pusher-v0 part (2026-12-21, simulator and open-loop fitter sha256:343dbf37621304c6,
# the 2-core dev machine): GA, CDMEO and PGDE on the tuning seeds 100-104, 15 whole runs at budget 100, 2 at once,
# took 1 h 49 min (8.5-16 min a run, the longer ones beside another bench): 1,500 evaluations, ~8.7 s of CPU each
# with the generator's calls.  At that rate the 15,000 evaluations are ~36 core-hours, ~18 hours with 2 workers
# (PlatformJumper-v0's episodes are 1000 steps, Pusher-v0's 500, and a fit is 12,000 steps whatever the task.
# UpStepper-v0's first 14 runs, 600-step episodes, 2026-12-22, 2 at once on an AMD EPYC host: 15-17 min each,
# ~6.5 s per evaluation; the other 26, 2026-12-23, on an Intel Xeon host: 11-17 min each.  PlatformJumper-v0's
# 25 runs, 1000-step episodes, 2026-12-23, the Intel host, 2 at once: 17-30 min each, ~5.7 s per evaluation; 40 min
# on an AMD EPYC host beside another bench.)  The whole preset, finished 2026-12-23: the 105 runs' own wall times sum
# to 29 h 51 min, about 15 hours with 2 at once.  The host's speed
# varies: the bench's own first runs (Pusher-v0, seed 0, 2 at once) took 22-25 min each later that day, while the
# VM's host took 30-40 % of its CPU (vmstat's 'st'), so count on 15-36 hours.  Resumable: it is finished over
# several sittings.  (The estimates before, 7.5-8.5 hours, scaled timings of random bodies and of runs on
# earlier simulators; not kept.)  Pusher-v0's 40 runs, made again on the present simulator on 2026-12-24 on an
# AMD EPYC host with AVX-512, 2 at once: 4.2-7.0 min each, 1 h 37 min in all (the 105 runs now sum to 22 h 39 min).
# NOT YET FIT TO TELL METHODS APART (docs/bench.md, "How repeatable one open-loop evaluation is"): on
# UpStepper-v0 and PlatformJumper-v0 open-loop gaits stop at the first obstacle (a GA's population all at
# ~1.5); the other medium and hard tasks of Table I are no better.  The evaluator's seed matters less since
# its fitter screens gaits on short rollouts (2026-12-21), but a good body's evaluation is still noisy.
seeds: [0, 1, 2, 3, 4]
budget:
  Pusher-v0: 100                 # easy
  UpStepper-v0: 150              # medium
  PlatformJumper-v0: 200         # hard
evaluator: {mode: open_loop, steps: 12000}
evolution:
  population_size: 10
  offspring_per_generation: 10
workers: 2
comparison:                      # Table I, in the paper's order with random search first
  tasks: [Pusher-v0, UpStepper-v0, PlatformJumper-v0]
  methods: [random, ga, cppn-neat, cdmeo, pgde]
ablation:                        # Table II (pgde itself comes from the comparison runs)
  tasks: [Pusher-v0, UpStepper-v0]
  methods: [pgde-no-conf, pgde-fixed-ratio, pgde-binary, pgde]
# The generator's settings for every diffusion run (PGDE, CDMEO and the ablations alike), chosen on the tuning
# seeds 100-104 of bench-standard's Pusher-v0 (docs/bench.md, "Making PGDE work"; simulator and open-loop fitter
# sha256:343dbf37621304c6): PGDE 6.66(0.87) there with these, 5.94(0.76) without the elite start (one-sided
# Mann-Whitney p = 0.075 for better), GA 6.33(0.97) (p = 0.35 for PGDE > GA).  Each is a deviation from the paper
# or a choice it leaves open, so the code's defaults stay the paper's reading (lambda 30, the latest batch, x_T).
generator:
  lam: 150.0                     # base guidance scale (eq. 8); PGDE's confidence sits at rho's floor
  regressor_batches: 3           # the regressor trains on the latest 3 batches, each ranked within itself (eq. 1)
  start_from: elite              # reverse diffusion starts from one of the 10 best bodies so far noised to step
  start_t: 5                     # 5 of 50 (~3 voxels away), where the regressor ranks; not from x_T (~14 away)
