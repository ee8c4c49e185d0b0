# Tuning runs on PlatformJumper-v0 (docs/bench.md, "Making PGDE work", PlatformJumper-v0): bench-standard's
# settings for this task (its budget, evaluator, evolution and generator settings, from `base: standard`), on the
# tuning seeds, with Table II's ablations added, which bench-standard runs on Pusher-v0 and UpStepper-v0 only.
# The pgde and cdmeo runs in bags/ were made with `--preset standard`; every setting they depend on is the same
# here (tested: test_bench.py, test_tuning_preset_is_bench_standard_on_its_task).
#   ros2 run pgde_bench bench --preset lab/results/tuning-platformjumper/bench-tuning-platformjumper.yaml \
#       --out lab/results/tuning-platformjumper/bags --json
base: standard
seeds: [100, 101, 102, 103, 104]
comparison: {tasks: [PlatformJumper-v0], methods: [cdmeo, pgde]}
# Table II's ablations (PGDE less one part) and, since 2026-12-24, CDMEO plus one of PGDE's parts
# (cdmeo-adaptive-ratio, cdmeo-conf, cdmeo-soft-pref; config.py METHODS).
ablation: {tasks: [PlatformJumper-v0], methods: [pgde-no-conf, pgde-fixed-ratio, pgde-binary, pgde,
                                                 cdmeo-adaptive-ratio, cdmeo-conf, cdmeo-soft-pref, cdmeo]}
