# The paper's setup (section IV-A): PPO evaluation of every body (50k env steps here; EvoGym's
# example uses 1e6), evaluation budgets 100 / 150 / 200 for easy / medium / hard tasks:
#   easy   (100): BridgeWalker-v0, Pusher-v0, DownStepper-v0
#   medium (150): BidirectionalWalker-v0, UpStepper-v0, ObstacleTraverser-v0
#   hard   (200): BeamSlider-v0, PlatformJumper-v0, GapJumper-v0
# This file runs BridgeWalker-v0; for another task override task and budget, e.g.
#   --ros-args --params-file .../paper.yaml -p task:=pgde/UpStepper-v0 -p budget:=150
# Methods of Tables I-II: method:=pgde | cdmeo | ga | pgde-no-conf | pgde-fixed-ratio | pgde-binary
# (5 seeds each in the paper: seed:=0..4).
/**/evolver:
  ros__parameters:
    method: pgde
    task: pgde/BridgeWalker-v0
    seed: 0
    budget: 100
    population_size: 10
    offspring_per_generation: 10
    window: 3
    p_m0: 0.5
    p_min: 0.2
    p_max: 0.8
    eta: 0.1                      # paper default (Fig. 4 optimum)
    epsilon: 0.001                # paper default (Fig. 4 optimum)
    mutation_rate: 0.1            # EvoGym GA
    binary_top_fraction: 0.5      # cdmeo / pgde-binary labels
    train_steps: 50000            # PPO steps per evaluation
    output_dir: pgde_runs
    # Local evaluators (started when none is on the graph) use the paper's PPO evaluation.
    evaluator_mode: ppo
