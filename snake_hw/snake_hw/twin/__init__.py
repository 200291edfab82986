"""The MuJoCo physics twin of the robot on the paper's trackway (ROS-free; docs/twin.md)."""

from snake_hw.twin.model import ModelOptions, build_mjcf
from snake_hw.twin.twin import Trip, Twin, TwinError, TwinReadings, energy_bound

__all__ = ["ModelOptions", "Trip", "Twin", "TwinError", "TwinReadings", "build_mjcf", "energy_bound"]
