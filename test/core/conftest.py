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


@pytest.fixture(scope="session", autouse=True)
def warm_kernels():
    """Load the compiled kernels once, as the node does before it serves: a test that times a
    solve (the time budget) must not count numba loading them from its cache."""
    from pso_ik_ros.core.loading import BUILTIN_ROBOTS, load_robot
    from pso_ik_ros.core.warmup import warm_up
    from pso_ik_ros.core.tree import RobotTree
    for name in BUILTIN_ROBOTS:
        robot = load_robot(name)
        if not isinstance(robot, RobotTree):        # a tree's tips are built-in robots too
            warm_up(robot)
