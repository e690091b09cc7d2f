r"""pso-ik-urdf: print a URDF of a robot (built-in name or params file) for robot_state_publisher.

    pso-ik-urdf sia20d > sia20d.urdf
    ros2 run robot_state_publisher robot_state_publisher --ros-args \\
        -p robot_description:="$(pso-ik-urdf sia20d)"

Links, joints with limits and velocities, cylinder visuals; base link = the robot's base_frame,
last link = its tool_frame (a tool offset is a fixed joint). The writer is
:func:`pso_ik_ros.core.urdf_from_robot`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .core import (BUILTIN_ROBOTS, ConfigError, RobotTree, load_robot, urdf_from_robot,
                   urdf_from_tree)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-urdf", description=__doc__.split("\n")[0])
    parser.add_argument("robot", help=f"built-in name ({', '.join(BUILTIN_ROBOTS)}) or "
                        "params-file "
                                      f"path")
    parser.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    parser.add_argument("--radius", type=float, default=0.04,
                        help="radius of the link cylinders [m] (default 0.04)")
    args = parser.parse_args(argv)
    if args.radius <= 0:
        parser.error("--radius must be > 0 (metres)")
    try:
        robot = load_robot(args.robot)
        write = urdf_from_tree if isinstance(robot, RobotTree) else urdf_from_robot
        text = write(robot, radius=args.radius)
    except (ConfigError, ValueError) as exc:
        print(f"pso-ik-urdf: {exc}", file=sys.stderr)
        return 2
    if args.output:
        Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
