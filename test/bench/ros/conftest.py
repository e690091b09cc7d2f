"""The ROS bench tests use the node tests' real-DDS fixtures (test/ros/conftest.py): loopback,
a domain of the run's own, one client node a session. scripts/test.sh runs them in .venv, in a
pytest run of their own (rclpy is initialised once a session, by whichever conftest asks first)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reuse import conftest_of  # noqa: E402

_ros = conftest_of("ros")
ros_node = _ros.ros_node
start_node = _ros.start_node
