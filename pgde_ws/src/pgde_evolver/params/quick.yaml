# The default main job (./run.sh): a short real PGDE run on Walker-v0 that finishes within
# 10 minutes on 2 cores.
#   ros2 run pgde_evolver evolver --ros-args --params-file $(ros2 pkg prefix pgde_evolver)/share/pgde_evolver/params/quick.yaml
/**/evolver:
  ros__parameters:
    method: pgde
    task: pgde/Walker-v0
    seed: 0
    budget: 60                    # 10 initial + 5 generations of 10
    population_size: 10
    offspring_per_generation: 10
    window: 2                     # k: with only 5 generations, 3 would leave a single ratio update
    p_m0: 0.5
    p_min: 0.2
    p_max: 0.8
    eta: 0.1                      # paper default
    epsilon: 0.001                # paper default
    train_steps: 0                # 0 = the evaluator's default budget for its mode
    output_dir: pgde_runs
    # Local evaluators (started when none is on the graph) use this mode.
    evaluator_mode: open_loop
