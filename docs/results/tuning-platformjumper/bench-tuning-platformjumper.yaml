# Tuning runs on PlatformJumper-v0 (docs/bench.md, "Making PGDE work", PlatformJumper-v0): bench-standard's
# settings for this task, with Table II's ablations added, which bench-standard runs on Pusher-v0 and
# UpStepper-v0 only.  The pgde and cdmeo runs in bags/ were made with `--preset standard`; every setting they
# depend on (budget, evaluator, evolution, generator) is the same here.
#   ros2 run pgde_evolver bench --preset docs/results/tuning-platformjumper/bench-tuning-platformjumper.yaml \
#       --seeds 100 101 102 103 104 --out docs/results/tuning-platformjumper/bags --json
seeds: [100, 101, 102, 103, 104]
budget: {PlatformJumper-v0: 200}
evaluator: {mode: open_loop, steps: 12000}
evolution: {population_size: 10, offspring_per_generation: 10}
workers: 2
comparison: {tasks: [PlatformJumper-v0], methods: [cdmeo, pgde]}
# Table II's ablations (PGDE less one part) and, since 2026-12-24, CDMEO plus one of PGDE's parts
# (cdmeo-adaptive-ratio, cdmeo-conf, cdmeo-soft-pref; config.py METHODS).
ablation: {tasks: [PlatformJumper-v0], methods: [pgde-no-conf, pgde-fixed-ratio, pgde-binary, pgde,
                                                 cdmeo-adaptive-ratio, cdmeo-conf, cdmeo-soft-pref, cdmeo]}
generator: {lam: 150.0, regressor_batches: 3, start_from: elite, start_t: 5}
