"""Topic and service names of the trial graph, and their QoS, shared by every node (docs/interfaces.md)."""

from __future__ import annotations

from rclpy.duration import Duration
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
JOINT_STATES = "/joint_states"
TF = "/tf"
TF_STATIC = "/tf_static"
ROBOT_DESCRIPTION = "/robot_description"
MARKERS = "/markers"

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

TERRAIN_MARKERS = "/markers/terrain"

# The robot's managed (lifecycle) nodes: the bringup drives each to active before a trial.
BUS_NODE = "dynamixel_bus"
BRIDGE_NODE = "fsr_imu_bridge"
HARDWARE_NODES = (BUS_NODE, BRIDGE_NODE)
MOCK_NODE = "mock_hardware"
# The nodes that take MOTOR_COMMANDS and judge their senders (the command guard, docs/safety.md).
COMMANDED_NODES = (BUS_NODE, MOCK_NODE)

# QoS by role (docs/interfaces.md, "QoS"). Every profile is reliable: a real-time consumer here
# would rather wait a cycle than lose one (the lockstep twin counts the controller's replies), and a
# recorder can only be lossless on a reliable writer. Nothing but the latched topics is transient
# local: a node that joins late gets the next message, never a replay of stale ones, and a bus node
# that restarts mid-trial must not execute old goals. The recorder loses nothing because the
# supervisor starts a trial only once the recorder records every trial topic, and its own
# subscriptions (snake_bringup.recorder_node.subscription_qos) keep a deep queue.
COMMAND_DEADLINE = Duration(seconds=0.05)  # 5 cycles at 100 Hz: the bus node's goal hold is a few cycles

# Commands (/motor_commands): the newest goals matter, old ones are dangerous. Small depth,
# volatile; the writer offers a deadline so a commander that stops publishing shows as a missed
# deadline (the bus node's command guard is what acts: a goal is held for a few cycles at most).
# Subscribers request no deadline, so any publisher's commands still match (and are then judged
# by the guard, not silently unmatched by QoS).
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    deadline=COMMAND_DEADLINE,
)
COMMAND_SUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Sensor streams at 60-100 Hz (/motor_states, /joint_states, /contact_forces, /imu, /link_pitches,
# /wheel_tracking): the writer keeps 1 s (100 messages) for a reader that falls behind for a
# moment (the recorder); a real-time reader keeps 10 and works on the newest.
SENSOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
SENSOR_SUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Events (/controller_status, /trial_status, /diagnostics): every message may end a trial, so
# readers keep as deep a queue as writers do.
EVENT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# /trial_status: an event stream that a supervisor also reads to find a second supervisor, even one
# that was there only for a moment, so its writers keep their history for late joiners.
TRIAL_STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# Published once and kept for late joiners (terrain profile, robot_description, terrain markers).
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# tf2_ros's own broadcaster profiles: /tf keeps the last 100; /tf_static is one latched message
# that holds every static transform.
TF_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
TF_STATIC_QOS = LATCHED_QOS

# The earlier names, kept for code written against them: a sensor-stream writer and an event reader.
DATA_QOS = SENSOR_QOS
SUB_QOS = EVENT_QOS

# Each topic's (publisher, subscriber) profile, for tools and the docs test.
ROLES: dict[str, tuple[str, QoSProfile, QoSProfile]] = {
    MOTOR_COMMANDS: ("command", COMMAND_QOS, COMMAND_SUB_QOS),
    MOTOR_STATES: ("sensor", SENSOR_QOS, SENSOR_SUB_QOS),
    JOINT_STATES: ("sensor", SENSOR_QOS, SENSOR_SUB_QOS),
    CONTACT_FORCES: ("sensor", SENSOR_QOS, SENSOR_SUB_QOS),
    IMU: ("sensor", SENSOR_QOS, SENSOR_SUB_QOS),
    LINK_PITCHES: ("sensor", SENSOR_QOS, SENSOR_SUB_QOS),
    WHEEL_TRACKING: ("sensor", SENSOR_QOS, SENSOR_SUB_QOS),
    CONTROLLER_STATUS: ("event", EVENT_QOS, EVENT_QOS),
    TRIAL_STATUS: ("event", TRIAL_STATUS_QOS, TRIAL_STATUS_QOS),
    DIAGNOSTICS: ("event", EVENT_QOS, EVENT_QOS),
    MARKERS: ("sensor", SENSOR_QOS, SENSOR_SUB_QOS),
    TF: ("tf", TF_QOS, TF_QOS),
    TF_STATIC: ("latched", TF_STATIC_QOS, TF_STATIC_QOS),
    TERRAIN: ("latched", LATCHED_QOS, LATCHED_QOS),
    TERRAIN_MARKERS: ("latched", LATCHED_QOS, LATCHED_QOS),
    ROBOT_DESCRIPTION: ("latched", LATCHED_QOS, LATCHED_QOS),
}

# The nodes that may publish MOTOR_COMMANDS (contract 4): the controller, and the supervisor while it
# climbs (S2.2). The bus and mock nodes refuse commands while any other node publishes there.
COMMANDERS = ("/controller", "/trial_supervisor")
