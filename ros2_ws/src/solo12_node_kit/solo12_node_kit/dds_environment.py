"""The DDS environment of every process the stack starts: Fast DDS on loopback UDP only.

Why not shared memory (Fast DDS's default beside UDP): its writers stall. Measured with
`make stress` (20 read-only onlookers joining the walking stack, training paused): with the
shared-memory transport in use, sim_node's joint_states publish call blocked up to 333 ms
(stack samples: in SharedMemTransport::send) and the oldest input the bridge's watchdogs saw
was 229-388 ms; on loopback UDP only, the longest publish call was 3 ms and the oldest input
44 ms (docs/real_robot.md, "DDS transport").

How: a Fast DDS XML profile (config/fastdds_udp_loopback.xml, installed in this package's
share) made the default through FASTRTPS_DEFAULT_PROFILES_FILE, with discovery range SUBNET.
Under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw_fastrtps_cpp replaces the participant's
transports with its own UDP and shared memory, whatever the profile or
FASTDDS_BUILTIN_TRANSPORTS say (measured: /dev/shm/fastrtps_* mapped either way). The
profile's interface whitelist (127.0.0.1) keeps discovery and data on this host, which is what
LOCALHOST would have given. Processes started without it (a plain `ros2 topic echo` under
LOCALHOST) still talk to the stack, over UDP.

A user who sets FASTRTPS_DEFAULT_PROFILES_FILE keeps their profile and their discovery range.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

PROFILE_FILE_NAME = "fastdds_udp_loopback.xml"
PROFILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"


def loopback_profile_path() -> Path:
    """The installed profile (share/solo12_node_kit/config)."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("solo12_node_kit")) / "config" / PROFILE_FILE_NAME


def loopback_udp_environment(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """`base` (default: os.environ) with Fast DDS set to loopback UDP only, unless it names a profile."""
    env = dict(os.environ if base is None else base)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if env.get(PROFILE_VARIABLE):
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # the user's profile decides
        return env
    env[PROFILE_VARIABLE] = str(loopback_profile_path())
    # SUBNET so that rmw_fastrtps keeps the profile's transports; the profile keeps it on 127.0.0.1.
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    env.pop("FASTDDS_BUILTIN_TRANSPORTS", None)  # the profile's transports, not the builtin ones
    return env
