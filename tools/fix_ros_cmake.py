"""Point the ROS wheels' CMake configs at this venv's Python and numpy headers.

The ros-jazzy wheels are built in a manylinux container, and their CMake config files under
``<prefix>/share/*/cmake`` still name that container's include directories. CMake refuses to
configure a package that includes a non-existent path, so rosidl_generate_interfaces fails until
the strings are rewritten. Idempotent: a second run finds nothing to change.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

BUILDER_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILDER_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main() -> int:
    prefix = Path(sys.prefix)
    replacements = {
        BUILDER_NUMPY_INCLUDE: numpy.get_include(),
        BUILDER_PYTHON_INCLUDE: sysconfig.get_paths()["include"],
    }
    changed = 0
    for path in sorted((prefix / "share").glob("*/cmake/*.cmake")):
        text = path.read_text(encoding="utf-8")
        new = text
        for old, real in replacements.items():
            new = new.replace(old, real)
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed += 1
    print(f"fix_ros_cmake: rewrote {changed} CMake config file(s) under {prefix / 'share'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
