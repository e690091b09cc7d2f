"""ROS-independent PSO inverse kinematics (numpy, and numba for the compiled kernels; PyYAML to
read robot files).

from pso_ik_ros.core import load_robot, IkSolver, PsoParams
robot = load_robot("sia20d")
solver = IkSolver(robot, PsoParams.preset("paper"), rng=0)
result = solver.solve(robot.fk(robot.home))

robot = robot_from_urdf(urdf_text, "panda_link0", "panda_link8")   # or any URDF chain
"""
from .costs import OBJECTIVES, make_cost_fn, make_goal_cost, pose_errors
from .loading import (BUILTIN_ROBOTS, builtin_config_path, flat_parameters, load_robot,
                      read_ros_parameters, robot_file)
from .local import LocalParams
from .paths import circle_path, line_path, square_path
from .pso import PRESETS, PsoParams
from .robot import ConfigError, DHRobot, Robot, robot_from_params
from .rotations import matrix_from_quaternion, quaternion_from_matrix, rotation_angle
from .modes import MODES, Goals, SearchParams
from .results import IkResult, path_joint_steps
from .solver import IkSolver
from .planner import PathPlan, PlanAborted, PlannerParams, plan_path
from .approach import Approach, ApproachRefused, plan_approach
from .targets import random_targets, tool_down_targets
from .tolerances import Tolerances
from .pose_tolerance import EXACT, PoseTolerance
from .timing import (TimedPath, peak_velocity_ratio, sample_quintic, time_from_stamps,
                     time_parameterize, velocity_limited_times)
from .urdf import (robot_from_description, robot_from_urdf, tree_from_urdf, urdf_from_robot,
                   urdf_from_tree)
from .tree import RobotTree, mirrored_robot

__all__ = [
    "BUILTIN_ROBOTS", "ConfigError", "DHRobot", "IkResult", "IkSolver", "LocalParams",
    "OBJECTIVES", "PRESETS", "PsoParams", "circle_path", "line_path", "load_robot",
    "make_cost_fn", "matrix_from_quaternion", "path_joint_steps", "pose_errors",
    "peak_velocity_ratio", "quaternion_from_matrix", "robot_from_params", "rotation_angle",
    "Robot", "robot_from_description", "robot_from_urdf", "random_targets", "square_path",
    "tool_down_targets", "urdf_from_robot", "velocity_limited_times", "TimedPath",
    "time_parameterize", "time_from_stamps", "sample_quintic", "builtin_config_path",
    "flat_parameters", "read_ros_parameters", "robot_file", "MODES", "Goals",
    "SearchParams", "PathPlan", "PlanAborted", "PlannerParams", "plan_path",
    "make_goal_cost", "PoseTolerance", "EXACT",
    "Approach", "ApproachRefused", "plan_approach",
    "Tolerances", "RobotTree", "mirrored_robot", "tree_from_urdf", "urdf_from_tree",
]
