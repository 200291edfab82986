"""Packaging for snake_controllers: pip (editable, in the venv) and colcon (ament_python) both read this."""

from setuptools import find_packages, setup

PACKAGE = "snake_controllers"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy"],
    zip_safe=False,
    maintainer="Snake robot developers",
    maintainer_email="dev@snake-robot.invalid",
    description="The paper's eight vertical-bending controllers as plugins, and the 100 Hz controller node.",
    license="Apache-2.0",
    package_data={PACKAGE: ["py.typed"]},
    entry_points={
        "console_scripts": [
            "controller_node = snake_controllers.controller_node:main",
        ],
        "snake.commands": [
            "controllers = snake_controllers.commands.controllers",
        ],
        "snake_controllers.controllers": [
            "P = snake_controllers.controllers.p:P",
            "P+HC = snake_controllers.controllers.p_hc:PHc",
            "P+HC-tau = snake_controllers.controllers.p_hc_tau:PHcTau",
            "P+BC(A) = snake_controllers.controllers.p_bc_a:PBcA",
            "P+BC(B) = snake_controllers.controllers.p_bc_b:PBcB",
            "P+BC(C) = snake_controllers.controllers.p_bc_c:PBcC",
            "P+HC+AP(A) = snake_controllers.controllers.p_hc_ap_a:PHcApA",
            "P+HC+AP(B) = snake_controllers.controllers.p_hc_ap_b:PHcApB",
        ],
    },
)
