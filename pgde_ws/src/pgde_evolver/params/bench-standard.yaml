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
# Cost: AN ESTIMATE, not yet measured on a whole bench (the simulator is being recalibrated, which
# can change it).  Timed on one core of the 2-core dev machine before the recalibration: 1.5 s per
# open-loop evaluation (4 random bodies on each task), and whole runs of seed 0 at the real budgets:
# see docs/bench.md ("bench-standard").  Estimate: ~7 core-hours, ~3.5-4 hours with 2 workers.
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
