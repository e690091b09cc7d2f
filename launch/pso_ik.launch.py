"""The pso_ik node with a (mock) joint_trajectory_controller, robot_state_publisher where it is
installed, and RViz if asked.

    ros2 launch pso_ik_ros pso_ik.launch.py          # SIA20D, node + mock controller (+ RSP)
    ros2 launch pso_ik_ros pso_ik.launch.py robot:=sda20d namespace:=right rviz:=true
    ros2 launch pso_ik_ros pso_ik.launch.py robot:=/path/to/my_robot.yaml state_publisher:=false
    ros2 launch pso_ik_ros pso_ik.launch.py viewer:=true  # then open http://localhost:8080

With a real ros2_control cell, start no mock and point the node at the cell's controller and
joint states (the node reads ``joint_states`` and sends ``FollowJointTrajectory`` goals to
``controller_action``, both relative to the namespace):

    ros2 launch pso_ik_ros pso_ik.launch.py controller:=none \
        controller_action:=/arm_controller/follow_joint_trajectory joint_states:=/joint_states

or, to drive the controller through its topic instead of the action, remap the node's
trajectory output onto the controller's input (and leave execute false):

    ros2 run pso_ik_ros pso_ik_node --ros-args \
        -r /pso_ik/joint_trajectory:=/arm_controller/joint_trajectory

Arguments:
  robot            built-in robot (sia20d, sda20d, sda20d_dual: both arms and the torso) or the
                   path of a params file (config/*.yaml form: a DH ``robot:`` block,
                   ``robot_description`` + base_link/tip_link, or a ``robot.tree``)
  namespace        namespace of every node started ('' = none): the service is then
                   /<namespace>/pso_ik/solve_ik
  state_publisher  start robot_state_publisher with the robot's URDF: for a DH robot the text
                   ``pso-ik-urdf <robot>`` prints, for a URDF robot its robot_description
  rviz             start rviz2 with rviz/pso_ik.rviz (RobotModel, TF, ~/path_markers,
                   ~/collision_markers), its topics and fixed frame adapted to the namespace
                   and the robot's base frame (where rviz2 is installed)
  controller       mock: start mock_joint_trajectory_controller (pso_ik_ros/mock_controller.py,
                   a stand-in for ros2_control's joint_trajectory_controller with mock
                   hardware: it executes FollowJointTrajectory goals and publishes
                   joint_states at 100 Hz from the robot's home); none: start none
  controller_action  the node's controller_action parameter (default
                   joint_trajectory_controller/follow_joint_trajectory, the mock's)
  joint_states     the topic the node reads the robot's state from (default joint_states,
                   relative: <namespace>/joint_states)
  execute          the node's execute parameter: send Paths from ~/path to the controller
  viewer           start pso_ik_viewer (pso_ik_ros/viewer.py): the robot, its paths and
                   obstacles and a target gizmo in a browser at http://localhost:<viewer_port>
                   (no RViz needed)
  viewer_port      its port (default 8080)

robot_state_publisher and rviz2 are C++ and not on PyPI: where they are not installed, the
launch logs so and goes on without them.

The node gets the params file itself (``parameters=[file]``), as ``--params-file`` would give it.
"""
import os
import tempfile

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from ament_index_python.packages import PackageNotFoundError
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "pso_ik_ros"
BUILTIN_ROBOTS = ("sia20d", "sda20d", "sda20d_dual")


def _params_file(robot: str, share: str) -> str:
    if robot in BUILTIN_ROBOTS:
        return os.path.join(share, "config", f"{robot}.yaml")
    path = os.path.abspath(os.path.expanduser(robot))
    if not os.path.isfile(path):
        raise RuntimeError(f"robot:={robot!r} is neither a built-in robot "
                           f"({', '.join(BUILTIN_ROBOTS)}) nor an existing params file")
    return path


def _robot_description(params_file: str):
    """(URDF text, base frame) of the robot in ``params_file``."""
    from pso_ik_ros.core import (RobotTree, flat_parameters, load_robot, urdf_from_robot,
                                 urdf_from_tree)

    robot = load_robot(params_file)
    urdf = flat_parameters(params_file).get("robot_description")
    if not urdf:                                  # a DH robot: what `pso-ik-urdf FILE` prints
        urdf = (urdf_from_tree if isinstance(robot, RobotTree) else urdf_from_robot)(robot)
    return urdf, robot.base_frame


def _is_tree(params_file: str) -> bool:
    """Whether the robot file describes a robot with several tips (robot.tree: sda20d_dual)."""
    from pso_ik_ros.core import flat_parameters

    return "robot.tree.first" in flat_parameters(params_file)


def _rviz_config(share: str, namespace: str, base_frame: str) -> str:
    """rviz/pso_ik.rviz, or a copy of it with the namespaced topics and the base frame."""
    path = os.path.join(share, "rviz", "pso_ik.rviz")
    prefix = f"/{namespace.strip('/')}" if namespace.strip("/") else ""
    if not prefix and base_frame == "base_link":
        return path
    with open(path) as f:
        text = f.read()
    text = (text.replace("Value: /robot_description", f"Value: {prefix}/robot_description")
            .replace("Value: /pso_ik/path_markers", f"Value: {prefix}/pso_ik/path_markers")
            .replace("Value: /pso_ik/collision_markers",
                     f"Value: {prefix}/pso_ik/collision_markers")
            .replace("Fixed Frame: base_link", f"Fixed Frame: {base_frame}"))
    handle, copy = tempfile.mkstemp(prefix="pso_ik_", suffix=".rviz")
    with os.fdopen(handle, "w") as f:
        f.write(text)
    return copy


