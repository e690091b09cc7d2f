<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pso_ik_ros</name>
  <version>0.1.0</version>
  <description>PSO inverse kinematics and Cartesian trajectories for redundant 7- and 8-DOF arms
    with a unit-quaternion objective (Yaskawa SIA20D / SDA20D presets), as a ROS 2 node.</description>
  <maintainer email="pso-ik-ros@example.com">pso_ik_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>shape_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>pso_ik_interfaces</exec_depend>
  <!-- FollowJointTrajectory: pso_ik_ros/execution.py and pso_ik_ros/mock_controller.py -->
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>unique_identifier_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- the compiled kernels of pso_ik_ros/core/kernels/ -->
  <exec_depend>python3-numba</exec_depend>
  <!-- toppra (trajectory timing, pso_ik_ros/core/timing.py) is on PyPI only and rosdep has no key
       for it: `pip install toppra` (scripts/setup_ros.sh does; setup.py install_requires names it).
       A key such as python3-toppra-pip would first have to be added to rosdistro's python.yaml;
       an unknown key here would make `rosdep install` fail for the whole workspace. -->
  <exec_depend>python3-scipy</exec_depend>

  <!-- pso_ik_viewer, the browser viewer: viser and yourdfpy are on PyPI only (no rosdep key):
       `pip install .[viewer]` (scripts/setup_ros.sh does) -->

  <test_depend>python3-pytest</test_depend>
  <!-- test/ros/test_viewer.py: Debian's chromium (apt) driven by playwright (PyPI,
       .[viewer-test]); .ci/run installs both when missing -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
