# Summary of one finished generation of the evolution loop.

# Generation index (0 is the evaluated initial population).
int32 index
# Method of the run: "pgde", "cdmeo", "ga", "random", or an ablation.
string method
# Task id of the run.
string task
# The population after environmental selection.
Morphology[] population
# Fitness of each population member, same order as population.
float64[] population_fitness
# Every evaluation made in this generation (failed ones included, with ok false).
Evaluation[] offspring
# Best body of the population.
Morphology best
# b(g): best fitness in the population (eq. 9).  Selection keeps the best mu of parents and
# offspring, so this is also the best fitness found so far: plot it over index for the best-so-far
# curve (NaN until an evaluation succeeds).
float64 best_fitness
# Mean fitness of the population (NaN while it is empty).
float64 mean_fitness
# Delta(g) = b(g) - b(g-k) (eq. 10); NaN while g < k.
float64 delta
# Mutation ratio p_m used to allocate this generation's offspring (eq. 11).
float64 p_m
# Number of mutation offspring N_m = floor(N * p_m) (eq. 12).
uint32 n_m
# Number of diffusion offspring N_d = N - N_m (eq. 12).
uint32 n_d
# Evaluations used so far, this generation included.
uint32 evaluations_used
# Total evaluation budget of the run.
uint32 budget
# Wall-clock seconds since the run started.
float64 wall_time_s
# True when the generator failed and this generation's diffusion share was made by mutation.
bool generator_fallback
# Free text: what went wrong or was special in this generation.
string note
