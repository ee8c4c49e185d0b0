# The candidate bodies of one generation, as sent out for evaluation.

# Generation the candidates belong to (0 is the initial population).
int32 generation
# The candidates, in the order they are evaluated.
Morphology[] bodies
