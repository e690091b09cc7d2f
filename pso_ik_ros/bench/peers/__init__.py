"""pso-ik-bench peers: this solver beside TRAC-IK, Robotics Toolbox ik_LM, ikpy and pyswarms.

Every solver gets the same targets (random reachable poses, tool-down poses, the paper's square
tracked pose by pose), its URDF from our config (``urdf_from_robot``), and the same success test
judged by OUR forward kinematics on the joints it returns: position error <= 1e-6 m, orientation
error <= 1e-5 rad, joints inside our limits. A peer whose own FK disagrees with ours (at a few
random configurations, by more than 1e-9) is reported and excluded, never timed. Peers are
imported inside their adaptors, so this module imports (and its test runs) without them; a peer
that is missing or broken is a table row "not available: reason".

Also the swarm's own loop: microseconds per generation of the paper preset (50 particles)
against the paper's figure and against one batched FK of the swarm, measured in the same run.

The modules: :mod:`.adapters` (each solver behind one face), :mod:`.checks` (our FK judges
their FK and their answers), :mod:`.measure` (the targets and the timed run), :mod:`.swarm_loop`,
:mod:`.report` (tables and the plot); this one is the command line.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..common import ROBOTS, emit, names
from .adapters import (FACTORIES, SOLVERS, TRAC_IK_EPS, Peer, Unavailable, import_peer,
                       trac_ik_with)
from .checks import FK_TOLERANCE, Setup, fk_disagreement, judge, setup_peer
from .measure import SQUARE_ROUNDS, TARGET_SETS, Row, run_benchmark
from .report import loop_table, markdown, plot, results_table
from .swarm_loop import LoopRow, swarm_loop

__all__ = ["main", "FACTORIES", "SOLVERS", "TRAC_IK_EPS", "Peer", "Unavailable", "import_peer",
           "trac_ik_with", "FK_TOLERANCE", "Setup", "fk_disagreement", "judge", "setup_peer",
           "loop_table", "markdown", "plot", "results_table", "SQUARE_ROUNDS", "TARGET_SETS",
           "Row", "run_benchmark", "LoopRow", "swarm_loop"]

def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench peers", description=__doc__.split("\n")[0])
    parser.add_argument("--targets", type=int, default=200,
                        help="poses per cold target set (random, tool-down); default 200")
    parser.add_argument("--slow-targets", type=int, default=50,
                        help="cold poses for the paper preset and pyswarms (default 50)")
    parser.add_argument("--square-poses", type=int, default=100,
                        help="first N poses of the square, tracked (default all 100)")
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated")
    parser.add_argument("--solvers", default=",".join(SOLVERS),
                        help=f"comma-separated from {', '.join(SOLVERS)}")
    parser.add_argument("--sets", default=",".join(TARGET_SETS), help="comma-separated")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-loop", action="store_true", help="skip the µs-per-generation table")
    parser.add_argument("--output", default="docs/peers.md", help="markdown file ('' = none)")
    parser.add_argument("--plot", default="docs/figures/peers.png", help="PNG file ('' = none)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    robots = names(parser, "robot", args.robots, ROBOTS)
    solvers = names(parser, "solver", args.solvers, SOLVERS)
    sets = names(parser, "target set", args.sets, TARGET_SETS)
    if args.targets < 1 or args.slow_targets < 0 or not 1 <= args.square_poses <= 100:
        parser.error("--targets >= 1, --slow-targets >= 0, 1 <= --square-poses <= 100")
    command = "pso-ik-bench peers " + " ".join(sys.argv[1:] if argv is None else argv)
    started = time.perf_counter()
    rows, setups = run_benchmark(robots, solvers, sets, args.targets, args.slow_targets,
                                 args.square_poses, args.seed, progress=not args.no_progress)
    loops = None if args.no_loop else [
        swarm_loop(r, args.seed, with_pyswarms="pyswarms" in solvers) for r in robots]
    emit(markdown(command, rows, setups, loops, args.targets, args.slow_targets,
                args.square_poses, time.perf_counter() - started), args.output)
    if args.plot:
        plot(rows, Path(args.plot))
    return 0
