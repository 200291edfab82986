<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_hw</name>
  <version>0.1.0</version>
  <description>Hardware side: Dynamixel bus node, FSR/IMU serial bridge, MuJoCo mock hardware, and their device emulators.</description>
  <maintainer email="dev@snake-robot.invalid">Snake robot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>snake_msgs</exec_depend>
  <exec_depend>snake_core</exec_depend>
  <exec_depend>snake_ros</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <!-- the ROBOTIS SDK (ros-jazzy-dynamixel-sdk); MuJoCo for the twin is a pip key (rosdep runs pip) -->
  <exec_depend>dynamixel_sdk</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
