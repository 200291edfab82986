"""Check a colcon install space: every package registered, every node where ``ros2 run`` looks for it."""

from __future__ import annotations

import configparser
import sys
from pathlib import Path

PACKAGES = [
    "snake_robot",
    "snake_msgs",
    "snake_core",
    "snake_ros",
    "snake_hw",
    "snake_controllers",
    "snake_analysis",
    "snake_bringup",
]


def main(install: str) -> int:
    root = Path(install)
    problems = []
    for pkg in PACKAGES:
        marker = root / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg
        if not marker.is_file():
            problems.append(f"{pkg}: not registered in the ament index ({marker} missing)")
        for ep_file in (root / pkg).glob("lib/python3*/site-packages/*.egg-info/entry_points.txt"):
            parser = configparser.ConfigParser()
            parser.read(ep_file)
            if parser.has_section("console_scripts"):
                for script in parser["console_scripts"]:
                    exe = root / pkg / "lib" / pkg / script
                    if not exe.is_file():
                        problems.append(f"{pkg}: executable {script} not at {exe} (ros2 run would miss it)")
    if not (root / "snake_msgs" / "share" / "snake_msgs" / "msg" / "MotorStates.msg").is_file():
        problems.append("snake_msgs: message definitions not installed")
    for line in problems:
        print(f"colcon install: {line}", file=sys.stderr)
    if not problems:
        print(f"colcon install at {root}: {len(PACKAGES)} packages registered, node executables in place")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1]))
