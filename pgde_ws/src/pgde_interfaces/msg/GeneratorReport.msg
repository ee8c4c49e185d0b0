# What the generator reported for one generate_offspring call (recorded in the run's bag).

# Generation the offspring were asked for.
int32 generation
# Mean squared error of the preference regressor on the batch it was trained on (eq. 4).
float64 regressor_loss
# Mean confidence conf(x_t, t) over guided steps and samples (eq. 6).
float64 mean_confidence
# Number of bodies asked for.
uint32 requested
# Number of bodies returned.
uint32 returned
# Fraction of decoded samples that were valid before repair.
float64 valid_raw_fraction
# True when the call failed and the evolver fell back to mutation.
bool failed
# Error text when failed.
string error
