"""The ROS floor under hardware, controllers and bringup: graph names, QoS, message conversions, node entry."""
