<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The metapackage of the repository: building it, or installing its rosdeps, covers every
     package (colcon's packages-up-to, rosdep's from-paths). It lives in its own folder, not at the
     repository root: colcon (and rosdep) stop descending at a package.xml, so one at the root would
     hide every package below it from a plain `colcon build` in ws/ (README, "On the robot PC"). -->
<package format="3">
  <name>snake_robot</name>
  <version>0.1.0</version>
  <description>Control stack of the vertical-bending snake robot: hardware, twin, controllers, trials, analysis.</description>
  <maintainer email="dev@snake-robot.invalid">Snake robot developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <exec_depend>snake_msgs</exec_depend>
  <exec_depend>snake_core</exec_depend>
  <exec_depend>snake_ros</exec_depend>
  <exec_depend>snake_hw</exec_depend>
  <exec_depend>snake_controllers</exec_depend>
  <exec_depend>snake_bringup</exec_depend>
  <exec_depend>snake_analysis</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
