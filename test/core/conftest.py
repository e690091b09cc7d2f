"""Core tests run with ROS hidden: any import of rclpy or a message package fails here."""
import importlib.abc
import sys

ROS_MODULES = ("rclpy", "geometry_msgs", "nav_msgs", "trajectory_msgs", "sensor_msgs",
               "std_msgs", "builtin_interfaces", "pso_ik_interfaces")


class _HideRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ROS_MODULES:
            raise ImportError(f"{name} is hidden from the core tests: the core must not need ROS")
        return None


sys.meta_path.insert(0, _HideRos())
