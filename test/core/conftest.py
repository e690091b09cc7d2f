"""Core tests run with ROS hidden: while one runs, importing rclpy or a message package fails.

scripts/test.sh runs them in .venv-core, where ROS is not installed at all; the blocker also
holds when they run in the ROS venv (test_solver.py checks a fresh interpreter as well).
"""
import importlib.abc
import sys

import pytest

ROS_MODULES = ("rclpy", "geometry_msgs", "nav_msgs", "trajectory_msgs", "sensor_msgs",
               "std_msgs", "builtin_interfaces", "pso_ik_interfaces")


class _HideRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ROS_MODULES:
            raise ImportError(f"{name} is hidden from the core tests: the core must not need ROS")
        return None


@pytest.fixture(autouse=True)
def hide_ros():
    finder = _HideRos()
    sys.meta_path.insert(0, finder)
    yield
    sys.meta_path.remove(finder)
