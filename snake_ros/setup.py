"""Packaging for snake_ros: pip (editable, in the venv) and colcon (ament_python) both read this."""

from setuptools import find_packages, setup

PACKAGE = "snake_ros"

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
    description="The ROS floor shared by hardware, controllers and bringup: topic and service names, QoS profiles, message conversions, the node entry helper.",
    license="Apache-2.0",
    package_data={PACKAGE: ["py.typed"]},
)
