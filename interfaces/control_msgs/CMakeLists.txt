cmake_minimum_required(VERSION 3.5)
project(control_msgs)

# A subset of upstream's control_msgs (ros-controls/control_msgs, jazzy): only the gripper
# interfaces that bubble-cell uses, with the definitions as upstream has them.
if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GripperCommand.msg"
  "action/GripperCommand.action"
  "action/ParallelGripperCommand.action"
  DEPENDENCIES action_msgs builtin_interfaces sensor_msgs std_msgs
)

ament_package()
