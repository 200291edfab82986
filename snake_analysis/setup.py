"""Packaging for snake_analysis: pip (editable, in the venv) and colcon (ament_python) both read this."""

from setuptools import find_packages, setup

PACKAGE = "snake_analysis"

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
    description="Offline analysis of trial bags: the paper's metrics, statistics and figures.",
    license="Apache-2.0",
    package_data={PACKAGE: ["py.typed"]},
    entry_points={
        "snake.commands": [
            "analyze = snake_analysis.commands.analyze",
        ],
        "snake.bag_commands": [
            "export = snake_analysis.commands.export",
        ],
    },
)
