"""Topic and service names of the trial graph, and their QoS, shared by every node (docs/interfaces.md)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

MOTOR_STATES = "/motor_states"
MOTOR_COMMANDS = "/motor_commands"
CONTACT_FORCES = "/contact_forces"
IMU = "/imu"
LINK_PITCHES = "/link_pitches"
WHEEL_TRACKING = "/wheel_tracking"
TERRAIN = "/terrain"
CONTROLLER_STATUS = "/controller_status"
TRIAL_STATUS = "/trial_status"
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"

SRV_SET_TORQUE = "/motors/set_torque"
SRV_REBOOT = "/motors/reboot"
SRV_SET_MODE = "/motors/set_mode"
SRV_TRIGGER_PROPAGATION = "/climb/trigger_propagation"
SRV_TWIN_SETTLE = "/twin/settle"
SRV_TWIN_CONDITIONS = "/twin/apply_conditions"
SRV_CONTROLLER_START = "/controller/start"
SRV_CONTROLLER_STOP = "/controller/stop"
SRV_RECORDER_STOP = "/recorder/stop"
SRV_TRIAL_ABORT = "/trial/abort"

# Every data topic is reliable with a deep queue: the recorder must lose nothing at 100 Hz even when
# it falls behind for a second, and a late command is better than a silently dropped one.
# Publishers offer transient-local durability so that a recorder whose subscription matches a moment
# late (DDS discovery on a busy machine) still receives what was published before: the writer keeps
# the last 1000 messages (10 s at 100 Hz). Ordinary subscribers ask for volatile (SUB_QOS) and get
# only new messages, as rosbag2 does for its own late-joining readers.
DATA_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

SUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Published once and kept for late joiners (terrain profile, trial metadata).
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# The nodes that may publish MOTOR_COMMANDS (contract 4): the controller, and the supervisor while it
# climbs (S2.2). The bus and mock nodes refuse commands while any other node publishes there.
COMMANDERS = ("/controller", "/trial_supervisor")
