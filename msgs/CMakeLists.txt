cmake_minimum_required(VERSION 3.8)
project(twin_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ArmState.msg" "msg/ApproachCommand.msg" "msg/RegolithEstimate.msg"
  "srv/Step.srv" "srv/RunUntil.srv"
  DEPENDENCIES std_msgs geometry_msgs builtin_interfaces)
ament_package()
