"""PGDE's experiments, apart from the product: what the paper's tables and the docs' figures are measured with.

bench (the CLI) runs presets (presets) one run at a time (runs), in local worker processes or against the
evaluators of a ROS graph (ros_pool), and writes a report from the bags alone (report: records read from the
bags, tables, plots, provenance; statistics in stats).  guidance_check diagnoses finished runs; ros_overhead,
ros_scaling and image_cost measure what ROS and the best body's picture cost; fidelity, bench_fidelity and
calibrate compare the simulator with EvoGym's measured behaviour (data/evogym_reference.json).
"""
