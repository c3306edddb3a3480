cmake_minimum_required(VERSION 3.8)
project(whisker_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ArmCommand.msg"
  "msg/ContactEvent.msg"
  "msg/ContactPercept.msg"
  "msg/GroundTruth.msg"
  "msg/Percept.msg"
  "msg/Posterior.msg"
  "msg/SessionVariability.msg"
  "msg/StageSetpoint.msg"
  "msg/StageState.msg"
  "msg/WhiskCycle.msg"
  "msg/WhiskerDeflection.msg"
  "srv/Reset.srv"
  "srv/SetPause.srv"
  "srv/SetScene.srv"
  "srv/Step.srv"
  "action/MoveTo.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
