"""Check that every package.xml declares, by its rosdep key, each module its Python code imports.

The keys were read from the stock rules: ros/rosdistro rosdep/python.yaml (python3-numpy, python3-scipy,
python3-yaml, python3-serial, python3-matplotlib, and the pip keys python3-mujoco-pip,
python3-rosbags-pip, mcap-ros2-support) and jazzy/distribution.yaml (dynamixel_sdk, launch, launch_ros,
robot_state_publisher, urdfdom_py, the message packages). A module missing from KEYS fails the check,
so a new import needs its key looked up and written here.
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ["snake_core", "snake_ros", "snake_hw", "snake_controllers", "snake_analysis", "snake_bringup"]

# import name -> rosdep key
KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "serial": "python3-serial",
    "matplotlib": "python3-matplotlib",
    "mujoco": "python3-mujoco-pip",
    "rosbags": "python3-rosbags-pip",
    "mcap": "mcap-ros2-support",  # the mcap-ros2-support pip package requires mcap
    "mcap_ros2": "mcap-ros2-support",
    "dynamixel_sdk": "dynamixel_sdk",
    "rclpy": "rclpy",
    "launch": "launch",
    "launch_ros": "launch_ros",
    "urdf_parser_py": "urdfdom_py",
    # mcap's own requirements (no rosdep keys of their own): installed with mcap-ros2-support
    "lz4": "mcap-ros2-support",
    "zstandard": "mcap-ros2-support",
}
# Imported only for an optional feature and without a rosdep key: installed by hand where used.
OPTIONAL = {"ray": "snake campaign/sweep on a Ray cluster (docs/sweeps.md): pip install ray"}
# Analysis-only modules whose rosdep keys were not confirmed in the stock rules: the README's robot-PC
# steps pip-install them into the workspace venv, and requirements.lock pins them here.
PIP_ONLY = {
    "statsmodels": "snake analyze's trial-level statistics (README: pip install statsmodels)",
    "pyarrow": "snake bag export --format parquet (README: pip install pyarrow)",
}
# ROS interface packages are their own keys
INTERFACE_SUFFIXES = ("_msgs", "_srvs", "_interfaces")


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found


def declared(package: str) -> set[str]:
    root = ET.parse(REPO / package / "package.xml").getroot()
    tags = ("depend", "exec_depend", "build_depend", "build_export_depend", "test_depend")
    return {str(el.text).strip() for tag in tags for el in root.iter(tag)}


def main() -> int:
    stdlib = set(sys.stdlib_module_names)
    problems = []
    for package in PACKAGES:
        have = declared(package)
        for path in sorted((REPO / package).rglob("*.py")):
            if path.name == "setup.py":
                continue
            for module in sorted(imports(path) - stdlib - {"__future__", package} - set(OPTIONAL) - set(PIP_ONLY)):
                if module.startswith("snake_") or module.endswith(INTERFACE_SUFFIXES):
                    key = module
                elif module in KEYS:
                    key = KEYS[module]
                else:
                    problems.append(
                        f"{path.relative_to(REPO)}: imports {module}, which has no rosdep key in {__file__}"
                    )
                    continue
                if key not in have:
                    problems.append(
                        f"{package}/package.xml: lacks <exec_depend>{key}</exec_depend> ({path.relative_to(REPO)} imports {module})"
                    )
    for line in sorted(set(problems)):
        print(line, file=sys.stderr)
    if not problems:
        print(f"package.xml dependencies: every import of {len(PACKAGES)} packages is declared by its rosdep key")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
