"""pso-ik-collision-matrix: a robot's collision pairs in contact at home, always or never.

    pso-ik-collision-matrix sda20d --samples 1000    # a built-in name or a params file

The element pairs of a robot's collision model
(:func:`pso_ik_ros.core.collision_sources.load_collision_model`) in contact at home, in every
one of the random configurations or in none of them, as MoveIt Setup Assistant builds its
collision matrix (:func:`pso_ik_ros.core.collision.collision_matrix`), and a ``disabled_pairs``
line of the pairs always or never in contact, to paste into ``robot.collision``.
"""
from __future__ import annotations

import argparse
import sys

from .core import BUILTIN_ROBOTS, load_robot
from .core.collision import collision_matrix
from .core.collision_sources import load_collision_model


def main(argv=None) -> int:
    """pso-ik-collision-matrix ROBOT [--samples N] [--seed S]: 0 when the matrix was printed, 1
    when the robot has no collision geometry."""
    parser = argparse.ArgumentParser(prog="pso-ik-collision-matrix",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("robot", help=f"{', '.join(BUILTIN_ROBOTS)} or a params file")
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    robot = load_robot(args.robot)
    model, warnings = load_collision_model(robot, args.robot)
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if model is None:
        print(f"{args.robot}: no collision geometry", file=sys.stderr)
        return 1
    matrix = collision_matrix(model, args.samples, args.seed, robot.home)
    print(f"# {args.robot}: {len(model.elements)} elements, {len(model.pairs)} pairs checked, "
          f"{args.samples} random configurations (seed {args.seed})")
    for what, pairs in matrix.items():
        print(f"{what}: " + (", ".join(f"{a}-{b}" for a, b in pairs) or "none"))
    suggested = matrix["always"] + matrix["never"]
    print("disabled_pairs: [" + ", ".join(f"{a}, {b}" for a, b in suggested) + "]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
