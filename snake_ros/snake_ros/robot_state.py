"""What the robot state node publishes, from what the robot publishes: one core for the node and the in-process runner."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from numpy.typing import ArrayLike
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from snake_core.config import SnakeConfig
from snake_core.robot_state import BasePose, BasePoseEstimator
from snake_core.signals import ContactReadings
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
from snake_ros import cdrpack, msgconv, topics


@dataclass(frozen=True)
class Tf:
    """One tf2_msgs/TFMessage: ``transforms`` stamped ``stamp`` (msgconv.tf_to_msg or cdrpack.tf_message)."""

    stamp: float
    transforms: list[Transform]


@dataclass(frozen=True)
class PhaseMarker:
    """One visualization_msgs/MarkerArray with the trial's phase text (msgconv.phase_marker or cdrpack.phase_marker)."""

    stamp: float
    frame: str
    text: str


@dataclass(frozen=True)
class ForceMarkers:
    """One visualization_msgs/MarkerArray of wheel forces (msgconv.force_markers or cdrpack.force_markers)."""

    readings: ContactReadings
    frames: tuple[str, ...]
    radius: float


# (topic, payload) in the order they are to be published: a Tf or ForceMarkers record for /tf,
# /tf_static and the force markers (the in-process runner encodes those straight to CDR, see
# to_cdr), a message for the rest
Out = list[tuple[str, Any]]


def to_msg(payload: Any) -> Any:
    """The ROS message of a payload (a record becomes its message)."""
    if isinstance(payload, Tf):
        return msgconv.tf_to_msg(payload.stamp, payload.transforms)
    if isinstance(payload, ForceMarkers):
        return msgconv.force_markers(payload.readings, payload.frames, payload.radius)
    if isinstance(payload, PhaseMarker):
        return MarkerArray(markers=[msgconv.phase_marker(payload.stamp, payload.frame, payload.text)])
    return payload


def to_cdr(payload: Any) -> bytes | None:
    """The CDR bytes of a record, without building its message (None: a message, to serialise)."""
    if isinstance(payload, Tf):
        return cdrpack.tf_message(payload.stamp, payload.transforms)
    if isinstance(payload, ForceMarkers):
        return cdrpack.force_markers(payload.readings, payload.frames, payload.radius)
    if isinstance(payload, PhaseMarker):
        return cdrpack.phase_marker(payload.stamp, payload.frame, payload.text)
    return None


class RobotStateStream:
    """robot_state_publisher's job from config (links from the joint angles), plus the base from tracking.

    ``publish_links=False`` leaves robot_description and the link frames to a stock
    robot_state_publisher given the same URDF; the stream then gives world -> trackway -> base_link,
    the wheels' arms and the markers only. Each method returns the messages it makes, with their topics.
    """

    def __init__(self, config: SnakeConfig, *, publish_links: bool = True, marker_rate: float = 20.0) -> None:
        robot = config.robot
        self.publish_links = publish_links
        self.urdf = robot_urdf(config)
        self.tree = JointTree(self.urdf)
        self.radius = robot.wheels.radius
        self.wheel_frames = tuple(robot.wheel_names)
        self.pitch_names = robot.pitch_names
        self.estimator = BasePoseEstimator(robot.pitch_names, robot.links.length, robot.wheels.arm_travel)
        self.arms = [arm_joint(w) for w in robot.wheel_names]
        self.marker_period = 1.0 / marker_rate if marker_rate > 0 else 0.0
        self.next_marker = -1.0

    def startup(self, now: float) -> Out:
        """robot_description (when this stream publishes the links) and the static frames."""
        out: Out = []
        if self.publish_links:
            out.append((topics.ROBOT_DESCRIPTION, String(data=self.urdf)))
        static = [Transform(WORLD_FRAME, TRACKWAY_FRAME, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))]
        if self.publish_links:
            static += self.tree.fixed_transforms()
        out.append((topics.TF_STATIC, Tf(now, static)))
        return out

    def joints(self, stamp: float, positions: dict[str, float]) -> Out:
        """One /joint_states sample: the link frames, and the base once tracking covers the stamp."""
        out: Out = []
        if self.publish_links:
            transforms = self.tree.moving_transforms(positions)
            if transforms:
                out.append((topics.TF, Tf(stamp, transforms)))
        return out + self._base(self.estimator.add_joints(stamp, positions))

    def joint_angles(self, stamp: float, angles: Sequence[float]) -> Out:
        """As :meth:`joints`, from the pitch angles in config order (the in-process runner's readings)."""
        return self.joints(stamp, dict(zip(self.pitch_names, (float(a) for a in angles), strict=True)))

    def track(self, stamp: float, x: ArrayLike, z: ArrayLike) -> Out:
        """One /wheel_tracking sample: the base frames it completes."""
        return self._base(self.estimator.add_track(stamp, x, z))

    def _base(self, poses: list[BasePose]) -> Out:
        out: Out = []
        for p in poses:
            # the wheels' arms (S1.4) are not sensed: their drop comes with the base from the tracking
            arms = self.tree.moving_transforms(dict(zip(self.arms, p.arms, strict=True)))
            out.append((topics.TF, Tf(p.stamp, [base_transform(p.x, p.z, p.phi0), *arms])))
        return out

    def contact(self, readings: ContactReadings) -> Out:
        """Force markers on the wheels, at most at the marker rate."""
        if readings.stamp < self.next_marker:
            return []
        # on a grid of the marker period, so a 23 Hz board gives 20 Hz of markers, not every other sample
        self.next_marker = max(self.next_marker + self.marker_period, readings.stamp)
        return [(topics.MARKERS, ForceMarkers(readings, self.wheel_frames, self.radius))]

    def status(self, msg: Any) -> Out:
        """A /trial_status message as the phase text above the robot."""
        text = msgconv.phase_text(msg.controller, msg.case_name, msg.phase, msg.elapsed, msg.outcome, msg.reason)
        return self.phase(msgconv.from_time(msg.header.stamp), text)

    def phase(self, stamp: float, text: str) -> Out:
        """The phase text (msgconv.phase_text) above the robot, as a record (the in-process runner's path)."""
        return [(topics.MARKERS, PhaseMarker(stamp, BASE_LINK, text))]

    def terrain(self, stamp: float, x: Sequence[float], z: Sequence[float]) -> Out:
        """The terrain profile as a line strip in the trackway frame (latched)."""
        marker = msgconv.terrain_marker(stamp, list(x), list(z), TRACKWAY_FRAME)
        return [(topics.TERRAIN_MARKERS, MarkerArray(markers=[marker]))]
