"""The robot state node: robot_description, TF (world, trackway, base, links) and markers for RViz and Foxglove."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from snake_core.config import ConfigError, load_config
from snake_core.urdf import BASE_LINK, TRACKWAY_FRAME
from snake_msgs.msg import ContactForces, TerrainProfile, TrialStatus, WheelTracking
from snake_ros import msgconv, topics
from snake_ros.node import run as run_node
from snake_ros.robot_state import Out, RobotStateStream, to_cdr, to_msg


class RobotStateNode(Node):
    """Wires snake_ros.robot_state.RobotStateStream: the robot's topics in, robot_description, TF and markers out.

    ``publish_links:=false`` leaves the link frames to a stock robot_state_publisher given the same
    robot_description; this node then publishes world -> trackway -> base_link and the markers only.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("robot_state", **kwargs)
        directory = str(self.declare_parameter("config_dir", "").value)
        publish_links = bool(self.declare_parameter("publish_links", True).value)
        marker_rate = float(self.declare_parameter("marker_rate", 20.0).value)
        config = load_config(Path(directory) if directory else None)
        self.stream = RobotStateStream(config, publish_links=publish_links, marker_rate=marker_rate)
        self.declare_parameter("robot_description", self.stream.urdf)

        self.pubs = {
            topics.ROBOT_DESCRIPTION: self.create_publisher(String, topics.ROBOT_DESCRIPTION, topics.LATCHED_QOS),
            topics.TF: self.create_publisher(TFMessage, topics.TF, topics.TF_QOS),
            topics.TF_STATIC: self.create_publisher(TFMessage, topics.TF_STATIC, topics.TF_STATIC_QOS),
            topics.MARKERS: self.create_publisher(MarkerArray, topics.MARKERS, topics.SENSOR_QOS),
            topics.TERRAIN_MARKERS: self.create_publisher(MarkerArray, topics.TERRAIN_MARKERS, topics.LATCHED_QOS),
        }
        # every joint state and tracking sample makes a transform: as deep a queue as the writers keep
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_joints, topics.SENSOR_QOS)
        self.create_subscription(WheelTracking, topics.WHEEL_TRACKING, self._on_track, topics.SENSOR_QOS)
        self.create_subscription(ContactForces, topics.CONTACT_FORCES, self._on_contact, topics.SENSOR_SUB_QOS)
        self.create_subscription(TrialStatus, topics.TRIAL_STATUS, self._on_status, topics.EVENT_QOS)
        self.create_subscription(TerrainProfile, topics.TERRAIN, self._on_terrain, topics.LATCHED_QOS)

        self._publish(self.stream.startup(float(self.get_clock().now().nanoseconds) * 1e-9))
        self.get_logger().info(
            f"robot_description of {len(self.stream.tree.joints)} joints; TF {TRACKWAY_FRAME} -> {BASE_LINK} from "
            f"{topics.WHEEL_TRACKING}" + (f", links from {topics.JOINT_STATES}" if publish_links else "")
        )

    def _publish(self, out: Out) -> None:
        for topic, payload in out:
            # a record goes out as its CDR bytes (what rclpy would serialise, test_cdrpack): no message built
            data = to_cdr(payload)
            self.pubs[topic].publish(to_msg(payload) if data is None else data)

    def _on_joints(self, msg: JointState) -> None:
        stamp = msgconv.from_time(msg.header.stamp)
        self._publish(self.stream.joints(stamp, msgconv.joint_positions_from_msg(msg)))

    def _on_track(self, msg: WheelTracking) -> None:
        self._publish(self.stream.track(msgconv.from_time(msg.header.stamp), msg.x, msg.z))

    def _on_contact(self, msg: ContactForces) -> None:
        self._publish(self.stream.contact(msgconv.contact_from_msg(msg)))

    def _on_status(self, msg: TrialStatus) -> None:
        self._publish(self.stream.status(msg))

    def _on_terrain(self, msg: TerrainProfile) -> None:
        self._publish(self.stream.terrain(msgconv.from_time(msg.header.stamp), msg.x, msg.z))


def main(args: list[str] | None = None) -> int:
    return run_node("robot_state_node", RobotStateNode, args=args, user_errors=(ConfigError,))


if __name__ == "__main__":
    sys.exit(main())
