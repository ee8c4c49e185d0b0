# Parameters and software versions of a run (first message of every bag).

# Run parameters as a JSON object.
string parameters_json
# Versions of the software the run used, as a JSON object.
string versions_json
