# bench-standard: the paper's protocol (section IV) on three of its tasks, with the open-loop
# evaluator instead of PPO, so that it fits on 2 cores.
#   ros2 run pgde_evolver bench --preset standard --out runs/bench-standard --json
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
# Cost: AN ESTIMATE, not yet measured on a whole bench (timed while the simulator was being
# recalibrated, which can change it).  On one core of the 2-core dev machine: 1.5 s per open-loop
# evaluation of a random body when quiet (4 bodies per task) -> ~7 core-hours with the ~765
# generator calls, ~3.5 hours with 2 workers; whole runs of GA and PGDE, seed 0, at the real
# budgets while the machine was shared (load 3-6): 2.1 / 2.4 / 2.1 s per evaluation on Pusher /
# UpStepper / PlatformJumper -> 9.3 core-hours, ~4.6 hours with 2 workers (docs/bench.md).
# The simulator has since become ~0.77x as fast per env step (EvoGym's travel limits and friction):
# whole Pusher-v0 runs (GA, CDMEO, PGDE at budget 100, 2 at once, tuning seeds 100-104) took 4:50-5:30,
# 3.0-3.3 s per evaluation per core -> 12.5-14 core-hours, 6-7 hours with 2 workers; the point-in-voxel
# self-contact since steps at 0.85-0.88x that speed, and the moving object surface costs Pusher-v0 ~15 %
# more (bench_sim: 3,626 against 4,276 env steps/s): count on 7.5-8.5 hours with 2 workers;
# resumable, so it can be finished over several sittings.  On a host 0.6x as fast: ~7 s per evaluation
# per core of a random body, ~14-15 hours.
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
# The generator's settings for every diffusion run (PGDE, CDMEO and the ablations alike): chosen on
# the tuning seeds 100-104 (docs/bench.md, "Making PGDE work"): PGDE 5.96(0.87) there against
# 4.76(0.78) at the code's defaults (lambda 30, the latest batch only).
# That was the simulator of commit f7dcec0; on the present one and the present open-loop fitter (seeds 100-104,
# docs/results/tuning-screened/) PGDE 5.94(0.76) against GA 6.33(0.97): the lead is gone, and the settings are
# to be chosen again.
generator:
  lam: 150.0                     # base guidance scale (eq. 8); PGDE's confidence sits at rho's floor
  regressor_batches: 3           # the regressor trains on the latest 3 batches, each ranked within itself (eq. 1)
