#!/usr/bin/env bash
# The test command: sets everything up (./setup.sh, idempotent) and runs the whole suite.
#   ./run_tests.sh [pytest args...]
#   ./run_tests.sh -m "not slow"      the fast loop: leaves out the tests that take over 20 s (pytest.ini)
# Long variants (the soak test's 300 evaluations) are opt-in: PGDE_LONG_TESTS=1 ./run_tests.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
./setup.sh
set +u
# shellcheck disable=SC1091
source pgde_ws/install/setup.bash
set -u
# Every ROS process of the suite stays on loopback, in a domain of its own (conftest.py picks
# one at random in 40..99 unless PGDE_TEST_DOMAIN_ID is given).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export PGDE_TEST_DOMAIN_ID=${PGDE_TEST_DOMAIN_ID:-$(( 40 + RANDOM % 60 ))}
export ROS_DOMAIN_ID=$PGDE_TEST_DOMAIN_ID
export MPLBACKEND=Agg
set +e
python -m pytest "$@"
rc=$?
set -e
if [ "$rc" = 5 ]; then
  echo "run_tests.sh: pytest collected no tests - that is a failure" >&2
  exit 1
fi
exit "$rc"
