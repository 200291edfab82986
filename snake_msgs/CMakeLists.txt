cmake_minimum_required(VERSION 3.16)
project(snake_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(diagnostic_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/MotorStates.msg"
  "msg/MotorCommand.msg"
  "msg/ContactForces.msg"
  "msg/LinkPitches.msg"
  "msg/WheelTracking.msg"
  "msg/TerrainProfile.msg"
  "msg/ControllerStatus.msg"
  "msg/TrialStatus.msg"
  "srv/SetTorque.srv"
  "srv/RebootMotors.srv"
  "srv/SetOperatingMode.srv"
  DEPENDENCIES std_msgs builtin_interfaces diagnostic_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
