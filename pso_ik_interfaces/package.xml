<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pso_ik_interfaces</name>
  <version>0.1.0</version>
  <description>Service, action and message types of the pso_ik_ros inverse-kinematics node:
    SolveIK (one pose to joints), PlanPath and PlanCartesianPath (a nav_msgs/Path to a joint
    trajectory), PathStatus (how much of a Path was solved) and CollisionObject (a world obstacle,
    after moveit_msgs/CollisionObject).</description>
  <maintainer email="pso-ik-ros@example.com">pso_ik_ros developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>shape_msgs</depend>
  <depend>std_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>action_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
