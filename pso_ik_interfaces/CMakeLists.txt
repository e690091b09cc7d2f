cmake_minimum_required(VERSION 3.8)
project(pso_ik_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(shape_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "srv/SolveIK.srv"
  "srv/PlanPath.srv"
  "srv/SolveMultiIK.srv"
  "srv/PlanDualPath.srv"
  "msg/PathStatus.msg"
  "msg/CollisionObject.msg"
  "msg/PoseTolerance.msg"
  "msg/DualPathStatus.msg"
  "action/PlanCartesianPath.action"
  "action/PlanDualPath.action"
  DEPENDENCIES builtin_interfaces geometry_msgs nav_msgs sensor_msgs shape_msgs std_msgs
    trajectory_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
