# How many goals an evaluator serves at once.
# An evaluator publishes it on the topic "<its action name>/capacity" (for the action
# /pgde/evaluator/evaluate: /pgde/evaluator/evaluate/capacity) with reliable, transient_local
# QoS of depth 1, so an evolver that starts later still receives it.  The evolver keeps up to
# this many goals in flight on that evaluator.  An evaluator that publishes nothing takes one goal
# at a time; a goal sent while it is full may be rejected and is then sent elsewhere.
# At least 1 (0 is read as 1).
uint32 max_concurrent_goals
