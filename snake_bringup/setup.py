"""Packaging for snake_bringup: pip (editable, in the venv) and colcon (ament_python) both read this."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "snake_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Snake robot developers",
    maintainer_email="dev@snake-robot.invalid",
    description="Launching and running trials, the trial supervisor, MCAP recording, and the snake command.",
    license="Apache-2.0",
    package_data={PACKAGE: ["py.typed"]},
    entry_points={
        "console_scripts": [
            "snake = snake_bringup.cli:main",
            "recorder_node = snake_bringup.recorder_node:main",
            "supervisor_node = snake_bringup.supervisor_node:main",
            "robot_state_node = snake_bringup.robot_state_node:main",
        ],
        "snake.commands": [
            "config = snake_bringup.commands.config",
            "trial = snake_bringup.commands.trial",
            "campaign = snake_bringup.commands.campaign",
            "sweep = snake_bringup.commands.sweep",
            "bench = snake_bringup.commands.bench",
            "demo = snake_bringup.commands.demo",
            "bag = snake_bringup.commands.bag",
        ],
        "snake.bag_commands": [
            "info = snake_bringup.commands.bag_info",
            "repair = snake_bringup.commands.bag_repair",
        ],
    },
)
