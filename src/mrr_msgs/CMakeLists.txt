cmake_minimum_required(VERSION 3.8)
project(mrr_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ModuleState.msg"
  "msg/ModuleCommand.msg"
  "msg/DoorState.msg"
  "msg/WristState.msg"
  "msg/WristCommand.msg"
  "srv/SetMode.srv"
  "srv/SetCartPose.srv"
  "srv/Snapshot.srv"
  "action/OpenDoor.action"
  DEPENDENCIES std_msgs geometry_msgs builtin_interfaces action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
