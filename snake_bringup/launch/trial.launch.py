"""One trial on a stock ROS 2 Jazzy install: the same nodes and parameters as ``snake trial``.

    ros2 launch snake_bringup trial.launch.py controller:=P+HC case:=i hardware:=sim out:=runs seed:=0

The node list and every parameter come from snake_bringup.launcher.TrialPlan, the code behind
``snake trial``, so the two cannot drift apart. When the supervisor exits (it ends the trial by the
S2.3 rules and leaves the motors safe), the launch shuts down.
"""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from snake_bringup.launcher import TrialPlan
from snake_core.config import load_config
from snake_core.urdf import robot_urdf

ARGS = {
    "controller": ("P+HC", "registered controller name"),
    "case": ("i", "terrain case i..v"),
    "hardware": ("sim", "sim (MuJoCo twin) or real"),
    "out": ("runs", "folder for the trial folder"),
    "seed": ("0", "seed of the twin"),
    "config_dir": ("", "config directory (default: the installed one)"),
    "start": ("", "settle, climb or none (default: settle on the twin, climb on the robot)"),
    "real_time": ("false", "run the twin against the wall clock"),
    "max_duration": ("0.0", "end the trial after this many seconds (0: config)"),
}


def _nodes(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name in ARGS}
    config_dir = Path(arg["config_dir"]) if arg["config_dir"] else None
    plan = TrialPlan(
        controller=arg["controller"],
        case=arg["case"],
        hardware=arg["hardware"],
        seed=int(arg["seed"]),
        out=Path(arg["out"]),
        config_dir=config_dir,
        start=arg["start"],
        real_time=arg["real_time"] == "true",
        max_duration=float(arg["max_duration"]),
    )
    plan.claim_folder()  # a bag is never overwritten: a repeated trial gets a folder of its own
    config = load_config(config_dir)
    actions = []
    for spec in plan.nodes(config):
        params = dict(spec.params)
        if spec.executable == "robot_state_node":
            # a stock install has robot_state_publisher: it publishes the link frames from /joint_states
            params["publish_links"] = False
            actions.append(
                Node(
                    package="robot_state_publisher",
                    executable="robot_state_publisher",
                    output="screen",
                    parameters=[{"robot_description": robot_urdf(config), "use_sim_time": params["use_sim_time"]}],
                )
            )
        actions.append(Node(package=spec.package, executable=spec.executable, output="screen", parameters=[params]))
    supervisor = actions[-1]
    actions.append(
        RegisterEventHandler(
            OnProcessExit(target_action=supervisor, on_exit=[EmitEvent(event=Shutdown(reason="trial ended"))])
        )
    )
    return actions


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=doc) for name, (default, doc) in ARGS.items()]
        + [OpaqueFunction(function=_nodes)]
    )
