"""A stranger on the trial's graph, in its own process: publishes /motor_commands or a second /clock until SIGINT.

The fault matrix's emulated servos and sensor board are threads of the test process, and whatever else that
process does competes with them for the GIL and the CPU. In a loaded CI run the chain and the board both fell
silent for about a second (30 bus cycles) just as the stranger, then a publisher and a thread of the test
process, began: the trial ended on the silent board instead of the stranger. The cause inside the process was
not pinned down (making the same publisher under a lighter load here stalls a 2 ms ticker by 8 ms at most);
from a process of its own the stranger shares nothing with the emulators.
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rosgraph_msgs.msg import Clock

from snake_msgs.msg import MotorCommand
from snake_ros import topics


def main(argv: list[str]) -> int:
    what = argv[1] if len(argv) > 1 else ""
    if what not in ("motor_commands", "clock"):
        print("usage: _stranger.py motor_commands|clock", file=sys.stderr)
        return 2
    rclpy.init()
    try:
        node = rclpy.create_node("fault_matrix_stranger")
        if what == "motor_commands":
            pub = node.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.DATA_QOS)
            print("publishing", flush=True)
            while rclpy.ok():
                pub.publish(MotorCommand(name=["pitch_3"], mode=[0], goal=[1.5]))
                time.sleep(0.02)
        else:
            clock = node.create_publisher(Clock, topics.CLOCK, 10)
            sec = 1000
            print("publishing", flush=True)
            while rclpy.ok():
                msg = Clock()
                msg.clock.sec = sec
                clock.publish(msg)
                sec += 1
                time.sleep(0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
