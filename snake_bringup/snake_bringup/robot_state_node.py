"""The robot state node: robot_description, TF (world, trackway, base, links) and markers for RViz and Foxglove."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from snake_core.config import ConfigError, load_config
from snake_core.robot_state import BasePose, BasePoseEstimator
from snake_core.urdf import (
    BASE_LINK,
    TRACKWAY_FRAME,
    WORLD_FRAME,
    JointTree,
    Transform,
    arm_joint,
    base_transform,
    robot_urdf,
)
from snake_msgs.msg import ContactForces, TerrainProfile, TrialStatus, WheelTracking
from snake_ros import msgconv, topics


class RobotStateNode(Node):
    """robot_state_publisher's job from config (links from /joint_states), plus the base from tracking.

    ``publish_links:=false`` leaves the link frames to a stock robot_state_publisher given the same
    robot_description; this node then publishes world -> trackway -> base_link and the markers only.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("robot_state", **kwargs)
        directory = str(self.declare_parameter("config_dir", "").value)
        self.publish_links = bool(self.declare_parameter("publish_links", True).value)
        marker_rate = float(self.declare_parameter("marker_rate", 20.0).value)
        config = load_config(Path(directory) if directory else None)
        self.urdf = robot_urdf(config)
        self.declare_parameter("robot_description", self.urdf)
        self.tree = JointTree(self.urdf)
        robot = config.robot
        self.radius = robot.wheels.radius
        self.wheel_frames = robot.wheel_names
        self.estimator = BasePoseEstimator(robot.pitch_names, robot.links.length, robot.wheels.arm_travel)
        self.arms = [arm_joint(w) for w in robot.wheel_names]
        self.marker_period = 1.0 / marker_rate if marker_rate > 0 else 0.0
        self.next_marker = -1.0

        self.pub_description = self.create_publisher(String, topics.ROBOT_DESCRIPTION, topics.LATCHED_QOS)
        self.pub_tf = self.create_publisher(TFMessage, topics.TF, topics.TF_QOS)
        self.pub_tf_static = self.create_publisher(TFMessage, topics.TF_STATIC, topics.TF_STATIC_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, topics.MARKERS, topics.SENSOR_QOS)
        self.pub_terrain = self.create_publisher(MarkerArray, topics.TERRAIN_MARKERS, topics.LATCHED_QOS)
        # every joint state and tracking sample makes a transform: as deep a queue as the writers keep
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_joints, topics.SENSOR_QOS)
        self.create_subscription(WheelTracking, topics.WHEEL_TRACKING, self._on_track, topics.SENSOR_QOS)
        self.create_subscription(ContactForces, topics.CONTACT_FORCES, self._on_contact, topics.SENSOR_SUB_QOS)
        self.create_subscription(TrialStatus, topics.TRIAL_STATUS, self._on_status, topics.EVENT_QOS)
        self.create_subscription(TerrainProfile, topics.TERRAIN, self._on_terrain, topics.LATCHED_QOS)

        if self.publish_links:  # robot_state_publisher publishes its own robot_description
            self.pub_description.publish(String(data=self.urdf))
        static = [Transform(WORLD_FRAME, TRACKWAY_FRAME, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))]
        if self.publish_links:
            static += self.tree.fixed_transforms()
        now = float(self.get_clock().now().nanoseconds) * 1e-9
        self.pub_tf_static.publish(msgconv.tf_to_msg(now, static))
        self.get_logger().info(
            f"robot_description of {len(self.tree.joints)} joints; TF {TRACKWAY_FRAME} -> {BASE_LINK} from "
            f"{topics.WHEEL_TRACKING}" + (f", links from {topics.JOINT_STATES}" if self.publish_links else "")
        )

    def _on_joints(self, msg: JointState) -> None:
        stamp = msgconv.from_time(msg.header.stamp)
        positions = msgconv.joint_positions_from_msg(msg)
        transforms = self.tree.moving_transforms(positions) if self.publish_links else []
        if transforms:
            self.pub_tf.publish(msgconv.tf_to_msg(stamp, transforms))
        self._publish_base(self.estimator.add_joints(stamp, positions))

    def _on_track(self, msg: WheelTracking) -> None:
        self._publish_base(self.estimator.add_track(msgconv.from_time(msg.header.stamp), msg.x, msg.z))

    def _publish_base(self, poses: list[BasePose]) -> None:
        for p in poses:
            # the wheels' arms (S1.4) are not sensed: their drop comes with the base from the tracking
            arms = self.tree.moving_transforms(dict(zip(self.arms, p.arms, strict=True)))
            self.pub_tf.publish(msgconv.tf_to_msg(p.stamp, [base_transform(p.x, p.z, p.phi0), *arms]))

    def _on_contact(self, msg: ContactForces) -> None:
        readings = msgconv.contact_from_msg(msg)
        if readings.stamp < self.next_marker:
            return
        self.next_marker = readings.stamp + self.marker_period
        self.pub_markers.publish(msgconv.force_markers(readings, self.wheel_frames, self.radius))

    def _on_status(self, msg: TrialStatus) -> None:
        self.pub_markers.publish(MarkerArray(markers=[msgconv.phase_marker(msg, BASE_LINK)]))

    def _on_terrain(self, msg: TerrainProfile) -> None:
        stamp = msgconv.from_time(msg.header.stamp)
        marker = msgconv.terrain_marker(stamp, list(msg.x), list(msg.z), TRACKWAY_FRAME)
        self.pub_terrain.publish(MarkerArray(markers=[marker]))


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node: RobotStateNode | None = None
    try:
        node = RobotStateNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except ConfigError as exc:
        print(f"robot_state_node: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
