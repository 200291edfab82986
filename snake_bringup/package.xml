<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_bringup</name>
  <version>0.1.0</version>
  <description>Launching and running trials, the trial supervisor, MCAP recording, and the snake command.</description>
  <maintainer email="dev@snake-robot.invalid">Snake robot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>snake_msgs</exec_depend>
  <exec_depend>snake_core</exec_depend>
  <exec_depend>snake_ros</exec_depend>
  <exec_depend>snake_hw</exec_depend>
  <exec_depend>snake_controllers</exec_depend>
  <exec_depend>snake_analysis</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <!-- launch files; robot_state_publisher for the link frames on a stock install; pip keys (rosdep
       runs pip): mcap-ros2-support (brings mcap) for writing bags, rosbags for reading them; zstandard
       compresses the bag writer's chunks (mcap brings it too) -->
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
