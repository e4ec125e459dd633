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
# Fast DDS on loopback UDP only, without its shared-memory transport, whose writers stall
# (solo12_node_kit/dds_environment.py, docs/real_robot.md "DDS transport"). The profile keeps
# discovery and data on 127.0.0.1; it needs discovery range SUBNET, because under LOCALHOST
# rmw_fastrtps_cpp replaces the profile's transports with UDP and shared memory. A profile of
# your own (FASTRTPS_DEFAULT_PROFILES_FILE) is kept, with your discovery range.
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$here/ros2_ws/install/solo12_node_kit/share/solo12_node_kit/config/fastdds_udp_loopback.xml"
  export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
  unset FASTDDS_BUILTIN_TRANSPORTS
else
  export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
fi
exec "$@"
