"""ROS-independent PSO inverse kinematics (numpy only; PyYAML to read robot files).

    from pso_ik_ros.core import load_robot, IkSolver, PsoParams
    robot = load_robot("sia20d")
    solver = IkSolver(robot, PsoParams.preset("paper"), rng=0)
    result = solver.solve(robot.fk(robot.home))
"""
from .costs import OBJECTIVES, make_cost_fn, pose_errors
from .local import LocalParams
from .paths import circle_path, line_path, square_path
from .pso import PRESETS, PsoParams
from .robot import BUILTIN_ROBOTS, ConfigError, DHRobot, load_robot, robot_from_params
from .rotations import matrix_from_quaternion, quaternion_from_matrix, rotation_angle
from .solver import IkResult, IkSolver, path_joint_steps
from .timing import peak_velocity_ratio, velocity_limited_times

__all__ = [
    "BUILTIN_ROBOTS", "ConfigError", "DHRobot", "IkResult", "IkSolver", "LocalParams",
    "OBJECTIVES", "PRESETS", "PsoParams", "circle_path", "line_path", "load_robot",
    "make_cost_fn", "matrix_from_quaternion", "path_joint_steps", "pose_errors",
    "peak_velocity_ratio", "quaternion_from_matrix", "robot_from_params", "rotation_angle",
    "square_path", "velocity_limited_times",
]
