# bench-quick: the paper's comparison and ablation, cut down to finish on 2 cores in < 1 hour.
#   ros2 run pgde_bench bench --preset quick --out /tmp/bench-quick-bags
# What is reduced, against bench-paper.yaml (the paper's protocol):
#   - evaluator: the cheap 'open_loop' mode (a periodic gait fitted by CEM in 6000 env steps,
#     about 12 Walker episodes), NOT PPO: PPO at a budget that fits here (10k steps) leaves the
#     policy untrained (fitness ~0 for every body), so it could not rank bodies at all.
#     Fitness values are therefore not comparable with the paper's numbers.
#   - 2 tasks (Walker-v0, Pusher-v0) instead of 9; ablations on Pusher-v0 only (1 of Table II's 4).
#   - 3 seeds instead of 5; budget 40 evaluations instead of 100-200.
#   - population 8 and 4 offspring per generation (8 generations, so the window-3 ratio adapts
#     6 times) instead of 10 and 10.
# Cost measured on the 2-core dev machine: the 39 runs of Tables I and II plus both sweeps (69 runs,
# 2760 evaluations) took 22 minutes on 2 workers (lab/results/bench-quick); without the sweeps,
# an estimated 10-15 minutes (from the runs' own wall times).  cppn-neat's NEAT step is ~10 ms per generation.
# Table I's order is the paper's (GA, CPPN-NEAT, CDMEO, PGDE) with random search first.
seeds: [0, 1, 2]
budget: {default: 40}
evaluator: {mode: open_loop, steps: 6000}
evolution:                     # EvolutionConfig fields shared by every run (pgde_evolver/config.py)
  population_size: 8
  offspring_per_generation: 4
workers: 2
comparison:                    # Table I
  tasks: [Walker-v0, Pusher-v0]
  methods: [random, ga, cppn-neat, cdmeo, pgde]
ablation:                      # Table II (pgde itself comes from the comparison runs)
  tasks: [Pusher-v0]
  methods: [pgde-no-conf, pgde-fixed-ratio, pgde-binary, pgde]
sweep_pm:                      # Fig. 3, with --sweep-pm (values from the command line or here)
  tasks: [Pusher-v0]
  values: [0.3, 0.5, 0.7]
sweep_eps_eta:                 # Fig. 4, with --sweep-eps-eta
  tasks: [Pusher-v0]
  epsilon: [1.0e-4, 1.0e-3, 1.0e-2]
  eta: [0.05, 0.10, 0.20]
