# bench-paper: the paper's protocol (section IV): 9 EvoGym tasks, 5 seeds, budgets of
# 100 / 150 / 200 evaluations for easy / medium / hard tasks, PPO fitness with the same
# training budget for every method, ablations on the four tasks of Table II.
#   ros2 run pgde_bench bench --preset paper --out runs/bench-paper --workers 32
# Cost: 225 comparison runs (~33,750 evaluations) + 60 ablation runs (~6,750) at ~20 s of one
# core per PPO evaluation (50k steps) = ~225 core-hours; with 32 workers ~7 hours.
# Table I's methods in the paper's order (GA, CPPN-NEAT, CDMEO, PGDE), random search first;
# cppn-neat is EvoGym's CPPN-NEAT (neat-python, EvoGym's neat.cfg, NEAT population = 10).
seeds: [0, 1, 2, 3, 4]
budget:
  default: 100
  BridgeWalker-v0: 100           # easy
  Pusher-v0: 100
  DownStepper-v0: 100
  BidirectionalWalker-v0: 150    # medium
  UpStepper-v0: 150
  ObstacleTraverser-v0: 150
  BeamSlider-v0: 200             # hard
  PlatformJumper-v0: 200
  GapJumper-v0: 200
evaluator: {mode: ppo, steps: 50000}
evolution:
  population_size: 10
  offspring_per_generation: 10
workers: null                    # null: one per CPU core
comparison:
  tasks: [BridgeWalker-v0, Pusher-v0, DownStepper-v0, BidirectionalWalker-v0, UpStepper-v0,
          ObstacleTraverser-v0, BeamSlider-v0, PlatformJumper-v0, GapJumper-v0]
  methods: [random, ga, cppn-neat, cdmeo, pgde]
ablation:
  tasks: [BridgeWalker-v0, Pusher-v0, DownStepper-v0, BidirectionalWalker-v0]
  methods: [pgde-no-conf, pgde-fixed-ratio, pgde-binary, pgde]
sweep_pm:                        # Fig. 3: fixed p_m on the ablation tasks
  tasks: [BridgeWalker-v0, Pusher-v0, DownStepper-v0, BidirectionalWalker-v0]
  values: [0.3, 0.5, 0.7]
sweep_eps_eta:                   # Fig. 4: 7 x 7 grid on BridgeWalker-v0
  tasks: [BridgeWalker-v0]
  epsilon: [1.0e-5, 1.0e-4, 5.0e-4, 1.0e-3, 2.0e-3, 5.0e-3, 1.0e-2]
  eta: [0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16]
