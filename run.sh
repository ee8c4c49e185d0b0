#!/usr/bin/env bash
# The main job: set everything up (./setup.sh) and run a short real PGDE evolution end to end.
#   ./run.sh [extra evolver arguments, e.g. -p seed:=3]
# Uses share/pgde_evolver/params/quick.yaml; writes the bag and report under ./pgde_runs/.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
./setup.sh
set +u
# shellcheck disable=SC1091
source pgde_ws/install/setup.bash
set -u
# Discovery stays on this host, in a domain of this run's own (override: ROS_DOMAIN_ID=N ./run.sh).
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 1 + RANDOM % 100 ))}
export MPLBACKEND=Agg
echo "ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
PARAMS=$(ros2 pkg prefix pgde_evolver)/share/pgde_evolver/params/quick.yaml
exec ros2 run pgde_evolver evolver --ros-args --params-file "$PARAMS" -p output_dir:="$PWD/pgde_runs" "$@"
