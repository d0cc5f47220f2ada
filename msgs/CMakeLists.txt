# baryon_msgs: the ament package of baryon's own interfaces, built with
# colcon like any ROS 2 message package (scripts/tests/test_baryon_msgs.py
# builds it with the Jazzy build tools from PyPI and receives /baryon/stats
# through it in a stock rclpy node).
cmake_minimum_required(VERSION 3.8)
project(baryon_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GalaxyStats.msg"
  "msg/BranchComparison.msg"
  "srv/Branch.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
