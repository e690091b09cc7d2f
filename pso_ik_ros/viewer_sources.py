"""Where the browser viewer (:mod:`.viewer`) gets what it draws: the robot's URDF from a
robot_config (built-in robot or params file), mesh packages from the ament index, names resolved
in its namespace, and the ``joint_states`` read at its redraw rate rather than on arrival."""
from __future__ import annotations

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from .core import load_robot
from .core.loading import flat_parameters
from .core.tree import RobotTree
from .core.urdf import urdf_from_robot, urdf_from_tree


def urdf_of_config(config: str) -> str:
    """The URDF of a robot_config (built-in name or params file): its robot_description, or
    for a DH robot the text ``pso-ik-urdf`` prints. ValueError/ConfigError naming the file."""
    flat = flat_parameters(config) if config.endswith((".yaml", ".yml")) else {}
    if flat.get("robot_description"):
        return flat["robot_description"]
    robot = load_robot(config)
    return (urdf_from_tree if isinstance(robot, RobotTree) else urdf_from_robot)(robot)


def resolve_name(namespace: str, name: str) -> str:
    """``name`` in ``namespace`` unless it is absolute (starts with "/")."""
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def share_directory(package: str) -> str:
    """A package's share directory from the ament index (PackageNotFoundError if none)."""
    from ament_index_python.packages import get_package_share_directory
    return get_package_share_directory(package)


class JointStatesTaker:
    """``joint_states`` taken when the viewer redraws, not on arrival: at 100 Hz, waking the
    executor for each message cost the viewer more than drawing (about 0.8 ms of rclpy per
    wake-up). The subscription lives on a node of its own (``<owner>_joint_states``, in the
    owner's namespace and context, no parameter services) that no executor spins; its queue
    keeps the newest ``depth`` messages (best effort, as sensor data). ``topic``: the resolved
    (absolute) name, e.g. ``owner.resolve_topic_name("joint_states")``. :attr:`taken` counts
    the messages taken."""

    def __init__(self, owner: Node, topic: str, depth: int = 1):
        self._node = rclpy.create_node(
            f"{owner.get_name()}_joint_states", namespace=owner.get_namespace(),
            context=owner.context, use_global_arguments=False, start_parameter_services=False,
            enable_rosout=False)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)
        self._subscription = self._node.create_subscription(JointState, topic,
                                                            lambda _msg: None, qos)
        self.taken = 0

    def take(self) -> JointState | None:
        """The newest message since the last call (None: none came)."""
        latest = None
        handle = self._subscription.handle
        with handle:
            while True:
                taken = handle.take_message(JointState, False)
                if taken is None:
                    return latest
                latest = taken[0]
                self.taken += 1

    def destroy(self) -> None:
        self._node.destroy_node()
