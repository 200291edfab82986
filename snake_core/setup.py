"""Packaging for snake_core: pip (editable, in the venv) and colcon (ament_python) both read this."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "snake_core"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("../config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Snake robot developers",
    maintainer_email="dev@snake-robot.invalid",
    description="ROS-free core shared by the suite: validated config, sign conventions, kinematics, FSR model, terrain.",
    license="Apache-2.0",
    package_data={PACKAGE: ["py.typed"]},
    entry_points={},
)
