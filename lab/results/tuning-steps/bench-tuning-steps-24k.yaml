# Tuning runs on Pusher-v0 (docs/bench.md, "Making PGDE work", "A less noisy fitness"): bench-standard's settings
# for this task (from `base: standard`) on the tuning seeds, with the open-loop fitter given twice the env steps
# (24,000 instead of 12,000: 6 CEM generations on a 500-step episode instead of 3), so that a body's fitness
# depends less on the evaluator's seed.  Nothing else differs from bench-standard's runs (tested:
# test_bench.py, test_tuning_steps_preset_is_bench_standard_but_for_the_fit_budget), so the baseline, the same
# runs at 12,000 steps on the same simulator, is the standard preset itself (the second command).
#   ros2 run pgde_bench bench --preset lab/results/tuning-steps/bench-tuning-steps-24k.yaml \
#       --out lab/results/tuning-steps/bags-24k --json
#   ros2 run pgde_bench bench --preset standard --tasks Pusher-v0 --methods ga pgde \
#       --seeds 100 101 102 103 104 --out lab/results/tuning-steps/bags-12k --json
base: standard
seeds: [100, 101, 102, 103, 104]
evaluator: {mode: open_loop, steps: 24000}
comparison: {tasks: [Pusher-v0], methods: [ga, pgde]}
ablation: {tasks: [], methods: []}
