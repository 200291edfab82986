"""ROS-free rosbag2 recording: message definitions, the MCAP bag writer, the threaded recorder, repair."""
