"""Packaging for snake_hw: pip (editable, in the venv) and colcon (ament_python) both read this."""

from setuptools import find_packages, setup

PACKAGE = "snake_hw"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Snake robot developers",
    maintainer_email="dev@snake-robot.invalid",
    description="Hardware side: Dynamixel bus node, FSR/IMU serial bridge, MuJoCo mock hardware, and their device emulators.",
    license="Apache-2.0",
    package_data={PACKAGE: ["py.typed"]},
    entry_points={
        "console_scripts": [
            "dynamixel_bus_node = snake_hw.bus_node:main",
            "fsr_imu_bridge_node = snake_hw.bridge_node:main",
            "mock_hardware_node = snake_hw.mock_hardware_node:main",
        ],
        "snake.commands": [
            "calibrate = snake_hw.commands.calibrate",
        ],
    },
)
