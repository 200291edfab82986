<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_analysis</name>
  <version>0.1.0</version>
  <description>Offline analysis of trial bags: the paper's metrics, statistics and figures.</description>
  <maintainer email="dev@snake-robot.invalid">Snake robot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>snake_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <!-- pip key (rosdep installs it with pip): reading bags -->
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
