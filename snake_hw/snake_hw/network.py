"""The robot path's ROS network settings (config `network`) as the environment its nodes start with."""

from __future__ import annotations

from snake_core.config.hardware import NetworkConfig

RANGES = {"localhost": "LOCALHOST", "subnet": "SUBNET", "peers": "LOCALHOST"}


def ros_environment(net: NetworkConfig) -> dict[str, str]:
    """ROS_DOMAIN_ID and discovery (ROS 2 Jazzy: ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS).

    `peers` keeps automatic discovery on this host and adds the named hosts (the operator's laptop),
    so nothing else on the lab network sees the robot's topics or can publish commands to it.
    """
    return {
        "ROS_DOMAIN_ID": str(net.domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": RANGES[net.discovery],
        "ROS_STATIC_PEERS": ";".join(net.peers) if net.discovery == "peers" else "",
    }
