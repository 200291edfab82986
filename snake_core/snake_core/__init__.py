"""ROS-free core shared by every package: config, sign conventions, kinematics, FSR model, terrain."""

__version__ = "0.1.0"
