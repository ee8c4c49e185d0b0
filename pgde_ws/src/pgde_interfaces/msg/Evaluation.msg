# The outcome of evaluating one body on one task.

# How error starts when the evaluator cannot serve the task at all (an unknown task id), whatever
# the body: the evolver then sends that evaluator no more goals of the task, gives the body to
# another evaluator, and stops the run with this error when no evaluator on the graph serves it.
string ERROR_UNKNOWN_TASK="unknown task"

# The body that was evaluated.
Morphology body
# Task id, e.g. "pgde/Walker-v0".
string task
# Fitness: episodic return of the trained controller (meaningful only when ok is true).
float64 fitness
# True when the evaluation finished and fitness is a real number.
bool ok
# Why the evaluation failed (empty when ok).
string error
# Name of the evaluator node that did the work.
string evaluator
# Wall-clock seconds the evaluation took.
float64 wall_time_s
# Environment steps simulated (training and evaluation episodes together).
uint64 env_steps
# Seed the evaluation used.
int64 seed
# Generation the body was evaluated for (-1 when unknown, e.g. a stand-alone goal).
int32 generation