def _installed(package: str) -> bool:
    try:
        get_package_share_directory(package)
    except PackageNotFoundError:
        return False
    return True


def _launch_setup(context, *args, **kwargs):
    share = get_package_share_directory(PACKAGE)
    robot = LaunchConfiguration("robot").perform(context)
    namespace = LaunchConfiguration("namespace").perform(context)
    state_publisher = LaunchConfiguration("state_publisher").perform(context) == "true"
    rviz = LaunchConfiguration("rviz").perform(context) == "true"
    controller = LaunchConfiguration("controller").perform(context)
    joint_states = LaunchConfiguration("joint_states").perform(context)
    params_file = _params_file(robot, share)
    overrides = {"controller_action": LaunchConfiguration("controller_action").perform(context),
                 "execute": LaunchConfiguration("execute").perform(context) == "true"}
    remappings = [] if joint_states == "joint_states" else [("joint_states", joint_states)]

    actions = [
        LogInfo(msg=f"pso_ik: robot {robot!r} from {params_file}; controller {controller}"),
        # a robot with several tips is read by the node itself (robot_config): its file holds
        # the tree, which no node parameter declares
        Node(package=PACKAGE, executable="pso_ik_node", name="pso_ik", namespace=namespace,
             parameters=([{"robot_config": params_file}] if _is_tree(params_file)
                         else [params_file]) + [overrides],
             remappings=remappings, output="screen", emulate_tty=True),
    ]
    if controller == "mock":
        actions.append(Node(package=PACKAGE, executable="mock_joint_trajectory_controller",
                            name="joint_trajectory_controller", namespace=namespace,
                            parameters=[{"robot_config": params_file}],
                            remappings=remappings, output="screen", emulate_tty=True))
    for wanted, package in ((state_publisher, "robot_state_publisher"), (rviz, "rviz2")):
        if wanted and not _installed(package):
            actions.append(LogInfo(msg=f"pso_ik: {package} is not installed (it is C++, not on "
                                       f"PyPI): starting without it"))
    if LaunchConfiguration("viewer", default="false").perform(context) == "true":
        # the viewer reads the same robot file and the node's topics in the same namespace
        actions.append(Node(package=PACKAGE, executable="pso_ik_viewer", name="pso_ik_viewer",
                            namespace=namespace, output="screen", emulate_tty=True,
                            parameters=[{"robot_config": params_file, "ik_node": "pso_ik",
                                         "port": int(LaunchConfiguration(
                                             "viewer_port", default="8080").perform(context)),
                                         "controller_action": overrides["controller_action"]}],
                            remappings=remappings))
    state_publisher = state_publisher and _installed("robot_state_publisher")
    rviz = rviz and _installed("rviz2")
    if state_publisher or rviz:
        urdf, base_frame = _robot_description(params_file)
    if state_publisher:
        # robot_state_publisher (C++) publishes <namespace>/robot_description and the TF of
        # the joint states it receives on <namespace>/joint_states.
        actions.append(Node(package="robot_state_publisher", executable="robot_state_publisher",
                            namespace=namespace, output="screen",
                            parameters=[{"robot_description": urdf}]))
    if rviz:
        actions.append(Node(package="rviz2", executable="rviz2", namespace=namespace,
                            arguments=["-d", _rviz_config(share, namespace, base_frame)],
                            output="screen"))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value="sia20d",
                              description="built-in robot (sia20d, sda20d, sda20d_dual) or "
                                          "params-file path"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the nodes ('' = none)"),
        DeclareLaunchArgument("rviz", default_value="false", choices=["true", "false"],
                              description="start rviz2 with rviz/pso_ik.rviz"),
        DeclareLaunchArgument("state_publisher", default_value="true",
                              choices=["true", "false"],
                              description="start robot_state_publisher with the robot's URDF "
                                          "(where it is installed)"),
        DeclareLaunchArgument("controller", default_value="mock", choices=["mock", "none"],
                              description="mock: start mock_joint_trajectory_controller"),
        DeclareLaunchArgument("controller_action",
                              default_value="joint_trajectory_controller/follow_joint_trajectory",
                              description="FollowJointTrajectory action the node executes on"),
        DeclareLaunchArgument("joint_states", default_value="joint_states",
                              description="topic of the robot's joint states"),
        DeclareLaunchArgument("execute", default_value="false", choices=["true", "false"],
                              description="execute Paths from ~/path through the controller"),
        DeclareLaunchArgument("viewer", default_value="false", choices=["true", "false"],
                              description="start pso_ik_viewer, the browser viewer"),
        DeclareLaunchArgument("viewer_port", default_value="8080",
                              description="port of the viewer's page"),
        OpaqueFunction(function=_launch_setup),
    ])
