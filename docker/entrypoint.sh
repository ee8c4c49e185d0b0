#!/bin/bash
# Source ROS and the workspace, then run the command (default: the evolver with quick.yaml).
set -e
source /opt/ros/jazzy/setup.bash
source /pgde/pgde_ws/install/setup.bash
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
exec "$@"
