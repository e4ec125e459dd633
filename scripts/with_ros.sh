#!/usr/bin/env bash
# Run a command with the colcon install of ros2_ws sourced, Fast DDS as the RMW.
# Default discovery stays on this host; tests pick their own ROS_DOMAIN_ID.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# colcon's setup scripts read unset variables.
set +u
# shellcheck disable=SC1091
source "$here/ros2_ws/install/setup.bash"
set -u
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# Fast DDS over loopback UDP only, without its shared-memory transport, which stalls a writer
# whose reader died or froze (docs/real_robot.md, "DDS transport"). solo12_sim.stack_supervisor's
# ros_environment sets the same default.
export FASTDDS_BUILTIN_TRANSPORTS="${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}"
exec "$@"
